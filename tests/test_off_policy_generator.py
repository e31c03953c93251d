"""An off-policy generator (SAC): rounds of ``gen_train_timesteps``, replayed rewards relabelled, buffers kept."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC

from sb3_odirl import AIRL, GAIL, ODIRL
from sb3_odirl.adversarial import OFF_POLICY_ROUND_STEPS

MAZE = "OdirlPointMazeHardExploration-target-v0"
#: A tiny SAC generator: a round is 200 target steps.
TINY_SAC = dict(
    generator_class=SAC,
    generator_kwargs=dict(learning_starts=50, buffer_size=2000, batch_size=32),
    policy_kwargs=dict(net_arch=[16, 16]),
    demo_batch_size=64,
    n_disc_updates_per_round=2,
    gen_train_timesteps=200,
)


def replayed(model, n=64):
    """Transitions sampled from the generator's replay buffer, as SAC's update draws them."""
    th.manual_seed(0)
    np.random.seed(0)  # noqa: NPY002 (SB3 draws the indices from the global stream)
    return model.generator.replay_buffer.sample(n)


@pytest.mark.parametrize("normalize_reward_output", [False, True])
def test_replayed_rewards_are_the_current_learned_reward(maze_demos, normalize_reward_output):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=normalize_reward_output, **TINY_SAC)
    model.learn(400)
    assert model.trainer.gen_train_timesteps == 200 and model.num_timesteps == 400
    stored = model.generator.replay_buffer.replay_buffer.rewards[:400].copy()
    with th.no_grad():  # move the discriminator: the rewards stored at collection are now stale
        for p in model.reward_net.parameters():
            p.add_(0.5 * th.randn_like(p))
    norm = model.generator_reward_norm
    count = None if norm is None else norm.normalize_output_layer.count.clone()
    batch = replayed(model)
    obs, acts, next_obs = (x.cpu().numpy() for x in (batch.observations, batch.actions, batch.next_observations))
    dones = batch.dones.cpu().numpy().reshape(-1)
    reward_train = model.trainer.reward_train
    expected = (norm or reward_train).predict_processed(
        obs, acts, next_obs, dones, **({"update_stats": False} if norm else {})
    )
    np.testing.assert_allclose(batch.rewards.cpu().numpy().reshape(-1), expected, rtol=1e-5, atol=1e-6)
    assert not np.isin(batch.rewards.cpu().numpy().reshape(-1), stored).any()  # none of the stored values
    if norm is not None:  # resampling reads the output normalization, it does not count the samples
        assert th.equal(norm.normalize_output_layer.count, count)


def test_rounds_are_gen_train_timesteps_long(maze_demos):
    default = AIRL(
        "MlpPolicy", MAZE, maze_demos, seed=0, **{k: v for k, v in TINY_SAC.items() if k != "gen_train_timesteps"}
    )
    assert default.trainer.gen_train_timesteps == OFF_POLICY_ROUND_STEPS
    ppo = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, n_steps=128, n_envs=2, demo_batch_size=64)
    assert ppo.trainer.gen_train_timesteps == 256  # one PPO rollout
    explicit = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, n_steps=128, demo_batch_size=64, gen_train_timesteps=384)
    assert explicit.trainer.gen_train_timesteps == 384
    with pytest.raises(ValueError, match="gen_train_timesteps"):
        AIRL("MlpPolicy", MAZE, maze_demos, **{**TINY_SAC, "gen_train_timesteps": 0})


def test_generator_class_by_name_as_yaml_writes_it(maze_demos):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **{**TINY_SAC, "generator_class": "SAC"})
    assert type(model.generator) is SAC and model.trainer.gen_train_timesteps == 200
    with pytest.raises(ValueError, match=r"'Sac' is not an algorithm of stable_baselines3 .*SAC"):
        AIRL("MlpPolicy", MAZE, maze_demos, **{**TINY_SAC, "generator_class": "Sac"})
    with pytest.raises(ValueError, match="bc_pretrain_samples needs an actor-critic"):
        AIRL("MlpPolicy", MAZE, maze_demos, bc_pretrain_samples=1000, **TINY_SAC)  # before any training


@pytest.mark.parametrize("cls", [AIRL, GAIL, ODIRL])
def test_off_policy_generators_buffers_and_model_round_trip(cls, maze_demos, tmp_path):
    extra = {"source_ratio": 2} if cls is ODIRL else {}
    model = cls("MlpPolicy", MAZE, maze_demos, seed=0, **TINY_SAC, **extra)
    model.learn(400)
    if cls is ODIRL:  # the source rollouts and the target buffer follow SAC's steps too
        assert model.source_steps == 200 and model.dynamics.n_target == 400
    model.save(tmp_path / "m.zip")
    model.save_replay_buffer(tmp_path / "buffers.pkl")
    loaded = cls.load(tmp_path / "m.zip")
    obs = model.get_env().reset()
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    assert loaded.generator.replay_buffer.replay_buffer.pos == 0  # save leaves the buffers out
    loaded.load_replay_buffer(tmp_path / "buffers.pkl")
    inner, back = model.generator.replay_buffer.replay_buffer, loaded.generator.replay_buffer.replay_buffer
    assert back.pos == inner.pos == 400
    np.testing.assert_array_equal(back.observations[:400], inner.observations[:400])
    np.testing.assert_allclose(  # and the loaded model's buffer is relabelled by the loaded reward
        replayed(loaded).rewards.numpy(), replayed(model).rewards.numpy(), rtol=1e-6
    )
    loaded.learn(200)  # training continues from the restored buffer
    assert loaded.generator.replay_buffer.replay_buffer.pos == 600


def test_the_benchmarks_plain_generator_takes_the_same_keys():
    """The oracle and the re-trainings get the generator a --set gives the adversarial methods."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_odirl.benchmark.methods import plain_generator

    env = make_vec_env(MAZE, n_envs=2, seed=0)
    generator = {
        k: TINY_SAC[k] for k in ("generator_class", "generator_kwargs", "policy_kwargs", "gen_train_timesteps")
    }
    sac, steps = plain_generator("MlpPolicy", env, 0, {**generator, "n_steps": None, "n_epochs": None})
    assert type(sac) is SAC and steps == 200 and sac.learning_starts == 50 and sac.batch_size == 32
    sac, steps = plain_generator("MlpPolicy", env, 0, {"generator_class": "SAC"})
    assert steps == OFF_POLICY_ROUND_STEPS
    ppo, steps = plain_generator("MlpPolicy", env, 0, {"n_steps": 64, "gamma": None})
    assert type(ppo) is PPO and steps == 128 and ppo.gamma == 0.99  # None: SB3's default
