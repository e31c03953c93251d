"""The paper's "AIRL on source" baselines: AIRL in the source for ODIRL's source steps, its g(s) in the target."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_odirl import AIRLOnSource
from sb3_odirl.transfer import source_rounds

PAPER_MAZE = "OdirlPointMaze-target-v1"
AIRL_TINY = dict(
    batch_size=64,
    n_epochs=2,
    demo_batch_size=64,
    n_disc_updates_per_round=2,
    policy_kwargs=dict(net_arch=[16]),
    reward_net_kwargs=dict(reward_hid_sizes=(16,), potential_hid_sizes=(16,)),
)
PPO_TINY = dict(n_steps=128, batch_size=64, n_epochs=1, n_envs=2, policy_kwargs=dict(net_arch=[16]))


def test_source_rounds_come_as_close_to_the_budget_as_whole_rounds_allow():
    for steps in (1, 300, 2048, 2049, 6621, 33_333):
        rounds, per_round = source_rounds(steps)
        assert per_round <= 2048 and 0 <= steps - rounds * per_round < rounds
    assert source_rounds(6621) == (4, 1655)


def test_source_stage_once_then_the_target_generator_on_the_frozen_g(tmp_path):
    model = AIRLOnSource(
        "MlpPolicy",
        PAPER_MAZE,
        source_steps=300,
        update_multiplier=3,
        airl_kwargs=AIRL_TINY,
        ppo_kwargs=PPO_TINY,
        seed=0,
    )
    model.learn(256)
    source = model.source_airl
    assert model.source_steps == 300 and source.env_id == "OdirlPointMaze-source-v1"
    # N x the updates per source transition: the generator's epochs and the discriminator's updates.
    assert source.generator.n_epochs == 3 * 2 and source.trainer.n_disc_updates_per_round == 3 * 2
    assert model.num_timesteps == 256 and model.generator.n_envs == 2
    # The target generator is rewarded by the source AIRL's g, frozen.
    obs = np.random.default_rng(0).uniform(-0.1, 0.7, size=(50, 4))
    acts, dones = np.zeros((50, 2)), np.zeros(50, dtype=bool)
    np.testing.assert_allclose(
        model.env.learned_reward(obs, acts, obs, dones), source.reward(obs, acts, obs, shaped=False), rtol=1e-6
    )
    model.learn(256)  # later calls train the target generator only
    assert model.source_steps == 300 and model.num_timesteps == 512
    model.save(tmp_path / "aos.zip")
    loaded = AIRLOnSource.load(tmp_path / "aos.zip")
    assert (loaded.source_steps, loaded.num_timesteps) == (300, 512)
    probe = obs[:5].astype(np.float32)
    np.testing.assert_array_equal(
        loaded.predict(probe, deterministic=True)[0], model.predict(probe, deterministic=True)[0]
    )
    np.testing.assert_allclose(loaded.reward(obs, acts, obs, shaped=False), source.reward(obs, acts, obs, shaped=False))


def test_default_source_budget_is_odirls_and_bad_input_is_refused():
    model = AIRLOnSource("MlpPolicy", PAPER_MAZE, airl_kwargs=AIRL_TINY, ppo_kwargs=PPO_TINY, seed=0).learn(2048)
    rounds, per_round = source_rounds(2048 // 30)  # the pair's r = 30, as ODIRL would take
    assert model.source_steps == rounds * per_round == 68
    with pytest.raises(ValueError, match="is the source of OdirlPointMaze"):
        AIRLOnSource("MlpPolicy", "OdirlPointMaze-source-v1")
    with pytest.raises(ValueError, match="update_multiplier"):
        AIRLOnSource("MlpPolicy", PAPER_MAZE, update_multiplier=0)
    with pytest.raises(RuntimeError, match="call learn"):
        AIRLOnSource("MlpPolicy", PAPER_MAZE).predict(np.zeros((1, 4)))


def test_benchmark_method_takes_odirls_source_steps_and_checkpoints(tmp_path):
    from sb3_odirl.benchmark.methods import train_and_evaluate

    overrides = {"n_steps": 64, "n_envs": 2, "batch_size": 64, "n_epochs": 1}
    hard_maze = "OdirlPointMazeHardExploration-target-v0"  # its source AIRL has no BC pretraining: quick
    r = train_and_evaluate(
        "AIRL on source (Nx)", 0, 6 * 128, 2, 1, str(tmp_path), overrides, False, hard_maze, str(tmp_path / "ck")
    )
    assert [h["target_steps"] for h in r["history"]] == [384, 768]
    rounds, per_round = source_rounds(768 // 30)
    assert r["source_steps"] == rounds * per_round and r["reward_grid"] is not None
    (folder,) = (tmp_path / "ck").iterdir()
    (model_file,) = folder.glob("model_*.zip")  # the checkpoint at the last evaluation point
    saved = AIRLOnSource.load(model_file)
    assert saved.source_steps == r["source_steps"] and saved.num_timesteps == 768
    assert saved.source_airl.generator.n_epochs == 5 * 30  # the generator's 5 epochs, times the maze's r
    assert saved.source_airl.trainer.n_disc_updates_per_round == 4 * 30


def test_the_target_generator_scales_its_reward_as_the_facades_do(tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    ppo_kwargs = {**PPO_TINY, "normalize_policy_reward": True, "gamma": 0.9}
    model = AIRLOnSource(
        "MlpPolicy", PAPER_MAZE, source_steps=300, airl_kwargs=AIRL_TINY, ppo_kwargs=ppo_kwargs, seed=0
    )
    model.learn(256)
    norm = model.get_vec_normalize_env()
    assert isinstance(norm, VecNormalize) and norm.norm_reward and not norm.norm_obs and norm.gamma == 0.9
    assert norm.ret_rms.count > 100  # it scaled the frozen g's rewards of the 256 target steps
    model.save(tmp_path / "aos.zip")
    loaded = AIRLOnSource.load(tmp_path / "aos.zip").get_vec_normalize_env().ret_rms
    assert (loaded.mean, loaded.var, loaded.count) == (norm.ret_rms.mean, norm.ret_rms.var, norm.ret_rms.count)
