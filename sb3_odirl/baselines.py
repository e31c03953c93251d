"""AIRL and GAIL with the same SB3-style face as ODIRL (plain imitation underneath).

In the off-dynamics setting they are trained in the target on the source's
demonstrations, as the paper's baselines are.
"""

from __future__ import annotations

from typing import Any, Literal

from imitation.algorithms.adversarial import airl as imitation_airl
from imitation.algorithms.adversarial import gail as imitation_gail
from imitation.rewards.reward_nets import BasicRewardNet, BasicShapedRewardNet, RewardNet
from imitation.util.networks import RunningNorm
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

from sb3_odirl.adversarial import AdversarialAlgorithm
from sb3_odirl.callbacks import PolicyLogitRewardCallback

#: The generator's reward: imitation's ``f``, or the AIRL paper's logit ``f - log pi``.
POLICY_REWARDS = ("f", "logit")


class AIRL(AdversarialAlgorithm):
    """Adversarial IRL (Fu et al., 2018) through imitation's ``AIRL``, SB3-style.

    The reward net is imitation's ``BasicShapedRewardNet``, ``f = g + gamma h(s') - h(s)``
    with the generator's gamma, inputs normalized by a ``RunningNorm``.

    :param state_only: ``g(s)`` instead of ``g(s, a)`` (the paper's choice for its reward plots).
    :param policy_reward: what the generator maximizes. ``"f"`` (default): imitation's AIRL,
        the shaped reward ``f``, with ``-log pi`` left to the generator's ``ent_coef``.
        ``"logit"``: the AIRL paper's and ODIRL's ``log D - log(1 - D) = f - log pi(a|s)``
        (:class:`~sb3_odirl.callbacks.PolicyLogitRewardCallback`; an on-policy generator,
        and no VecNormalize reward normalization, which would scale ``f`` but not ``log pi``).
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
        policy_reward: Literal["f", "logit"] = "f",
        **kwargs: Any,
    ) -> None:
        if policy_reward not in POLICY_REWARDS:
            raise ValueError(f"policy_reward must be one of {POLICY_REWARDS}, got {policy_reward!r}.")
        self.state_only, self.policy_reward = state_only, policy_reward
        self._subclass_kwargs = {
            **getattr(self, "_subclass_kwargs", {}),
            "state_only": state_only,
            "policy_reward": policy_reward,
        }
        super().__init__(policy, env, demonstrations, **kwargs)
        if policy_reward == "logit":
            self._reward_the_logit()

    def _reward_the_logit(self) -> None:
        """Train the generator on ``f - log pi`` (checked before any training)."""
        if not isinstance(self.generator, OnPolicyAlgorithm):
            raise ValueError(
                f"policy_reward='logit' needs an on-policy generator (PPO) that records log pi per step; "
                f"got {type(self.generator).__name__}. Use policy_reward='f' with it."
            )
        norm = self.get_vec_normalize_env()
        if norm is not None and norm.norm_reward:
            raise ValueError(
                "policy_reward='logit' with VecNormalize(norm_reward=True) would scale f but not log pi; "
                "use norm_reward=False (or normalize: \"{'norm_reward': False}\" in the zoo)."
            )
        trainer = self.trainer
        trainer.gen_callback = CallbackList([c for c in (trainer.gen_callback, PolicyLogitRewardCallback()) if c])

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
