"""The PPO-update diagnostic: how the value loss's gradient grows with the reward's scale, the policy's does not."""

from __future__ import annotations

import pytest
from gymnasium.wrappers import TransformReward
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from sb3_odirl.benchmark.ppo_update import gradient_split

PAPER_MAZE = "OdirlPointMaze-target-v1"


def split_at_reward_scale(scale: float) -> dict[str, float]:
    env = make_vec_env(
        PAPER_MAZE, n_envs=1, seed=0, wrapper_class=TransformReward, wrapper_kwargs={"f": lambda r: scale * r}
    )
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, seed=0, policy_kwargs={"net_arch": [16, 16]})
    return gradient_split(model)


def test_the_value_gradient_scales_with_the_reward_and_the_clip_starves_the_policy():
    small, large = split_at_reward_scale(100.0), split_at_reward_scale(1000.0)
    # The same rollout (same seed), rewards 10x: returns 10x, the value loss's gradient about 10x
    # (the untrained value net's outputs are negligible next to either), the policy loss's unchanged
    # (normalized advantages), and the clip scales the whole step down about 10x more.
    assert large["return_mean"] == pytest.approx(10 * small["return_mean"], rel=1e-4)
    assert 9 < large["value_grad_norm"] / small["value_grad_norm"] < 11
    assert large["policy_grad_norm"] == pytest.approx(small["policy_grad_norm"], rel=0.02)
    assert large["clip_scale"] < small["clip_scale"] / 8 and small["clip_scale"] < 1
    assert large["policy_share_below_eps"] >= small["policy_share_below_eps"]
    assert small["max_grad_norm"] == 0.5  # SB3's default, what the clip was measured against


def test_a_facade_is_measured_on_the_rewards_its_generator_trains_on(maze_demos):
    from sb3_odirl import AIRL
    from tests.test_odirl import MAZE, TINY

    def reward_mean(**kwargs) -> float:
        return gradient_split(AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY, **kwargs))["reward_mean"]

    f, logit = reward_mean(), reward_mean(policy_reward="logit")
    # The same rollout; the logit's -log pi of 2-D actions at std 1 is about +2.8 nats per step.
    assert 2.0 < logit - f < 3.6
