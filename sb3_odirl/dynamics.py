r"""The dynamics difference DD(s, a, s') and the two domain classifiers that estimate it.

The paper's Eq. (DD final form), after DARC (Eysenbach et al., 2021):

.. math::

    DD(s, a, s') = \log p_{target}(s'|s,a) - \log p_{source}(s'|s,a)
                 = [\log q(target|s,a,s') - \log q(source|s,a,s')]
                 - [\log q(target|s,a)   - \log q(source|s,a)]

``q_SA`` and ``q_SAS`` are trained by cross-entropy to tell source from target
transitions, on equal-size minibatches from a source and a target replay buffer,
with Gaussian noise on their inputs. As in DARC and the paper's code, the SAS
classifier is residual: its logits are the SA logits plus a head on (s, a, s').
"""

from __future__ import annotations

import io
import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.preprocessing import get_flattened_obs_dim, preprocess_obs
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.utils import get_device

from sb3_odirl.validation import check_batch, validate_dynamics_args

SOURCE, TARGET = 0, 1  # class indices of the classifiers' two logits
_CHUNK = 256  # classifier updates whose minibatches are gathered at once


class SeededReplayBuffer(ReplayBuffer):
    """SB3's ReplayBuffer whose minibatches come from its own generator.

    SB3 samples from NumPy's global RNG, so two runs with the same seed would not
    draw the same batches once anything else touched that RNG. Only ``sample``
    differs (and it skips SB3's per-env index draw, as there is one env column).
    """

    def __init__(self, *args: Any, rng: np.random.Generator, **kwargs: Any) -> None:
        super().__init__(*args, n_envs=1, optimize_memory_usage=False, handle_timeout_termination=False, **kwargs)
        self.rng = rng
        #: Rows ``[0, n_pinned)`` hold transitions that are never overwritten (``add_batch(..., pin=True)``);
        #: the ring of ordinary transitions is rows ``[n_pinned, buffer_size)``.
        self.n_pinned = 0

    def add_batch(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, pin: bool = False) -> None:
        """Add N transitions at once, as N calls of SB3's ``add`` would (reward and done stored as 0).

        Written by hand because SB3 adds one (vectorized-env) step at a time, and a
        Python loop over every target transition was a visible share of ODIRL's time.
        ``pin=True`` keeps the N transitions for the buffer's lifetime: the first-in-first-out
        ring then turns over the rows after them only. Pinned transitions go in before any other.
        """
        n = len(obs)
        if n == 0:
            return
        if pin:
            if self.full or self.pos != self.n_pinned:
                raise ValueError("Pinned transitions go into a buffer before any other; this one already holds some.")
            if self.n_pinned + n >= self.buffer_size:
                raise ValueError(
                    f"buffer_size={self.buffer_size} leaves no room beside {self.n_pinned + n} pinned transitions; "
                    "pass a larger buffer_size."
                )
            self._write(self.pos + np.arange(n), obs, actions, next_obs)
            self.pos = self.n_pinned = self.n_pinned + n
            return
        ring = self.buffer_size - self.n_pinned  # rows the ordinary transitions cycle over
        keep = min(n, ring)  # what would survive n sequential adds
        idx = self.n_pinned + (self.pos - self.n_pinned + np.arange(n - keep, n)) % ring
        self._write(idx, *(np.asarray(a)[n - keep :] for a in (obs, actions, next_obs)))
        self.full = self.full or self.pos - self.n_pinned + n >= ring
        self.pos = self.n_pinned + (self.pos - self.n_pinned + n) % ring

    def _write(self, idx: np.ndarray, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> None:
        """Store one transition per row index (reward and done 0)."""
        k = len(idx)
        self.observations[idx, 0] = np.asarray(obs).reshape(k, *self.obs_shape)
        self.next_observations[idx, 0] = np.asarray(next_obs).reshape(k, *self.obs_shape)
        self.actions[idx, 0] = np.asarray(actions).reshape(k, self.action_dim)
        self.rewards[idx, 0] = 0.0
        self.dones[idx, 0] = 0.0

    def sample(self, batch_size: int, env: Any = None) -> ReplayBufferSamples:
        """A uniform minibatch drawn with this buffer's generator."""
        return self.sample_many(1, batch_size)

    def sample_many(self, n_batches: int, batch_size: int) -> ReplayBufferSamples:
        """``n_batches`` consecutive minibatches in one gather, stacked along the first axis.

        Batch ``i`` is rows ``i * batch_size`` to ``(i + 1) * batch_size``, and the draws
        are the ones ``n_batches`` calls of :meth:`sample` would make: NumPy's bounded
        integers use the stream in order, so one draw of ``n_batches * batch_size`` is the
        concatenation of the smaller draws. One gather and one tensor conversion per
        array instead of one per update saves ~0.15 ms per classifier update.
        """
        upper = self.buffer_size if self.full else self.pos
        idx = self.rng.integers(0, upper, size=n_batches * batch_size)
        data = (
            self.observations[idx, 0],
            self.actions[idx, 0],
            self.next_observations[idx, 0],
            self.dones[idx],
            self.rewards[idx],
        )
        return ReplayBufferSamples(*map(self.to_torch, data))


class DomainClassifiers(th.nn.Module):
    """``q_SA(domain|s,a)`` and the residual ``q_SAS(domain|s,a,s')``, each with logits (source, target).

    :param obs_dim: flattened (one-hot for Discrete) observation size.
    :param act_dim: flattened (one-hot for Discrete) action size.
    :param hidden_sizes: hidden layer widths of both MLPs.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden_sizes: Sequence[int]) -> None:
        super().__init__()
        self.sa_dim = obs_dim + act_dim
        self.sa = th.nn.Sequential(*create_mlp(self.sa_dim, 2, list(hidden_sizes)))
        self.sas_head = th.nn.Sequential(*create_mlp(2 * obs_dim + act_dim, 2, list(hidden_sizes)))

    def forward(
        self, obs: th.Tensor, act: th.Tensor, next_obs: th.Tensor, detach_sa: bool = False
    ) -> tuple[th.Tensor, th.Tensor]:
        """Return ``(sa_logits, sas_logits)``, each of shape (N, 2).

        With ``detach_sa`` the SA logits enter the SAS logits without gradient, so
        the SAS loss trains only the residual head, as in the paper's code
        (``cross_entropy(sas + sa.detach())``); the values are the same either way.
        """
        return self.logits(th.cat([obs, act, next_obs], dim=1), detach_sa)

    def logits(self, sas: th.Tensor, detach_sa: bool = False) -> tuple[th.Tensor, th.Tensor]:
        """:meth:`forward` on ``(s, a, s')`` already concatenated, shape (N, 2 * obs_dim + act_dim).

        The SA net reads the first ``obs_dim + act_dim`` columns, ``(s, a)``.
        """
        sa_logits = self.sa(sas[:, : self.sa_dim])
        sa_part = sa_logits.detach() if detach_sa else sa_logits
        return sa_logits, sa_part + self.sas_head(sas)

    def dd(self, obs: th.Tensor, act: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
        """DD from the SAS head alone, shape (N,): the SA logits cancel exactly in the residual form.

        With two classes ``log q(t|x) - log q(s|x)`` is the logit difference, so
        :func:`dd_from_logits` of ``(sa, sa + head)`` is ``head_t - head_s``; this skips the
        SA net, half of DD's cost.
        """
        head = self.sas_head(th.cat([obs, act, next_obs], dim=1))
        return head[:, TARGET] - head[:, SOURCE]


def dd_from_logits(sa_logits: th.Tensor, sas_logits: th.Tensor) -> th.Tensor:
    """The paper's Eq. (DD final form) from the classifiers' logits, in nats.

    ``[log q(t|sas) - log q(s|sas)] - [log q(t|sa) - log q(s|sa)]``.
    """
    log_sas, log_sa = th.log_softmax(sas_logits, dim=1), th.log_softmax(sa_logits, dim=1)
    return (log_sas[:, TARGET] - log_sas[:, SOURCE]) - (log_sa[:, TARGET] - log_sa[:, SOURCE])


class DynamicsDifference:
    """Estimates ``DD(s, a, s') = log p_target(s'|s,a) - log p_source(s'|s,a)`` from two domain classifiers.

    Usable on its own: add source and target transitions, train, evaluate ``dd``.

    :param observation_space: the (shared) observation space of both domains.
    :param action_space: the (shared) action space of both domains.
    :param hidden_sizes: hidden widths of both classifiers (the paper's code: 256x256).
    :param learning_rate: Adam step size of the classifiers (DARC: 3e-4).
    :param input_noise: std of the Gaussian noise added to the (preprocessed) inputs
        (s, a, s') while training. The paper's code trains without noise (the default);
        DARC uses 1.0, which on the analytic linear-Gaussian task of
        ``tests/test_dynamics.py`` (s' noise std 0.5) cut the correlation of DD with the
        truth to about 0.6 (``benchmarks/speed.json``, ``dd_quality``).
    :param batch_size: transitions drawn from *each* buffer per update (the paper's
        code: 64).
    :param buffer_size: capacity of each of the two replay buffers.
    :param dd_noise: std of input noise when evaluating ``dd``; 0 (no noise) by
        default. The paper's code evaluates with noise 0.01.
    :param device: torch device, ``"auto"`` as in SB3.
    :param seed: seeds the networks' initialisation, the minibatch draws and the noise.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        hidden_sizes: Sequence[int] = (256, 256),
        learning_rate: float = 3e-4,
        input_noise: float = 0.0,
        batch_size: int = 64,
        buffer_size: int = 1_000_000,
        dd_noise: float = 0.0,
        device: th.device | str = "auto",
        seed: int | None = None,
    ) -> None:
        for name, space in (("observation_space", observation_space), ("action_space", action_space)):
            if not isinstance(space, (spaces.Box, spaces.Discrete)):
                raise TypeError(f"DynamicsDifference supports Box and Discrete spaces; {name} is {space}.")
        validate_dynamics_args(hidden_sizes, learning_rate, input_noise, batch_size, buffer_size, dd_noise, seed)
        self.observation_space, self.action_space = observation_space, action_space
        self.hidden_sizes = tuple(int(h) for h in hidden_sizes)
        self.learning_rate, self.input_noise, self.dd_noise = learning_rate, input_noise, dd_noise
        self.batch_size, self.buffer_size = batch_size, buffer_size
        self.device = get_device(device)
        self.seed = seed
        seeds = np.random.SeedSequence(seed).generate_state(4)
        self._torch_gen = th.Generator(device=self.device).manual_seed(int(seeds[0]))
        with th.random.fork_rng(devices=[]):  # seed the init without touching the global torch RNG
            th.manual_seed(int(seeds[1]))
            self.classifiers = DomainClassifiers(
                get_flattened_obs_dim(observation_space), get_flattened_obs_dim(action_space), self.hidden_sizes
            ).to(self.device)
        # Fused Adam (the same update): 2.1 instead of 2.5 ms per classifier update on one CPU core.
        fused = self.device.type in ("cpu", "cuda")
        self.optimizer = th.optim.Adam(self.classifiers.parameters(), lr=learning_rate, fused=fused)
        buffer_args = (buffer_size, observation_space, action_space, self.device)
        self.source_buffer = SeededReplayBuffer(*buffer_args, rng=np.random.default_rng(seeds[2]))
        self.target_buffer = SeededReplayBuffer(*buffer_args, rng=np.random.default_rng(seeds[3]))
        self.n_updates = 0
        self.last_stats: dict[str, float] = {}

    # ------------------------------------------------------------------ data

    @property
    def n_source(self) -> int:
        """Source transitions held."""
        return self.source_buffer.size()

    @property
    def n_target(self) -> int:
        """Target transitions held."""
        return self.target_buffer.size()

    def _check(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> tuple[np.ndarray, ...]:
        """The three arrays, each ``(N, *space.shape)`` with one N, as NumPy arrays (else a clear error)."""
        obs_space, act_space = self.observation_space, self.action_space
        return check_batch(
            (("obs", obs, obs_space), ("actions", actions, act_space), ("next_obs", next_obs, obs_space))
        )

    def add_source(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, pin: bool = False) -> None:
        """Add N source transitions; arrays of shape (N, *space.shape).

        ``pin=True`` (before any other source transition) keeps them however many more come.
        """
        self.source_buffer.add_batch(*self._check(obs, actions, next_obs), pin=pin)

    def add_target(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray, pin: bool = False) -> None:
        """Add N target transitions; arrays of shape (N, *space.shape).

        ``pin=True`` (before any other target transition) keeps them however many more come.
        """
        self.target_buffer.add_batch(*self._check(obs, actions, next_obs), pin=pin)

    # ------------------------------------------------------------------ model

    def _inputs(self, obs: th.Tensor, actions: th.Tensor, next_obs: th.Tensor) -> tuple[th.Tensor, ...]:
        """Preprocess (one-hot Discrete, flatten Box) the way SB3 policies do."""
        n = obs.shape[0]
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.reshape(n)
        if isinstance(self.observation_space, spaces.Discrete):
            obs, next_obs = obs.reshape(n), next_obs.reshape(n)
        obs = preprocess_obs(obs, self.observation_space).reshape(n, -1)
        next_obs = preprocess_obs(next_obs, self.observation_space).reshape(n, -1)
        actions = preprocess_obs(actions, self.action_space).reshape(n, -1)
        return obs, actions, next_obs

    def _noisy(self, tensors: tuple[th.Tensor, ...], std: float) -> tuple[th.Tensor, ...]:
        if std == 0:
            return tensors
        return tuple(t + std * th.randn(t.shape, generator=self._torch_gen, device=t.device) for t in tensors)

    def train(self, n_updates: int = 1) -> dict[str, float]:
        """Run ``n_updates`` Adam steps on ``loss_SA + loss_SAS``; return the last losses and accuracies.

        Each step draws ``batch_size`` transitions from each buffer (label source / target)
        and adds ``input_noise`` Gaussian noise to the inputs. The SAS loss trains only
        the residual head (the SA logits enter it detached), as in the paper's code.
        """
        if n_updates < 1:
            raise ValueError(f"n_updates must be >= 1 (Adam steps to run), got {n_updates}.")
        if self.n_source == 0 or self.n_target == 0:
            raise RuntimeError(
                f"Both buffers need transitions before training (source: {self.n_source}, target: "
                f"{self.n_target}); call add_source(...) and add_target(...) first."
            )
        b = self.batch_size
        labels = th.cat([th.full((b,), SOURCE), th.full((b,), TARGET)]).to(self.device)
        self.classifiers.train()
        done = 0
        while done < n_updates:
            # The minibatches of up to _CHUNK updates in one gather, laid out so that update i's
            # (s, a, s') rows (b source, then b target) are the contiguous block batches[i]:
            # the same draws as one gather per update, without per-update copies.
            n = min(n_updates - done, _CHUNK)
            src, tgt = self.source_buffer.sample_many(n, b), self.target_buffer.sample_many(n, b)
            src_in, tgt_in = (th.cat(self._inputs(*samples[:3]), dim=1) for samples in (src, tgt))
            batches = th.stack([src_in.view(n, b, -1), tgt_in.view(n, b, -1)], dim=1).view(n, 2 * b, -1)
            for i in range(n):
                (inputs,) = self._noisy((batches[i],), self.input_noise)  # one draw over (s, a, s')
                sa_logits, sas_logits = self.classifiers.logits(inputs, detach_sa=True)
                sa_loss = th.nn.functional.cross_entropy(sa_logits, labels)
                sas_loss = th.nn.functional.cross_entropy(sas_logits, labels)
                self.optimizer.zero_grad()
                (sa_loss + sas_loss).backward()
                self.optimizer.step()
                self.n_updates += 1
            done += n
        self.last_stats = {
            "sa_loss": sa_loss.item(),
            "sas_loss": sas_loss.item(),
            "sa_accuracy": (sa_logits.argmax(1) == labels).float().mean().item(),
            "sas_accuracy": (sas_logits.argmax(1) == labels).float().mean().item(),
        }
        return dict(self.last_stats)

    def dd_tensor(self, obs: th.Tensor, actions: th.Tensor, next_obs: th.Tensor) -> th.Tensor:
        """DD on torch tensors (already on the device), without gradient; shape (N,)."""
        if self.n_updates == 0:
            raise RuntimeError("The domain classifiers are untrained; call train(n_updates) before dd(...).")
        self.classifiers.eval()
        with th.no_grad():
            inputs = self._noisy(self._inputs(obs, actions, next_obs), self.dd_noise)
            return self.classifiers.dd(*inputs)  # = dd_from_logits(*self.classifiers(*inputs))

    def dd(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """``DD(s, a, s')`` in nats for N transitions; arrays of shape (N, *space.shape); returns shape (N,)."""
        obs, actions, next_obs = self._check(obs, actions, next_obs)
        to_torch = self.source_buffer.to_torch  # dtypes are settled by SB3's preprocess_obs
        return self.dd_tensor(to_torch(obs), to_torch(actions), to_torch(next_obs)).cpu().numpy().astype(np.float64)

    def generator_dd(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """DD on the generator's (target) samples, for the corrections that use it: :meth:`dd` here."""
        return self.dd(obs, actions, next_obs)

    # ------------------------------------------------------------------ persistence

    def state_dict(self) -> dict[str, Any]:
        """Classifier and optimizer state and the update count (the buffers: :meth:`buffers_state`)."""
        return {
            "classifiers": self.classifiers.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "n_updates": self.n_updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.classifiers.load_state_dict(state["classifiers"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.n_updates = int(state["n_updates"])

    def buffers_state(self) -> dict[str, Any]:
        """The transitions of ``B_source`` and ``B_target``, oldest first, and their samplers' RNG states.

        Only the filled part of each buffer (SB3's buffers preallocate their capacity), so
        a checkpoint of a run with a few thousand transitions stays small.
        """

        def held(buffer: SeededReplayBuffer) -> dict[str, Any]:
            pinned = buffer.n_pinned
            order = np.arange(buffer.size())
            if buffer.full:  # the pinned rows, then the full ring from its oldest row, at pos
                ring = buffer.buffer_size - pinned
                order[pinned:] = pinned + (buffer.pos - pinned + np.arange(ring)) % ring
            return {
                "obs": buffer.observations[order, 0].copy(),
                "actions": buffer.actions[order, 0].copy(),
                "next_obs": buffer.next_observations[order, 0].copy(),
                "pinned": pinned,
                "rng": buffer.rng.bit_generator.state,
            }

        return {"source": held(self.source_buffer), "target": held(self.target_buffer)}

    def load_buffers_state(self, state: dict[str, Any]) -> None:
        """Replace both buffers' contents with what :meth:`buffers_state` returned."""
        for domain, buffer in (("source", self.source_buffer), ("target", self.target_buffer)):
            held = state[domain]
            buffer.pos, buffer.full, buffer.n_pinned = 0, False, 0
            pinned = int(held.get("pinned", 0))  # checkpoints from before pinning have none
            columns = (held["obs"], held["actions"], held["next_obs"])  # as stored: already checked
            buffer.add_batch(*(c[:pinned] for c in columns), pin=True)
            buffer.add_batch(*(c[pinned:] for c in columns))
            buffer.rng.bit_generator.state = held["rng"]

    def save(self, path: str | pathlib.Path | io.BufferedIOBase) -> None:
        """Save the classifiers (not the buffers: :meth:`buffers_state`) with ``torch.save``."""
        th.save(self.state_dict(), path)

    def load(self, path: str | pathlib.Path | io.BufferedIOBase) -> None:
        """Load classifiers saved by :meth:`save` into this (identically configured) estimator."""
        self.load_state_dict(th.load(path, map_location=self.device, weights_only=True))


# ---------------------------------------------------------------------- DD from target replays

#: The DD estimators ODIRL offers (``dd_estimator``); "classifiers" is the paper's.
DD_ESTIMATORS: tuple[str, ...] = ("classifiers", "replay", "classifiers+support")
#: Floor of the default replay sigma, for observation entries the demonstrations never change.
MIN_REPLAY_SIGMA = 1e-6


def default_replay_sigma(obs: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
    """The default width of the replay DD's noise model: per observation entry, the demonstrations' step size.

    ``sigma_d`` is the standard deviation of ``s'_d - s_d`` over the demonstrations'
    transitions (floored at :data:`MIN_REPLAY_SIGMA`). A replay that misses ``s'`` by one
    typical step in one entry then costs half a nat, whatever the entry's units, and the
    simulator's own replay error (1e-8 or less in MuJoCo) costs nothing measurable.
    """
    step = np.asarray(next_obs, dtype=np.float64) - np.asarray(obs, dtype=np.float64)
    return np.maximum(step.reshape(len(step), -1).std(axis=0), MIN_REPLAY_SIGMA)


def replay_dd(next_obs: np.ndarray, replayed_next_obs: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    r"""DD of source transitions under a Gaussian noise model of width ``sigma`` in both domains.

    .. math:: DD(s, a, s') = -\sum_d (s'_d - s'_{T,d})^2 / (2 \sigma_d^2)

    where :math:`s'_T` is the target's next state from ``(s, a)``: the target's density is
    centred on its replay and the source's on the recorded ``s'`` (the normalisers cancel).
    Exactly 0 for a transition both domains make; shape (N,).
    """
    n = len(next_obs)
    miss = (np.asarray(next_obs, np.float64) - np.asarray(replayed_next_obs, np.float64)).reshape(n, -1) / sigma
    return -0.5 * np.square(miss).sum(axis=1)


class TargetReplay:
    """The target's next observations from ``(s, a)`` pairs, replayed once each and kept.

    :param replay_fn: ``replay_fn(obs, actions) -> next_obs`` in the target simulator (e.g.
        :func:`odirl_envs.replay_transitions` bound to a target env kept for replays).
    """

    def __init__(self, replay_fn: Any) -> None:
        self.replay_fn = replay_fn
        self._cache: dict[bytes, np.ndarray] = {}

    @property
    def n_steps(self) -> int:
        """Target simulator steps taken: one per distinct ``(s, a)`` replayed."""
        return len(self._cache)

    @staticmethod
    def _keys(obs: np.ndarray, actions: np.ndarray) -> list[bytes]:
        n = len(obs)
        rows = np.concatenate(
            [np.asarray(obs, np.float64).reshape(n, -1), np.asarray(actions, np.float64).reshape(n, -1)], axis=1
        )
        return [row.tobytes() for row in np.ascontiguousarray(rows)]

    def __call__(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Next observations in the target, shape of ``obs``; only pairs not replayed before take a step."""
        keys = self._keys(obs, actions)
        new = {key: i for i, key in enumerate(keys) if key not in self._cache}  # duplicates replayed once
        if new:
            idx = np.fromiter(new.values(), dtype=int, count=len(new))
            replayed = np.asarray(self.replay_fn(np.asarray(obs)[idx], np.asarray(actions)[idx]), dtype=np.float64)
            self._cache.update(zip(new, replayed, strict=True))
        return np.stack([self._cache[key] for key in keys]).reshape(np.shape(obs))


class ReplayDynamicsDifference(DynamicsDifference):
    """DD from target replays (``dd_estimator="replay"``); the paper's classifiers stay for generator samples.

    ``dd(obs, actions, next_obs)`` replays each ``(s, a)`` in the target (once: replays are
    kept, see :class:`TargetReplay`) and returns :func:`replay_dd`: right for *source*
    transitions such as the demonstrations, where ``s'`` is the source's, which is where
    the paper's form reads DD. On target transitions it is about 0 by construction, so the
    corrections that need DD on generator samples (``"consistent"``) read the classifiers
    there: :meth:`classifier_dd`, inherited with the buffers and training.

    :param observation_space: the shared observation space.
    :param action_space: the shared action space.
    :param replay: the target replays.
    :param sigma: the noise model's width, a scalar or one per observation entry; None for
        :func:`default_replay_sigma` of the transitions given to :meth:`fit_sigma`.
    :param kwargs: the classifiers' settings, as :class:`DynamicsDifference`.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        replay: TargetReplay,
        sigma: float | Sequence[float] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(observation_space, action_space, **kwargs)
        if not isinstance(observation_space, spaces.Box):
            raise TypeError(
                f"The replay DD needs a Box observation space (a distance between states), got {observation_space}."
            )
        self.replay = replay
        self.sigma: np.ndarray | None = None
        if sigma is not None:
            sigma = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (get_flattened_obs_dim(observation_space),))
            if not (np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
                raise ValueError(
                    f"replay_sigma must be finite and > 0 (one value or one per observation entry), got {sigma}."
                )
            self.sigma = sigma.copy()

    def fit_sigma(self, obs: np.ndarray, next_obs: np.ndarray) -> None:
        """Set the default sigma from these (demonstration) transitions, unless one was given."""
        if self.sigma is None:
            self.sigma = default_replay_sigma(obs, next_obs)

    def dd(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """The replay DD in nats of N source transitions; arrays of shape (N, *space.shape); shape (N,)."""
        obs, actions, next_obs = self._check(obs, actions, next_obs)
        if self.sigma is None:
            raise RuntimeError("The replay DD has no sigma yet: pass one, or call fit_sigma(obs, next_obs) first.")
        return replay_dd(next_obs, self.replay(obs, actions), self.sigma)

    def classifier_dd(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """The classifiers' DD (the paper's estimator), as :meth:`DynamicsDifference.dd`."""
        return super().dd(obs, actions, next_obs)

    def generator_dd(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """DD on the generator's (target) samples: the classifiers'."""
        return self.classifier_dd(obs, actions, next_obs)
