r"""DYNAIL: AIRL, plus ``eta * clip(DD)`` on *every* sample's logit, DD from expert-vs-generator classifiers.

DYNAIL (Dynamics Adapted Imitation Learning; Panda-Shawn/DYNAIL, TMLR 2023, built on
imitation) is the closest published peer of ODIRL. What it does, as its public code does it
(its paper's text was not available to us; the equations below are the code's arithmetic):

- two domain classifiers, ``q(gen|s,a)`` and ``q(gen|s,a,s')``, are trained by cross-entropy
  to tell the *generator's* transitions (label 1; target) from the *expert's* (label 0; the
  demonstrations, source), with Gaussian input noise of std 1.0, one step of each per
  discriminator update; no source interaction at all;
- the discriminator's logit, on expert and generator samples alike, is

  .. math::  \operatorname{logit} D = f(s, a, s') + \eta\,\operatorname{clip}(DD, -5, 5) - \log\pi,

  with :math:`DD = \log q(gen|s,a,s')/q(exp|s,a,s') - \log q(gen|s,a)/q(exp|s,a)`, which has
  ODIRL's orientation, :math:`\log p_{target} - \log p_{source}` (the generator acts in the target);
- the generator is trained on ``clip(f, -20, 20)``.

Its scripts use ``eta`` 64 (maze) and 256 (HalfCheetah, Ant); the class default there is 0.01.
Ours is 256, and ``zoo_configs/dynail.yml`` sets each pair's.

What differs from its code, and why: the classifiers are ODIRL's
(:class:`~sb3_odirl.dynamics.DynamicsDifference`: DARC's residual form, in which DD is the
(s, a, s') head's logit offset; DYNAIL's code trains its (s, a, s') net as a classifier on its
own and then reads it as that residual, so its term is the (s, a, s') classifier's whole
logit), and the generator, the reward net and the discriminator are the facade's, shared with
every method on a pair (DYNAIL's code also noises the discriminator's inputs and uses an
unshaped reward net). Only the correction is DYNAIL's.

Compared with ODIRL (paper): the same DD, but on both classes' logits (ODIRL: expert samples
only, no clip), estimated without source rollouts, and with the opposite effect on ``f``: at
the discriminator's optimum ``f`` absorbs ``-(1 + eta) DD`` (AIRL's own ``-DD`` amplified),
which rewards transitions that behave as in the source, where ODIRL's expert term aims to
remove the ``-DD`` AIRL absorbs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch as th
from imitation.data import rollout
from imitation.rewards.reward_nets import ForwardWrapper, RewardNet

from sb3_odirl.baselines import AIRL as AIRLFacade
from sb3_odirl.dynamics import DynamicsDifference
from sb3_odirl.odirl import ODIRL, ODIRLTrainer
from sb3_odirl.validation import check_number

#: DYNAIL's code: the clip of DD in the logit and of ``f`` in the generator's reward.
DD_CLIP, REWARD_CLIP = 5.0, 20.0


def dynail_logit_offsets(
    dd_expert: th.Tensor, dd_gen: th.Tensor, eta: float, dd_clip: float = DD_CLIP
) -> tuple[th.Tensor, th.Tensor]:
    """DYNAIL's terms on the AIRL logits ``f - log pi``: ``eta * clip(DD, -dd_clip, dd_clip)`` on both classes.

    :param dd_expert: DD of the expert samples, shape (B,).
    :param dd_gen: DD of the generator samples, shape (B,).
    :param eta: scale of the term (>= 0; 0 is AIRL).
    :param dd_clip: DD is clipped to ``[-dd_clip, dd_clip]`` (its code: 5).
    """
    return eta * dd_expert.clamp(-dd_clip, dd_clip), eta * dd_gen.clamp(-dd_clip, dd_clip)


class ClippedRewardNet(ForwardWrapper):
    """A reward net whose output is clipped to ``[-clip, clip]`` (DYNAIL's generator reward)."""

    def __init__(self, base: RewardNet, clip: float) -> None:
        super().__init__(base)
        self.clip = clip

    def forward(self, state: th.Tensor, action: th.Tensor, next_state: th.Tensor, done: th.Tensor) -> th.Tensor:
        """The base net's reward, clipped."""
        return self.base(state, action, next_state, done).clamp(-self.clip, self.clip)


class DYNAILTrainer(ODIRLTrainer):
    """imitation's AIRL with DYNAIL's term on every logit; ODIRL's trainer without source rollouts.

    ``B_source`` holds the demonstrations (added by :class:`DYNAIL`), ``B_target`` the
    generator's transitions; the classifiers train after each generator round and DD enters
    the logits once they have had ``dd_warmup_updates`` updates.

    :param eta: scale of the term (DYNAIL's ``eta``).
    :param dd_clip: clip of DD in the term.
    :param reward_clip: the generator's reward is ``clip(f, -reward_clip, reward_clip)``.
    :param kwargs: :class:`~sb3_odirl.odirl.ODIRLTrainer`'s (without the source's and the correction's).
    """

    def __init__(self, *, eta: float, dd_clip: float = DD_CLIP, reward_clip: float = REWARD_CLIP, **kwargs: Any):
        check_number("eta", eta, low=0, hint="0 is plain AIRL")
        check_number("reward_clip", reward_clip, low=0, low_open=True)
        self.reward_clip = reward_clip  # read by reward_train while imitation's constructor wraps the env
        super().__init__(
            source_venv=None, source_ratio=1, source_budget=0, dd_warmup_source=0, alpha=eta, dd_clip=dd_clip, **kwargs
        )
        self.eta = eta

    @property
    def reward_train(self) -> RewardNet:
        """``clip(f)``, the generator's reward; the discriminator trains the unclipped ``f`` inside it."""
        clipped = getattr(self, "_clipped_reward", None)
        if clipped is None or clipped.base is not self._reward_net:
            clipped = self._clipped_reward = ClippedRewardNet(self._reward_net, self.reward_clip)
        return clipped

    def _offsets(self, expert: Mapping, gen: Mapping) -> tuple[th.Tensor, th.Tensor]:
        if not self.dd_active:
            return super()._offsets(expert, gen)  # zeros: exactly AIRL
        return dynail_logit_offsets(self._dd(expert), self._dd(gen), self.eta, self.dd_clip)


class DYNAIL(ODIRL):
    """DYNAIL, SB3-style: ``DYNAIL("MlpPolicy", "OdirlPointMaze-target-v1").learn(200_000)``.

    AIRL (:class:`~sb3_odirl.baselines.AIRL`) trained in the target on the source
    demonstrations, with ``eta * clip(DD)`` on the logits of both classes and DD from
    classifiers of expert vs generator transitions (:class:`DYNAILTrainer`; the module's
    docstring says what is DYNAIL's and what differs from its code). It takes no source
    steps. It shares ODIRL's classifier machinery, state and save format (hence the
    subclass), not ODIRL's correction or its source rollouts.

    :param eta: scale of the term (DYNAIL's scripts: 64 on its maze, 256 on locomotion).
    :param dd_clip: DD is clipped to ``[-dd_clip, dd_clip]`` in the term (its code: 5).
    :param reward_clip: the generator's reward is ``clip(f, +-reward_clip)`` (its code: 20).
    :param classifier_updates_per_round: classifier updates after each generator round; None
        for ``n_disc_updates_per_round`` (its code: one per discriminator update).
    :param dd_warmup_updates: DD stays off until the classifiers have had this many updates
        (its code: none).
    :param classifier_kwargs: passed to :class:`~sb3_odirl.dynamics.DynamicsDifference`; the
        defaults are its code's: 256x256, input noise 1.0 in training, Adam 1e-3, one
        discriminator batch (``demo_batch_size``) per class, buffers as large as the
        demonstrations (so ``B_target`` holds as many of the latest generator transitions).
    :param kwargs: see :class:`~sb3_odirl.baselines.AIRL`.
    """

    algo_name = "DYNAIL"
    trainer_class = DYNAILTrainer

    def __init__(
        self,
        policy: Any = "MlpPolicy",
        env: Any = "OdirlPointMaze-target-v1",
        demonstrations: Any = None,
        *,
        eta: float = 256.0,
        dd_clip: float = DD_CLIP,
        reward_clip: float = REWARD_CLIP,
        classifier_updates_per_round: int | None = None,
        dd_warmup_updates: int = 0,
        classifier_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        check_number("eta", eta, low=0, hint="0 is plain AIRL")
        check_number("dd_clip", dd_clip, low=0, low_open=True)
        check_number("reward_clip", reward_clip, low=0, low_open=True)
        check_number("classifier_updates_per_round", classifier_updates_per_round, low=1, integer=True, optional=True)
        check_number("dd_warmup_updates", dd_warmup_updates, low=0, integer=True)
        self.dynail_kwargs = dict(
            eta=eta, dd_clip=dd_clip, reward_clip=reward_clip, dd_warmup_updates=dd_warmup_updates
        )
        self.classifier_updates_per_round = classifier_updates_per_round
        self.classifier_kwargs = dict(classifier_kwargs or {})
        self._subclass_kwargs = {
            **self.dynail_kwargs,
            "classifier_updates_per_round": classifier_updates_per_round,
            "classifier_kwargs": self.classifier_kwargs,
        }
        self.target_replay, self.source_env, self.source_ratio = None, None, None
        # ODIRL's constructor is for ODIRL's arguments; DYNAIL's parts are built in the hooks below.
        AIRLFacade.__init__(self, policy, env, demonstrations, **kwargs)

    def _check_extra_args(self) -> None:
        transitions = rollout.flatten_trajectories(list(self.demonstrations))
        defaults = {
            "hidden_sizes": (256, 256),
            "input_noise": 1.0,
            "learning_rate": 1e-3,
            "batch_size": self._init_kwargs["demo_batch_size"],
            "buffer_size": len(transitions),
            "device": self.device,  # the model's
        }
        spaces_args = (self.env.observation_space, self.env.action_space)
        self.dynamics = DynamicsDifference(*spaces_args, seed=self.seed, **{**defaults, **self.classifier_kwargs})
        # The demonstrations are source transitions: B_source, once.
        self.dynamics.add_source(transitions.obs, transitions.acts, transitions.next_obs)

    def _make_trainer(self, **kwargs: Any) -> DYNAILTrainer:
        updates = self.classifier_updates_per_round or kwargs["n_disc_updates_per_round"]
        return DYNAILTrainer(
            dynamics=self.dynamics, classifier_updates_per_round=updates, seed=self.seed, **self.dynail_kwargs, **kwargs
        )
