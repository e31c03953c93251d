r"""Surrogate demonstrations: the learner's own best trajectories, ranked by a state-only Wasserstein critic.

The two pieces of I2L (Gangwani and Peng, "State-only Imitation with Transition Dynamics
Mismatch", ICLR 2020) that no library has, kept apart from its facade (:mod:`sb3_odirl.i2l`) so
that any method can fill a buffer of feasible, expert-like trajectories of its own domain:

- :class:`WassersteinStateCritic`, the Kantorovich-Rubinstein dual of the 1-Wasserstein distance
  between the buffer's state distribution :math:`\rho_B(s)` and the expert's :math:`\rho_E(s)`,

  .. math::  W_1(\rho_B, \rho_E) = \max_{\lVert c \rVert_L \le 1}
             \mathbb{E}_{s \sim \rho_E}[c(s)] - \mathbb{E}_{s \sim \rho_B}[c(s)],

  with the Lipschitz bound kept by clipping every weight to ``±weight_clip`` after each RMSprop
  step (as WGAN does), and a penalty keeping :math:`c` non-negative. So :math:`c` is high on the
  expert's states and low on the buffer's;
- :class:`PriorityTrajectoryBuffer`, the top-``K`` finished trajectories by a score, here the sum
  of :math:`c` over a trajectory's states (:meth:`WassersteinStateCritic.trajectory_score`): adding
  a trajectory with a higher score than the lowest held evicts that one, which lowers
  :math:`W_1(\rho_B, \rho_E)` as the critic sees it. Scores go stale as the critic trains, so the
  buffer re-scores what it holds on request (:meth:`PriorityTrajectoryBuffer.rescore`);
- :class:`FinishedEpisodesCallback`, an SB3 callback that hands over each finished episode of the
  learner (raw observations, the actions the env received, the env's own rewards);
- :class:`SurrogateDemonstrations`, the schedule that ties them together once per iteration:
  offer the iteration's episodes, train the critic, re-score every ``rescore_interval`` iterations.

What is the paper's (its text as the issue states it): the critic's objective, RMSprop at 5e-5,
the clip at ±0.05, 20 critic updates per iteration after a warm-up, a non-negativity penalty, the
top-``K`` buffer (K = 5) scored by summed critic output and re-scored every 5 iterations.
What is ours, where the paper's description leaves a choice:

- the penalty's form: ``nonnegativity_weight * mean(relu(-c(s)))`` over both sets' states (a
  weight above 1 pushes negative outputs back up against the objective's pull);
- the warm-up: the critic's first training takes ``warmup_updates`` updates instead of
  ``updates_per_iteration``, so it ranks before the buffer's first re-scoring;
- the critic's inputs are standardized by the expert states' mean and std (fixed at
  construction; std floored at ``1e-2``), so that the weight clip means the same on every pair;
- the critic's network (two hidden layers of 64, ReLU) and batch size (256 states of each set);
- a trajectory's states are all its observations, first to last.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from imitation.data import rollout
from imitation.data.types import Trajectory, TrajectoryWithRew
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import get_device
from torch import nn

from sb3_odirl.callbacks import raw_transition
from sb3_odirl.validation import check_number, check_seed

#: I2L's critic settings (the paper's, as the issue gives them).
CRITIC_LEARNING_RATE, WEIGHT_CLIP = 5e-5, 0.05
#: I2L's buffer and schedule: K trajectories, re-scored every 5 iterations, 20 critic updates per iteration.
BUFFER_SIZE, RESCORE_INTERVAL, CRITIC_UPDATES = 5, 5, 20
#: The floor of the standardization's std (ours): a state entry the expert keeps constant is not blown up.
STD_FLOOR = 1e-2

ScoreFn = Callable[[Trajectory], float]


def trajectory_states(trajectories: Sequence[Trajectory], last: int | None = None) -> np.ndarray:
    """The observations of ``trajectories``, first to last of each, or only the ``last`` ones of each."""
    return np.concatenate([np.asarray(t.obs if last is None else t.obs[-last:]) for t in trajectories])


class WassersteinStateCritic:
    """A state-only Wasserstein critic ``c(s)``: high on the expert's states, low on the buffer's.

    Usable on its own: ``critic.train(buffer_states, n_updates)``, then ``critic.scores(states)``.
    The module docstring gives the objective and what is ours.

    :param observation_space: the states' space (a Box).
    :param expert_states: the expert's states, shape ``(N, *observation_space.shape)``; kept.
    :param hidden_sizes: hidden widths of the MLP (ReLU).
    :param learning_rate: RMSprop step size (I2L: 5e-5).
    :param weight_clip: every weight and bias is clipped to ``[-weight_clip, weight_clip]`` after
        each step (I2L: 0.05).
    :param nonnegativity_weight: weight of ``mean(relu(-c(s)))`` in the loss (0: no penalty).
    :param batch_size: states drawn from each set per update (with replacement).
    :param normalize_input: standardize states by the expert states' mean and std.
    :param seed: seeds the network's initialisation and the minibatch draws (not the global RNGs).
    :param device: torch device, ``"auto"`` as in SB3.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        expert_states: np.ndarray,
        *,
        hidden_sizes: Sequence[int] = (64, 64),
        learning_rate: float = CRITIC_LEARNING_RATE,
        weight_clip: float = WEIGHT_CLIP,
        nonnegativity_weight: float = 10.0,
        batch_size: int = 256,
        normalize_input: bool = True,
        seed: int | None = None,
        device: th.device | str = "auto",
    ) -> None:
        if not isinstance(observation_space, spaces.Box):
            raise TypeError(f"WassersteinStateCritic needs a Box observation space, got {observation_space}.")
        check_number("learning_rate", learning_rate, low=0, low_open=True)
        check_number("weight_clip", weight_clip, low=0, low_open=True)
        check_number("nonnegativity_weight", nonnegativity_weight, low=0)
        check_number("batch_size", batch_size, low=1, integer=True)
        check_seed(seed)
        if not isinstance(normalize_input, bool):
            raise TypeError(f"normalize_input must be True or False, got {normalize_input!r}.")
        hidden_sizes = tuple(hidden_sizes)
        for h in hidden_sizes:
            check_number("hidden_sizes entries", h, low=1, integer=True)
        self.observation_space = observation_space
        self.expert_states = self._as_states(expert_states, "expert_states")
        if len(self.expert_states) == 0:
            raise ValueError("expert_states is empty; the critic needs the expert's states to compare with.")
        self.hidden_sizes, self.learning_rate, self.weight_clip = hidden_sizes, learning_rate, weight_clip
        self.nonnegativity_weight, self.batch_size = nonnegativity_weight, batch_size
        self.device = get_device(device)
        dim = int(np.prod(observation_space.shape))
        flat = self.expert_states.reshape(len(self.expert_states), dim)
        mean = flat.mean(0) if normalize_input else np.zeros(dim)
        std = np.maximum(flat.std(0), STD_FLOOR) if normalize_input else np.ones(dim)
        self._mean = th.as_tensor(mean, dtype=th.float32, device=self.device)
        self._std = th.as_tensor(std, dtype=th.float32, device=self.device)
        seeds = np.random.SeedSequence(seed).generate_state(2)
        self._rng = np.random.default_rng(seeds[0])
        with th.random.fork_rng(devices=[]):  # seed the init without touching the global torch RNG
            th.manual_seed(int(seeds[1]))
            layers: list[nn.Module] = []
            for n_in, n_out in zip((dim, *hidden_sizes), hidden_sizes, strict=False):
                layers += [nn.Linear(n_in, n_out), nn.ReLU()]
            layers.append(nn.Linear(hidden_sizes[-1] if hidden_sizes else dim, 1))
            self.net = nn.Sequential(*layers).to(self.device)
        self._clip_weights()
        self.optimizer = th.optim.RMSprop(self.net.parameters(), lr=learning_rate)
        self.n_updates = 0
        self.last_stats: dict[str, float] = {}

    def _as_states(self, states: Any, name: str) -> np.ndarray:
        states = np.asarray(states, dtype=np.float32)
        shape = self.observation_space.shape
        if states.shape[1:] != shape:
            raise ValueError(f"{name} must have shape (N, {', '.join(map(str, shape))}), got {states.shape}.")
        return states

    def _forward(self, states: np.ndarray) -> th.Tensor:
        x = th.as_tensor(states.reshape(len(states), -1), dtype=th.float32, device=self.device)
        return self.net((x - self._mean) / self._std).squeeze(-1)

    def _clip_weights(self) -> None:
        with th.no_grad():
            for p in self.net.parameters():
                p.clamp_(-self.weight_clip, self.weight_clip)

    def scores(self, states: np.ndarray) -> np.ndarray:
        """``c(s)`` of each state, shape ``(N,)``."""
        states = self._as_states(states, "states")
        with th.no_grad():
            return self._forward(states).cpu().numpy()

    def trajectory_score(self, trajectory: Trajectory, last: int | None = None) -> float:
        """The sum of ``c(s)`` over all of a trajectory's observations (I2L's priority), or over its ``last`` ones."""
        return float(self.scores(trajectory.obs if last is None else trajectory.obs[-last:]).sum())

    def train(self, buffer_states: np.ndarray, n_updates: int) -> dict[str, float]:
        """``n_updates`` RMSprop steps on ``mean c(buffer) - mean c(expert) + penalty``, each followed by the clip.

        :param buffer_states: the buffer's states (the side ``c`` is pushed down on).
        :return: the last update's ``loss``, ``wasserstein`` estimate (``mean c(expert) - mean c(buffer)``)
            and ``penalty``.
        """
        check_number("n_updates", n_updates, low=0, integer=True)
        buffer_states = self._as_states(buffer_states, "buffer_states")
        if len(buffer_states) == 0:
            raise ValueError("buffer_states is empty; the critic compares the buffer's states with the expert's.")
        for _ in range(n_updates):
            expert = self.expert_states[self._rng.integers(len(self.expert_states), size=self.batch_size)]
            buffer = buffer_states[self._rng.integers(len(buffer_states), size=self.batch_size)]
            c_expert, c_buffer = self._forward(expert), self._forward(buffer)
            distance = c_expert.mean() - c_buffer.mean()
            penalty = th.relu(-th.cat([c_expert, c_buffer])).mean()
            loss = -distance + self.nonnegativity_weight * penalty
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()
            self._clip_weights()
            self.n_updates += 1
            self.last_stats = {"loss": loss.item(), "wasserstein": distance.item(), "penalty": penalty.item()}
        return dict(self.last_stats)

    def state_dict(self) -> dict[str, Any]:
        """Network, optimizer, update count and the minibatch stream's state (the expert states are rebuilt)."""
        return {
            "net": self.net.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "n_updates": self.n_updates,
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.net.load_state_dict(state["net"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.n_updates = int(state["n_updates"])
        self._rng.bit_generator.state = state["rng"]


class PriorityTrajectoryBuffer:
    """The ``capacity`` highest-scoring trajectories offered so far, by scores it is told to keep.

    Scores are computed when a trajectory is offered and kept until :meth:`rescore`; a new
    trajectory competes with the held ones' stored scores. Ties keep what was held first.

    :param capacity: how many trajectories it holds (I2L's K, 5).
    """

    def __init__(self, capacity: int = BUFFER_SIZE) -> None:
        check_number("capacity", capacity, low=1, integer=True, hint="the number of trajectories kept, I2L's K")
        self.capacity = int(capacity)
        self.trajectories: list[Trajectory] = []
        self.scores: list[float] = []
        self._transitions: Any = None

    def __len__(self) -> int:
        return len(self.trajectories)

    @property
    def n_transitions(self) -> int:
        """Transitions held, over all trajectories."""
        return sum(len(t.acts) for t in self.trajectories)

    def offer(self, trajectories: Sequence[Trajectory], score_fn: ScoreFn) -> int:
        """Score each new trajectory with ``score_fn``, keep the top ``capacity`` of held and new ones.

        :return: how many of the new trajectories stayed.
        """
        new = [(float(score_fn(t)), t) for t in trajectories]
        for score, _ in new:
            if not np.isfinite(score):
                raise ValueError(f"score_fn returned {score} for a trajectory; scores must be finite.")
        held = list(zip(self.scores, self.trajectories, strict=True))
        ranked = sorted([*held, *new], key=lambda pair: -pair[0])[: self.capacity]  # stable: held first on ties
        kept_new = sum(any(t is traj for _, t in ranked) for _, traj in new)
        self.scores, self.trajectories = [s for s, _ in ranked], [t for _, t in ranked]
        self._transitions = None
        return kept_new

    def rescore(self, score_fn: ScoreFn) -> None:
        """Recompute every held trajectory's score with ``score_fn`` (e.g. a critic that has trained since)."""
        scored = sorted(((float(score_fn(t)), t) for t in self.trajectories), key=lambda pair: -pair[0])
        self.scores, self.trajectories = [s for s, _ in scored], [t for _, t in scored]
        self._transitions = None

    def transitions(self) -> Any:
        """The held trajectories flattened into imitation ``Transitions`` (cached until the contents change)."""
        if not self.trajectories:
            raise ValueError("The buffer holds no trajectory yet; offer finished trajectories first.")
        if self._transitions is None:
            self._transitions = rollout.flatten_trajectories(self.trajectories)
        return self._transitions

    def states(self, last: int | None = None) -> np.ndarray:
        """All observations of the held trajectories, first to last of each, or only each one's ``last``."""
        return trajectory_states(self.trajectories, last)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        """``n`` transitions drawn uniformly with replacement: ``obs``, ``acts``, ``next_obs``, ``dones`` arrays."""
        t = self.transitions()
        idx = rng.integers(len(t), size=n)
        return {"obs": t.obs[idx], "acts": t.acts[idx], "next_obs": t.next_obs[idx], "dones": t.dones[idx]}

    def state_dict(self) -> dict[str, Any]:
        """The held trajectories (as arrays) and their scores."""
        return {
            "capacity": self.capacity,
            "scores": list(self.scores),
            "trajectories": [
                {
                    "obs": t.obs,
                    "acts": t.acts,
                    "terminal": t.terminal,
                    "rews": getattr(t, "rews", None),
                }
                for t in self.trajectories
            ],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (into a buffer of the same capacity)."""
        if state["capacity"] != self.capacity:
            raise ValueError(f"The saved buffer held {state['capacity']} trajectories; this one holds {self.capacity}.")
        self.trajectories = [
            Trajectory(d["obs"], d["acts"], None, d["terminal"])
            if d["rews"] is None
            else TrajectoryWithRew(d["obs"], d["acts"], None, d["terminal"], d["rews"])
            for d in state["trajectories"]
        ]
        self.scores = [float(s) for s in state["scores"]]
        self._transitions = None


class FinishedEpisodesCallback(BaseCallback):
    """Collects the learner's finished episodes as imitation trajectories, for a buffer of them.

    An episode is handed over (:meth:`pop`) once it ends, whichever round it started in; one cut
    by a reset of the env that the callback did not see (a new ``learn`` after ``load``) is dropped.
    Observations are stored raw (under a VecNormalize, its record of the raw ones), actions as the
    env received them, and rewards as the env gave them (``original_env_rew`` when imitation's
    reward wrapper has replaced them with a learned reward).
    """

    def __init__(self) -> None:
        super().__init__()
        self._open: dict[int, dict[str, list]] = {}
        self._finished: list[TrajectoryWithRew] = []
        self._raw_obs: np.ndarray | None = None

    def _on_rollout_start(self) -> None:
        norm = self.model.get_vec_normalize_env()
        if norm is not None:
            self._raw_obs = norm.get_original_obs()

    def _on_step(self) -> bool:
        dones, infos, rewards = self.locals["dones"], self.locals["infos"], self.locals["rewards"]
        obs, actions, next_obs, self._raw_obs = raw_transition(self, self._raw_obs)
        for i in range(len(obs)):
            episode = self._open.get(i)
            if episode is not None and not np.array_equal(episode["obs"][-1], obs[i]):
                episode = None  # the env was reset behind our back: the episode's start is lost
            if episode is None:
                episode = self._open[i] = {"obs": [np.array(obs[i], copy=True)], "acts": [], "rews": []}
            episode["acts"].append(np.array(actions[i], copy=True))
            episode["rews"].append(float(infos[i].get("original_env_rew", rewards[i])))
            episode["obs"].append(np.array(next_obs[i], copy=True))
            if dones[i]:
                truncated = bool(infos[i].get("TimeLimit.truncated", False))
                self._finished.append(
                    TrajectoryWithRew(
                        obs=np.stack(episode.pop("obs")),
                        acts=np.stack(episode.pop("acts")).reshape(-1, *self.model.action_space.shape),
                        infos=None,
                        terminal=not truncated,
                        rews=np.asarray(episode.pop("rews"), dtype=np.float32),
                    )
                )
                del self._open[i]
        return True

    def pop(self) -> list[TrajectoryWithRew]:
        """The episodes finished since the last call."""
        finished, self._finished = self._finished, []
        return finished


class SurrogateDemonstrations:
    """I2L's surrogate demonstrations: a :class:`PriorityTrajectoryBuffer` ranked by a :class:`WassersteinStateCritic`.

    Call :meth:`update` once per iteration with that iteration's finished episodes; :meth:`sample`
    gives transitions of the buffer (I2L's discriminator's "expert" side).

    :param critic: the state-only critic (its expert states are the demonstrations').
    :param buffer: the top-K buffer.
    :param updates_per_iteration: critic updates per iteration (I2L: 20).
    :param warmup_updates: critic updates of its first training (ours: the warm-up's length).
    :param rescore_interval: the buffer is re-scored every this many iterations (I2L: 5).
    :param priority_last_states: ours (issue #42): a trajectory's priority is ``c`` summed over its last this
        many observations, and :meth:`quality` compares those states with the demonstrations' last ones
        (``expert_final_states``), so the buffer keeps the episodes that *end* where the expert's do. None
        (default): every observation, I2L's.
    :param expert_final_states: the demonstrations' last ``priority_last_states`` observations of each
        trajectory (needed with ``priority_last_states``).
    :param seed: seeds :meth:`sample`'s draws.
    """

    def __init__(
        self,
        critic: WassersteinStateCritic,
        buffer: PriorityTrajectoryBuffer,
        *,
        updates_per_iteration: int = CRITIC_UPDATES,
        warmup_updates: int = 500,
        rescore_interval: int = RESCORE_INTERVAL,
        priority_last_states: int | None = None,
        expert_final_states: np.ndarray | None = None,
        seed: int | None = None,
    ) -> None:
        check_number("critic_updates_per_round", updates_per_iteration, low=0, integer=True)
        check_number("critic_warmup_updates", warmup_updates, low=0, integer=True)
        check_number("rescore_interval", rescore_interval, low=1, integer=True, hint="iterations between re-scorings")
        if priority_last_states is not None:
            check_number("priority_last_states", priority_last_states, low=1, integer=True, hint="None: every state")
            if expert_final_states is None or len(expert_final_states) == 0:
                raise ValueError(
                    "priority_last_states needs expert_final_states, the demonstrations' last observations, to "
                    "compare the buffer's last states with."
                )
        self.priority_last_states = priority_last_states
        self.expert_final_states = (
            None if expert_final_states is None else critic._as_states(expert_final_states, "expert_final_states")
        )
        self.critic, self.buffer = critic, buffer
        self.updates_per_iteration, self.warmup_updates = updates_per_iteration, warmup_updates
        self.rescore_interval = rescore_interval
        self.n_iterations = 0
        self.n_critic_trainings = 0  # iterations in which the critic trained (the first is the warm-up)
        self._rng = np.random.default_rng(np.random.SeedSequence(seed).generate_state(1)[0])

    def update(self, episodes: Sequence[Trajectory]) -> dict[str, float]:
        """One iteration: offer ``episodes`` (scored by the current critic), train the critic, re-score when due."""
        kept = self.buffer.offer(episodes, self.priority) if episodes else 0
        stats: dict[str, float] = {"offered": float(len(episodes)), "kept": float(kept)}
        if len(self.buffer) > 0:
            n = self.warmup_updates if self.n_critic_trainings == 0 else self.updates_per_iteration
            stats.update({f"critic_{k}": v for k, v in self.critic.train(self.buffer.states(), n).items()})
            self.n_critic_trainings += 1
        self.n_iterations += 1
        if len(self.buffer) > 0 and self.n_iterations % self.rescore_interval == 0:
            self.buffer.rescore(self.priority)
            stats["rescored"] = 1.0
        if len(self.buffer) > 0:
            stats["buffer_mean_score"] = float(np.mean(self.buffer.scores))
            returns = [float(np.sum(t.rews)) for t in self.buffer.trajectories if hasattr(t, "rews")]
            if returns:
                stats["buffer_mean_env_return"] = float(np.mean(returns))
        return stats

    def priority(self, trajectory: Trajectory) -> float:
        """A trajectory's score in the buffer: ``c`` summed over its states, or its last ``priority_last_states``."""
        return self.critic.trajectory_score(trajectory, self.priority_last_states)

    def quality(self) -> float:
        """How expert-like the buffer's states are to the critic: ``mean_B c / mean_E c``, clipped to [0, 1].

        0 while the buffer is empty (or the critic rates the expert's states at or below 0). Every state of
        the buffer and of the demonstrations counts (with ``priority_last_states``, the last ones of each),
        so no random draw is made. Ours (issue #42), not I2L's: the weight of :class:`~sb3_odirl.i2l.I2L`'s
        ``gate_by_buffer_quality``.
        """
        if len(self.buffer) == 0:
            return 0.0
        last = self.priority_last_states
        expert_states = self.critic.expert_states if last is None else self.expert_final_states
        expert = float(self.critic.scores(expert_states).mean())
        if expert <= 0:
            return 0.0
        return float(np.clip(self.critic.scores(self.buffer.states(last)).mean() / expert, 0.0, 1.0))

    def sample(self, n: int) -> dict[str, np.ndarray]:
        """``n`` transitions of the buffer, drawn with replacement from this object's own stream."""
        return self.buffer.sample(n, self._rng)

    def state_dict(self) -> dict[str, Any]:
        """Critic, buffer, iteration count and the sampling stream's state."""
        return {
            "critic": self.critic.state_dict(),
            "buffer": self.buffer.state_dict(),
            "n_iterations": self.n_iterations,
            "n_critic_trainings": self.n_critic_trainings,
            "rng": self._rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned."""
        self.critic.load_state_dict(state["critic"])
        self.buffer.load_state_dict(state["buffer"])
        self.n_iterations = int(state["n_iterations"])
        # (saved before the count existed: the critic had trained in some iteration iff it has updates)
        self.n_critic_trainings = int(state.get("n_critic_trainings", self.critic.n_updates > 0))
        self._rng.bit_generator.state = state["rng"]
