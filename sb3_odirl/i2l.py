r"""I2L: AIRL against the learner's own best trajectories, which a state-only critic ranks by the expert's states.

Gangwani and Peng, "State-only Imitation with Transition Dynamics Mismatch" (ICLR 2020; code
tgangwani/RL-Indirect-imitation). Imitating the expert's state distribution :math:`\rho_E(s)`
directly fails when the expert's transitions are infeasible in the learner's dynamics. I2L goes
through an indirection, a buffer :math:`B` of the learner's own trajectories (feasible by
construction), and maximizes a lower bound of :math:`-D_{KL}(\rho_\pi(s) \| \rho_E(s))` made of two
terms, each with its own adversary (the paper's text was not available to us; the equations
below are the method as the issue states it, not quoted, so their numbers are not cited):

- the **policy term** :math:`-D_{KL}(\rho_\pi(s, a) \| \rho_B(s, a))`, minimized by adversarial
  imitation of the buffer: an AIRL discriminator on :math:`(s, a)`,

  .. math::  D(s, a) = \frac{\exp f(s, a)}{\exp f(s, a) + \pi(a|s)}, \quad
             \operatorname{logit} D = f - \log\pi,

  trained with the **buffer's transitions on the "expert" side** and the policy's on the other
  (:class:`I2LTrainer`); the policy is paid by that discriminator. The expert's states never reach
  it: the trainer holds no demonstrations at all;
- the **buffer term** :math:`W_1(\rho_B(s), \rho_E(s))`, lowered by keeping in :math:`B` the top-K
  trajectories under a Wasserstein critic :math:`c(s)` trained between the buffer's states and the
  expert's (Kantorovich-Rubinstein dual :math:`\max_{\lVert c \rVert_L \le 1} \mathbb{E}_E[c] - \mathbb{E}_B[c]`),
  a trajectory's priority being :math:`\sum_t c(s_t)`
  (:mod:`sb3_odirl.surrogate_demonstrations`, which says what of the critic and the buffer is ours).

One iteration (a round of the facade's loop): the generator's rollout and PPO update (imitation's
``train_gen``), then the round's finished episodes are offered to the buffer, the critic trains
(20 updates; more the first time), the buffer is re-scored every ``rescore_interval`` rounds,
and the discriminator trains ``n_disc_updates_per_round`` times on buffer vs generator samples.

Where ours differs from the paper or its code, and why:

- the generator, its budget and its start are the comparison's (``zoo_configs/i2l.yml`` inherits
  each pair's AIRL entry), not I2L's PPO (lr 1e-4, 5 epochs, 2,048 steps, no entropy bonus, 5M steps),
  so every method on a pair has the same generator. On the paper's maze that includes the
  comparison's start from behaviour cloning of the expert's *actions* (``bc_pretrain_samples``),
  which state-only I2L does not have; the class default is no pretraining;
- the discriminator is the AIRL facade's: imitation's shaped net ``f = g(s, a) + γh(s') - h(s)``
  with a ``RunningNorm`` on its inputs (I2L's discriminator is on ``(s, a)``: ``state_only=False``
  by default), and the policy's reward is the facade's ``policy_reward`` (default imitation's ``f``,
  the comparison's; ``"logit"`` is ``log D - log(1 - D) = f - log π``, the AIRL form);
- imitation's loop updates the policy first, on the previous round's discriminator, and then this
  round's buffer, critic and discriminator (we did not check the order of the paper's iteration);
  over many rounds the cycle is the same up to a shift of one step;
- an episode that spans rounds is offered whole when it ends; until the buffer holds one, the
  discriminator does not train (the first rounds of an env whose episodes outlast a round);
- the buffer's transitions are drawn with replacement, ``demo_batch_size`` per discriminator update.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np
from imitation.algorithms.adversarial.airl import AIRL
from imitation.data.types import dataclass_quick_asdict
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.policies import ActorCriticPolicy

from sb3_odirl.adversarial import train_bc
from sb3_odirl.baselines import AIRL as AIRLFacade
from sb3_odirl.exploration import RandomNetworkDistillationBonus
from sb3_odirl.surrogate_demonstrations import (
    BUFFER_SIZE,
    CRITIC_UPDATES,
    RESCORE_INTERVAL,
    FinishedEpisodesCallback,
    PriorityTrajectoryBuffer,
    SurrogateDemonstrations,
    WassersteinStateCritic,
    trajectory_states,
)
from sb3_odirl.validation import check_number


class I2LTrainer(AIRL):
    """imitation's AIRL whose "expert" samples are the surrogate demonstrations, never the expert's.

    :param surrogate: the critic-ranked buffer; it is fed the generator's finished episodes after
        each generator round and supplies every expert-side batch of the discriminator.
    :param kwargs: imitation's ``AIRL`` arguments, without ``demonstrations`` (the trainer has none).
    """

    def __init__(self, *, surrogate: SurrogateDemonstrations, **kwargs: Any) -> None:
        if kwargs.get("demonstrations") is not None:
            raise ValueError("I2LTrainer's discriminator imitates the surrogate buffer; pass demonstrations=None.")
        kwargs["demonstrations"] = None
        self.surrogate = surrogate
        super().__init__(**kwargs)
        self.episodes = FinishedEpisodesCallback()
        self.gen_callback = CallbackList([c for c in (self.gen_callback, self.episodes) if c])
        self.last_surrogate_stats: dict[str, float] = {}
        #: ``gate_by_buffer_quality`` (set by :class:`I2L`): the weight ``w`` of the learned reward in the
        #: generator's reward, the exploration bonus to scale by ``1 - w`` (or None) and its full ``beta``.
        self.gate_by_buffer_quality = False
        self.imitation_weight = 1.0
        self.gated_bonus: RandomNetworkDistillationBonus | None = None
        self.full_beta = 0.0
        self.gate_ramp_steps: int | None = None
        #: ``buffer_bc_samples`` (set by :class:`I2L`): samples of the buffer cloned into the policy after each
        #: round (times ``w`` where gated), and imitation's ``bc.BC`` that does it (None: no cloning).
        self.buffer_bc_samples = 0
        self.buffer_cloner: Any = None

    @property
    def n_disc_updates_per_round(self) -> int:
        """Discriminator updates after this round: the configured number, or 0 while the buffer is empty."""
        return self._n_disc_updates if len(self.surrogate.buffer) > 0 else 0

    @n_disc_updates_per_round.setter
    def n_disc_updates_per_round(self, value: int) -> None:
        self._n_disc_updates = value

    def train_gen(self, total_timesteps: int | None = None, learn_kwargs: Mapping | None = None) -> None:
        """The generator's round (imitation's), then the surrogate buffer's and the critic's iteration."""
        super().train_gen(total_timesteps, learn_kwargs)
        self.last_surrogate_stats = self.surrogate.update(self.episodes.pop())
        if self.gate_by_buffer_quality:
            self.set_imitation_weight(self.gate_weight())
            self.last_surrogate_stats["imitation_weight"] = self.imitation_weight
        if self.buffer_cloner is not None:
            self.last_surrogate_stats["buffer_bc_samples"] = self.clone_buffer()
        for key, value in self.last_surrogate_stats.items():
            self.logger.record(f"i2l/{key}", value)
        self.logger.record("i2l/buffer_trajectories", len(self.surrogate.buffer))

    def clone_buffer(self) -> int:
        """Behaviour-clone the buffer into the policy: ``buffer_bc_samples`` samples, times ``w`` where gated.

        The samples are the buffer's transitions drawn with replacement by the cloner's own stream, in whole
        minibatches of ``bc_kwargs["batch_size"]``, as many as fit in ``w`` times the samples (rounded down:
        a gate that rates the buffer near 0 clones nothing, where a minibatch per round would pull the policy
        onto the parked episodes it is still exploring away from); a buffer smaller than a minibatch clones too.

        :return: the samples cloned (0 while the buffer is empty or ``w`` rounds them to nothing).
        """
        weight = self.imitation_weight if self.gate_by_buffer_quality else 1.0
        cloner = self.buffer_cloner
        n_batches = int(self.buffer_bc_samples * weight // cloner.batch_size)
        if len(self.surrogate.buffer) == 0 or n_batches < 1:
            return 0
        held = self.surrogate.buffer.transitions()
        drawn = cloner.rng.integers(len(held), size=n_batches * cloner.batch_size)
        cloner.set_demonstrations(
            dataclasses.replace(held, **{k: v[drawn] for k, v in dataclass_quick_asdict(held).items()})
        )
        return train_bc(cloner, n_batches * cloner.batch_size, cloner.batch_size) * cloner.batch_size

    def gate_weight(self) -> float:
        """The gate's ``w`` after this round: the buffer's quality, or with ``gate_ramp_steps`` at least ``t / T``.

        ``t`` is the generator's step count and ``T`` the ramp's length, so the bonus has gone by ``T`` steps
        whatever the critic says of the buffer (ours, issue #42: where the feasible way is long and far from
        the expert's states, the quality stays low and the bonus never lets the policy settle).
        """
        quality = self.surrogate.quality()
        if self.gate_ramp_steps is None:
            return quality
        return max(quality, min(1.0, self.gen_algo.num_timesteps / self.gate_ramp_steps))

    def set_imitation_weight(self, weight: float) -> None:
        """The gate's weight ``w``: the learned reward is paid times ``w``, the bonus (if any) at ``(1 - w) beta``."""
        self.imitation_weight = float(weight)
        if self.gated_bonus is not None:
            self.gated_bonus.beta = (1.0 - self.imitation_weight) * self.full_beta

    def _next_expert_batch(self) -> Mapping[str, Any]:
        """The discriminator's "expert" side: ``demo_batch_size`` transitions of the surrogate buffer."""
        return self.surrogate.sample(self.demo_batch_size)


class GatedReward:
    """A generator reward callable times the trainer's current ``imitation_weight`` (``gate_by_buffer_quality``).

    :param reward: the reward callable imitation's ``RewardVecEnvWrapper`` calls, ``(obs, acts, next_obs, dones)``.
    :param trainer: the trainer whose ``imitation_weight`` scales it, read at every call.
    """

    def __init__(self, reward: Any, trainer: I2LTrainer) -> None:
        self.reward, self.trainer = reward, trainer

    def __call__(self, obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
        """The wrapped reward of a batch of steps, times ``w``."""
        return self.trainer.imitation_weight * np.asarray(self.reward(obs, acts, next_obs, dones))


class I2L(AIRLFacade):
    """I2L, SB3-style: ``I2L("MlpPolicy", "OdirlPointMaze-target-v1").learn(200_000)``.

    AIRL (:class:`~sb3_odirl.baselines.AIRL`) in the target whose discriminator separates a
    buffer of the learner's own top-K trajectories from the current policy (:class:`I2LTrainer`),
    the buffer ranked by a Wasserstein critic between its states and the demonstrations' states.
    The demonstrations (default: the pair's bundled source demonstrations) are used by the critic
    only, and by the optional BC start. The module's docstring says what is I2L's and what is ours.

    :param buffer_size: trajectories the buffer keeps (I2L's K: 5).
    :param rescore_interval: rounds between re-scorings of the buffer (I2L: 5).
    :param critic_updates_per_round: critic updates after each generator round (I2L: 20).
    :param critic_warmup_updates: critic updates of its first training (ours: 500).
    :param critic_kwargs: passed to :class:`~sb3_odirl.surrogate_demonstrations.WassersteinStateCritic`
        (``learning_rate`` 5e-5, ``weight_clip`` 0.05, ``nonnegativity_weight``, ``hidden_sizes``,
        ``batch_size``, ``normalize_input``).
    :param state_only: the discriminator's ``g`` on ``s`` alone (default False: I2L's is on ``(s, a)``).
    :param gate_by_buffer_quality: ours, not I2L's (issue #42): explore until the surrogate demonstrations
        are expert-like, then imitate them. After each round ``w`` = :meth:`SurrogateDemonstrations.quality
        <sb3_odirl.surrogate_demonstrations.SurrogateDemonstrations.quality>` (``mean_B c / mean_E c`` in
        [0, 1]; 0 before the buffer holds anything); the generator is paid ``w`` times the learned reward
        and, with ``exploration_bonus``, the bonus at ``(1 - w) beta``. Needs ``policy_reward="f"`` (the
        ``-log pi`` of the other forms is not the learned reward's to scale). Default False: I2L as published.
    :param priority_last_states: ours (issue #42): rank the buffer's trajectories (and rate its quality) by ``c``
        over their last this-many observations instead of all of them, so that it keeps the episodes that end
        where the expert's end (:class:`~sb3_odirl.surrogate_demonstrations.SurrogateDemonstrations`). Default
        None: every observation, I2L's.
    :param gate_ramp_steps: ours (issue #42), with ``gate_by_buffer_quality``: ``w`` is at least the generator's
        steps over this many (``max(quality, t / T)``), so the bonus is gone by then. Default None: ``w`` is
        the quality alone.
    :param buffer_bc_samples: ours, not I2L's (issue #42): after each round, behaviour-clone this many samples
        of the buffer's transitions into the generator's policy (imitation's ``bc.BC`` with ``bc_kwargs``;
        times ``w`` with ``gate_by_buffer_quality``), a direct pull onto the surrogate demonstrations where the
        learned reward prefers them and PPO's small steps do not leave a local optimum (self-imitation, Oh et
        al., ICML 2018, in a supervised form). Default 0: I2L as published.
    :param kwargs: see :class:`~sb3_odirl.baselines.AIRL`.
    """

    algo_name = "I2L"
    trainer_class = I2LTrainer

    def __init__(
        self,
        policy: Any = "MlpPolicy",
        env: Any = "OdirlPointMaze-target-v1",
        demonstrations: Any = None,
        *,
        buffer_size: int = BUFFER_SIZE,
        rescore_interval: int = RESCORE_INTERVAL,
        critic_updates_per_round: int = CRITIC_UPDATES,
        critic_warmup_updates: int = 500,
        critic_kwargs: dict[str, Any] | None = None,
        state_only: bool = False,
        gate_by_buffer_quality: bool = False,
        gate_ramp_steps: int | None = None,
        priority_last_states: int | None = None,
        buffer_bc_samples: int = 0,
        **kwargs: Any,
    ) -> None:
        if not isinstance(gate_by_buffer_quality, bool):
            raise TypeError(f"gate_by_buffer_quality must be True or False, got {gate_by_buffer_quality!r}.")
        if gate_by_buffer_quality and kwargs.get("policy_reward", "f") != "f":
            raise ValueError(
                f"gate_by_buffer_quality scales the learned reward f; policy_reward={kwargs['policy_reward']!r} "
                "adds -log pi, which it would not scale. Use policy_reward='f' with it."
            )
        check_number("buffer_size", buffer_size, low=1, integer=True, hint="trajectories kept, I2L's K")
        check_number("rescore_interval", rescore_interval, low=1, integer=True, hint="rounds between re-scorings")
        check_number("critic_updates_per_round", critic_updates_per_round, low=0, integer=True)
        check_number("critic_warmup_updates", critic_warmup_updates, low=0, integer=True)
        check_number("buffer_bc_samples", buffer_bc_samples, low=0, integer=True, hint="0: no cloning of the buffer")
        if gate_ramp_steps is not None:
            check_number("gate_ramp_steps", gate_ramp_steps, low=1, integer=True, hint="None: w is the quality alone")
            if not gate_by_buffer_quality:
                raise ValueError(
                    "gate_ramp_steps ramps the gate's weight w; without gate_by_buffer_quality=True there is no gate. "
                    "Set gate_by_buffer_quality=True or leave gate_ramp_steps=None."
                )
        if critic_kwargs is not None and not isinstance(critic_kwargs, dict):
            raise TypeError(f"critic_kwargs must be a dict of WassersteinStateCritic arguments, got {critic_kwargs!r}.")
        self.i2l_kwargs = dict(
            buffer_size=buffer_size,
            rescore_interval=rescore_interval,
            critic_updates_per_round=critic_updates_per_round,
            critic_warmup_updates=critic_warmup_updates,
            priority_last_states=priority_last_states,
        )
        self.critic_kwargs = dict(critic_kwargs or {})
        self._subclass_kwargs = {
            **self.i2l_kwargs,
            "critic_kwargs": self.critic_kwargs,
            "gate_by_buffer_quality": gate_by_buffer_quality,
            "gate_ramp_steps": gate_ramp_steps,
            "buffer_bc_samples": buffer_bc_samples,
        }
        super().__init__(policy, env, demonstrations, state_only=state_only, **kwargs)
        if buffer_bc_samples:
            if self.vec_normalize is not None:
                raise ValueError(
                    "buffer_bc_samples with VecNormalize is not supported: BC would clone raw observations. "
                    "Use buffer_bc_samples=0 or normalize the policy's features instead."
                )
            if not isinstance(self.generator.policy, ActorCriticPolicy):
                raise ValueError(
                    f"buffer_bc_samples needs an actor-critic generator policy (PPO's), got "
                    f"{type(self.generator.policy).__name__}; use buffer_bc_samples=0 with it."
                )
            self.trainer.buffer_bc_samples = buffer_bc_samples
            self.trainer.buffer_cloner = self.generator_cloner(None)
        if gate_by_buffer_quality:
            trainer = self.trainer
            trainer.gate_by_buffer_quality, trainer.gate_ramp_steps = True, gate_ramp_steps
            trainer.venv_wrapped.reward_fn = GatedReward(trainer.venv_wrapped.reward_fn, trainer)
            if self.exploration_bonus is not None:
                trainer.gated_bonus, trainer.full_beta = self.exploration_bonus, self.exploration_bonus.beta
            trainer.set_imitation_weight(0.0)  # nothing to imitate yet: the bonus alone

    def _check_extra_args(self) -> None:
        expert_states = trajectory_states(self.demonstrations)
        last = self.i2l_kwargs["priority_last_states"]
        try:
            critic = WassersteinStateCritic(
                self.env.observation_space,
                expert_states,
                **{"seed": self.seed, "device": self.device, **self.critic_kwargs},
            )
        except TypeError as e:
            if "unexpected keyword" in str(e):
                raise TypeError(f"critic_kwargs: {e}; see WassersteinStateCritic for its arguments.") from None
            raise
        self.surrogate = SurrogateDemonstrations(
            critic,
            PriorityTrajectoryBuffer(self.i2l_kwargs["buffer_size"]),
            updates_per_iteration=self.i2l_kwargs["critic_updates_per_round"],
            warmup_updates=self.i2l_kwargs["critic_warmup_updates"],
            rescore_interval=self.i2l_kwargs["rescore_interval"],
            priority_last_states=last,
            expert_final_states=None if last is None else trajectory_states(self.demonstrations, last),
            seed=self.seed,
        )

    def _make_trainer(self, **kwargs: Any) -> I2LTrainer:
        kwargs["demonstrations"] = None  # the expert's transitions are the critic's alone
        return I2LTrainer(surrogate=self.surrogate, **kwargs)

    @property
    def buffer(self) -> PriorityTrajectoryBuffer:
        """The surrogate demonstrations: the top-K trajectories the discriminator imitates."""
        return self.surrogate.buffer

    @property
    def critic(self) -> WassersteinStateCritic:
        """The state-only Wasserstein critic that ranks the buffer's trajectories."""
        return self.surrogate.critic

    def _extra_losses(self) -> dict[str, dict[str, float]]:
        """The critic's last loss, checked after each generator round."""
        stats = self.critic.last_stats
        return {"critic": {"critic_loss": stats["loss"]} if "loss" in stats else {}}

    def _extra_state(self) -> dict[str, Any]:
        # The buffer is saved with the model (K trajectories): it is what the discriminator imitates.
        state = {"surrogate": self.surrogate.state_dict(), "imitation_weight": self.trainer.imitation_weight}
        cloner = self.trainer.buffer_cloner
        if cloner is not None:  # the buffer cloning's Adam moments and shuffling stream, to resume as it was
            state["buffer_cloner"] = {"optimizer": cloner.optimizer.state_dict(), "rng": cloner.rng.bit_generator.state}
        return state

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        self.surrogate.load_state_dict(state["surrogate"])
        if self.trainer.gate_by_buffer_quality:
            self.trainer.set_imitation_weight(state.get("imitation_weight", self.surrogate.quality()))
        cloner = self.trainer.buffer_cloner
        if cloner is not None and "buffer_cloner" in state:
            cloner.optimizer.load_state_dict(state["buffer_cloner"]["optimizer"])
            cloner.rng.bit_generator.state = state["buffer_cloner"]["rng"]
