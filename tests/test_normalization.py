"""The normalization imitation's recipes use, on the generator's side only: rewards, policy features."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from imitation.policies.base import NormalizeFeaturesExtractor
from stable_baselines3.common.env_util import make_vec_env

from sb3_odirl import AIRL, BC, GAIL, ODIRL
from sb3_odirl.benchmark.diagnostics import expert_transitions
from tests.test_odirl import MAZE, TINY, TINY_DD, record_disc_losses

GAIL_TINY = {k: v for k, v in TINY.items() if k != "reward_net_kwargs"}  # those are AIRL's shaped net's


def first_round_disc_loss(model) -> float:
    """The first discriminator loss of the first round (the generator's first rollout precedes it)."""
    losses = record_disc_losses(model)
    model.learn(256)
    return losses[0]


def test_output_normalization_gives_the_generator_rewards_of_mean_0_and_std_1(maze_demos):
    normed = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=True, **TINY)
    generator_reward = normed.trainer.venv_wrapped.reward_fn  # what each generator step is rewarded by
    rng = np.random.default_rng(0)
    space = normed.env.observation_space

    def batch(n: int = 256) -> tuple[np.ndarray, ...]:  # i.i.d. transitions over the maze (a fixed net)
        obs = rng.uniform([-2.5, -3.0, -1, -1], [2.5, 3.0, 1, 1], size=(n, *space.shape))
        acts = rng.uniform(-1, 1, size=(n, 2))
        return obs, acts, obs + rng.normal(scale=0.05, size=obs.shape), np.zeros(n, dtype=bool)

    batches = [batch() for _ in range(20)]
    normalized = np.concatenate([generator_reward(*b) for b in batches][4:])  # once the statistics settled
    raw = np.concatenate([normed.trainer.reward_train.predict_processed(*b) for b in batches[4:]])
    assert abs(normalized.mean()) < 0.1 and 0.9 < normalized.std() < 1.1
    assert raw.std() < 0.5  # the untrained net's own scale, far from 1
    norm = normed.generator_reward_norm.normalize_output_layer
    assert norm.count.item() == 20 * 256
    # And the generator's env steps go through it: each step updates the statistics once per env.
    venv = normed.trainer.venv_train
    venv.reset()
    for _ in range(10):
        venv.step(np.stack([venv.action_space.sample()]))
    assert norm.count.item() == 20 * 256 + 10


def test_generator_side_options_leave_the_discriminator_and_dd_alone(maze_demos):
    # The first round's generator samples are the same with and without the options (same seed,
    # same policy for the rollout), so whatever the discriminator and the classifiers compute
    # from them must be the same too.
    # Each model is built (which seeds everything) right before its run.
    losses = [
        first_round_disc_loss(GAIL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=flag, **GAIL_TINY))
        for flag in (False, True)
    ]
    assert losses[0] == losses[1]
    odirl = [
        ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=flag, **TINY, **TINY_DD).learn(256)
        for flag in (False, True)
    ]
    obs, acts, next_obs = (a[:300] for a in expert_transitions(maze_demos))
    np.testing.assert_array_equal(odirl[0].dynamics.dd(obs, acts, next_obs), odirl[1].dynamics.dd(obs, acts, next_obs))
    # The learned reward users read is the raw net's, not the generator's normalized one.
    np.testing.assert_array_equal(
        odirl[1].reward(obs, acts, next_obs), odirl[1].trainer.reward_train.predict(obs, acts, next_obs, np.zeros(300))
    )


@pytest.mark.parametrize("cls", [AIRL, ODIRL])
def test_the_policys_running_norm_counts_the_discriminators_batches_only_as_imitation_does(cls, maze_demos, tmp_path):
    """PPO's update counts its rollouts once per epoch; the discriminator adds 2 x demo_batch_size per update."""
    extra = TINY_DD if cls is ODIRL else {}
    ppo_counts = TINY["n_epochs"] * TINY["n_steps"]  # one env: a round's rollout, once per epoch
    disc_counts = TINY["n_disc_updates_per_round"] * 2 * TINY["demo_batch_size"]  # expert + generator rows
    for sees, expected in ((True, ppo_counts + disc_counts), (False, ppo_counts)):
        model = cls("MlpPolicy", MAZE, maze_demos, seed=0, normalize_policy_features=True,
                    policy_norm_sees_demonstrations=sees, **TINY, **extra).learn(256)  # fmt: skip
        assert model.generator.policy.features_extractor.normalize.count.item() == expected
        # The training mode PPO's update left, given back after the discriminator's updates.
        assert model.generator.policy.training
    model.save(tmp_path / "m.zip")
    assert cls.load(tmp_path / "m.zip").policy_norm_sees_demonstrations is False


def test_save_load_keeps_the_normalizers_state(maze_demos, tmp_path):
    kwargs = dict(normalize_reward_output=True, normalize_policy_features=True, normalize_policy_reward=True, **TINY)
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **kwargs).learn(512)
    out_norm = model.generator_reward_norm.normalize_output_layer
    features = model.generator.policy.features_extractor
    assert isinstance(features, NormalizeFeaturesExtractor) and features.normalize.count.item() > 0
    assert out_norm.count.item() == 512
    model.save(tmp_path / "m.zip")
    loaded = AIRL.load(tmp_path / "m.zip")
    for a, b in ((out_norm, loaded.generator_reward_norm.normalize_output_layer),
                 (features.normalize, loaded.generator.policy.features_extractor.normalize)):  # fmt: skip
        for name in ("running_mean", "running_var", "count"):
            assert th.equal(getattr(a, name), getattr(b, name)), name
    returns, loaded_returns = model.policy_return_norm.ret_rms, loaded.policy_return_norm.ret_rms
    assert returns.count > 512 and (loaded_returns.mean, loaded_returns.var, loaded_returns.count) == (
        returns.mean, returns.var, returns.count)  # fmt: skip
    obs = maze_demos[0].obs[:5].astype(np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])


def test_return_normalization_scales_rewards_exactly_as_vec_normalize(maze_demos):
    # SB3's VecNormalize(norm_reward=True) on real env steps over episode ends (300 steps), and the
    # callback on the same raw rewards and ends: the same rewards out.
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_odirl.callbacks import ReturnNormalizingCallback

    venv = VecNormalize(make_vec_env(MAZE, n_envs=2, seed=0), norm_obs=False, norm_reward=True, gamma=0.9)
    venv.reset()
    callback = ReturnNormalizingCallback(gamma=0.9)
    rng, ends = np.random.default_rng(0), 0
    for _ in range(700):
        _, scaled, dones, _ = venv.step(rng.uniform(-1, 1, size=(2, 2)).astype(np.float32))
        rewards = venv.get_original_reward().astype(np.float32)
        callback.locals = {"rewards": rewards, "dones": dones}
        callback._on_step()
        np.testing.assert_allclose(rewards, scaled, rtol=1e-5)
        ends += int(dones.sum())
    assert ends == 4  # two episode ends (300 steps) per env: the returns restart as VecNormalize's


def test_return_normalization_scales_the_whole_logit_the_generator_maximizes(maze_demos):
    # With policy_reward="logit", PPO must store (f - log pi) / sqrt(var(R)): -log pi scaled with f.
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_odirl.callbacks import next_observations

    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, policy_reward="logit", normalize_policy_reward=True, **TINY)
    seen: list[tuple[np.ndarray, np.ndarray]] = []

    class Record(BaseCallback):  # runs after the facade's reward callbacks, as a user's would
        def _on_step(self) -> bool:
            loc = self.locals
            next_obs = next_observations(loc["new_obs"], loc["dones"], loc["infos"])
            f = self.model.trainer.reward_train.predict_processed(
                loc["obs_tensor"].numpy(), loc["clipped_actions"], next_obs, loc["dones"]
            )
            logit = f - loc["log_probs"].numpy()
            scale = np.sqrt(self.model.policy_return_norm.ret_rms.var + 1e-8)
            seen.append((loc["rewards"].copy(), np.clip(logit / scale, -10, 10), logit))
            return True

    model.learn(512, callback=Record())
    stored, expected, unscaled = (np.concatenate(a) for a in zip(*seen, strict=True))
    assert len(stored) == 512
    np.testing.assert_allclose(stored, expected, rtol=1e-4, atol=1e-5)
    assert model.policy_return_norm.ret_rms.count == pytest.approx(512, abs=1e-3)  # one update per step
    assert not np.allclose(stored, unscaled, rtol=0.1)  # a scale that matters


def test_reward_input_normalization_can_be_turned_off(maze_demos):
    on = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY)
    off = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_input=False, **TINY)
    assert any("RunningNorm" in type(m).__name__ for m in on.reward_net.modules())
    assert not any("RunningNorm" in type(m).__name__ for m in off.reward_net.modules())


def test_normalization_options_refuse_what_they_cannot_do(maze_demos):
    with pytest.raises(ValueError, match="would scale f but not log pi"):
        AIRL("MlpPolicy", MAZE, maze_demos, policy_reward="logit", normalize_reward_output=True, **TINY)
    with pytest.raises(ValueError, match="already has features_extractor_class=FlattenExtractor"):
        from stable_baselines3.common.torch_layers import FlattenExtractor

        AIRL("MlpPolicy", MAZE, maze_demos, normalize_policy_features=True,
             **{**TINY, "policy_kwargs": {"features_extractor_class": FlattenExtractor}})  # fmt: skip
    with pytest.raises(ValueError, match="SAC replays relabelled rewards"):
        AIRL("MlpPolicy", MAZE, maze_demos, normalize_policy_reward=True, generator_class="SAC",
             gen_train_timesteps=256, gen_replay_buffer_capacity=256, demo_batch_size=128)  # fmt: skip
    with pytest.raises(ValueError, match="would scale the rewards twice"):
        from stable_baselines3.common.vec_env import VecNormalize

        AIRL("MlpPolicy", VecNormalize(make_vec_env(MAZE, n_envs=1)), maze_demos, normalize_policy_reward=True, **TINY)
    with pytest.raises(TypeError, match="normalize_reward_output must be True or False"):
        AIRL("MlpPolicy", MAZE, maze_demos, normalize_reward_output="yes", **TINY)
    bc = BC("MlpPolicy", MAZE, maze_demos, batch_size=64, normalize_policy_features=True)
    assert isinstance(bc.policy.features_extractor, NormalizeFeaturesExtractor)


def test_plain_ppo_return_normalization_discounts_with_the_ppo_gamma():
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_odirl.benchmark.methods import normalized_returns

    env = make_vec_env("OdirlPointMaze-target-v1", n_envs=1, seed=0)
    assert normalized_returns(env, {}) is env  # off unless asked for
    for given, used in [({}, 0.99), ({"gamma": 0.95}, 0.95), ({"gamma": 0.0}, 0.0)]:  # 0.99: SB3's PPO default
        kwargs = {"normalize_policy_reward": True, **given}
        wrapped = normalized_returns(env, kwargs)
        assert wrapped.gamma == used and wrapped.norm_reward and not wrapped.norm_obs
        assert "normalize_policy_reward" not in kwargs  # popped: PPO itself does not take it
    env.close()
