"""AIRL and GAIL with the same SB3-style face as ODIRL (plain imitation underneath).

In the off-dynamics setting they are trained in the target on the source's
demonstrations, as the paper's baselines are.
"""

from __future__ import annotations

from typing import Any

from imitation.algorithms.adversarial import airl as imitation_airl
from imitation.algorithms.adversarial import gail as imitation_gail
from imitation.rewards.reward_nets import BasicRewardNet, BasicShapedRewardNet, RewardNet
from imitation.util.networks import RunningNorm

from sb3_odirl.adversarial import AdversarialAlgorithm


class AIRL(AdversarialAlgorithm):
    """Adversarial IRL (Fu et al., 2018) through imitation's ``AIRL``, SB3-style.

    The reward net is imitation's ``BasicShapedRewardNet``, ``f = g + gamma h(s') - h(s)``
    with the generator's gamma, inputs normalized by a ``RunningNorm``.

    :param state_only: ``g(s)`` instead of ``g(s, a)`` (the paper's choice for its reward plots).
    :param kwargs: see :class:`~sb3_odirl.adversarial.AdversarialAlgorithm`.
    """

    algo_name = "AIRL"
    trainer_class: type = imitation_airl.AIRL

    def __init__(
        self,
        policy: Any = "MlpPolicy",
        env: Any = "OdirlPointMaze-target-v0",
        demonstrations: Any = None,
        *,
        state_only: bool = True,
        **kwargs: Any,
    ) -> None:
        self.state_only = state_only
        self._subclass_kwargs = {**getattr(self, "_subclass_kwargs", {}), "state_only": state_only}
        super().__init__(policy, env, demonstrations, **kwargs)

    def _make_reward_net(self, kwargs: dict[str, Any]) -> RewardNet:
        kwargs.setdefault("normalize_input_layer", RunningNorm)
        return BasicShapedRewardNet(
            self.env.observation_space,
            self.env.action_space,
            use_state=True,
            use_action=not self.state_only,
            use_next_state=False,
            use_done=False,
            discount_factor=self.generator.gamma,
            **kwargs,
        )

    def _make_trainer(self, **kwargs: Any) -> Any:
        return self.trainer_class(**kwargs)


class GAIL(AdversarialAlgorithm):
    """Generative adversarial imitation learning (Ho & Ermon, 2016) through imitation's ``GAIL``, SB3-style.

    :param kwargs: see :class:`~sb3_odirl.adversarial.AdversarialAlgorithm`.
    """

    algo_name = "GAIL"

    def _make_reward_net(self, kwargs: dict[str, Any]) -> RewardNet:
        kwargs.setdefault("normalize_input_layer", RunningNorm)
        return BasicRewardNet(self.env.observation_space, self.env.action_space, **kwargs)

    def _make_trainer(self, **kwargs: Any) -> Any:
        return imitation_gail.GAIL(**kwargs)
