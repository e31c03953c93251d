"""``env_kwargs``: the gym.make arguments of every env a model makes, here a fixed-horizon Ant."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO

import odirl_envs
from sb3_odirl import AIRL, ODIRL, learned_reward_env
from sb3_odirl.benchmark.methods import run_model_path, train_and_evaluate
from tests.test_odirl import TINY, TINY_DD

FIXED = {"terminate_when_unhealthy": False}
ANT = odirl_envs.PAIRS["OdirlAnt"]


def terminates(venv) -> list[bool]:
    return [robot._terminate_when_unhealthy for robot in venv.get_attr("unwrapped")]


def test_every_env_odirl_makes_gets_them_and_load_keeps_them(tmp_path):
    model = ODIRL("MlpPolicy", ANT.target_id, seed=0, n_envs=2, env_kwargs=FIXED, **TINY, **TINY_DD)
    assert terminates(model.env) == [False, False] and terminates(model.source_env) == [False]
    assert terminates(learned_reward_env(model)) == [False]  # a re-training on its reward: the model's own
    assert terminates(learned_reward_env(model, env_kwargs={})) == [True]
    model.save(tmp_path / "m.zip")
    loaded = ODIRL.load(tmp_path / "m.zip")
    assert loaded.env_kwargs == FIXED and terminates(loaded.source_env) == [False]
    plain = AIRL("MlpPolicy", ANT.target_id, seed=0, **TINY)
    assert terminates(plain.env) == [True] and plain.env_kwargs == {}


@pytest.mark.parametrize("env_kwargs", [FIXED, {}])
def test_the_oracle_trains_with_the_settings_env_kwargs(tmp_path, env_kwargs, monkeypatch):
    # A random policy's Ant (std 1, whatever the YAML's initial log-std) falls within a few hundred
    # steps (174 on average); with the flag off every episode runs the full 1,000.
    from sb3_odirl.benchmark import evaluation

    made, evaluate = [], evaluation.evaluate

    def recording(*args, env_kwargs=None, **kwargs):
        made.append(env_kwargs)
        return evaluate(*args, env_kwargs=env_kwargs, **kwargs)

    monkeypatch.setattr(evaluation, "evaluate", recording)
    overrides = {"env_kwargs": env_kwargs, "n_envs": 1, "n_steps": 1024, "batch_size": 256, "n_epochs": 1}
    overrides["policy_kwargs"] = "dict(log_std_init=0.0)"
    r = train_and_evaluate(
        "PPO (ground truth)", 0, 1024, 1, 1, str(tmp_path), overrides=overrides, env_id=ANT.source_id
    )
    lengths = [e["l"] for e in PPO.load(run_model_path(tmp_path, "PPO (ground truth)", 0)).ep_info_buffer]
    if env_kwargs:
        assert lengths == [1000]
        # Scored in the registered Ant, and also in the env as trained (the "as_trained" diagnostic).
        assert made == [None, FIXED] and set(r["final"]["as_trained"]) >= {"return_mean", "terminated_rate"}
    else:
        assert len(lengths) > 1 and max(lengths) < 1000
        assert made == [None] and "as_trained" not in r["final"]


def absorbing_share(buffer) -> float:
    """The share of a classifier buffer's transitions that end in the absorbing (zero) observation."""
    next_obs = buffer.next_observations[: buffer.size()].reshape(buffer.size(), -1)
    return float((~next_obs.any(axis=1)).mean())


def test_odirl_trains_both_domains_through_the_absorbing_state():
    # The zoo_configs Ant setting: at std 1 the Ant falls within a few hundred steps, so in 1,024 steps of
    # each domain (source_ratio 1) some transitions enter the absorbing state; no episode may end before the time limit,
    # and the DD classifiers must see the absorbing transitions of both domains.
    settings = {**TINY, "n_steps": 1024, "n_epochs": 1, "policy_kwargs": dict(net_arch=[16], log_std_init=0.0)}
    model = ODIRL(
        "MlpPolicy",
        ANT.target_id,
        seed=0,
        n_envs=1,
        env_kwargs={"absorbing_termination": True},
        source_ratio=1,  # as many source steps as target steps
        **settings,
        **TINY_DD,
    )
    model.learn(1024)
    assert model.dynamics.n_source >= 1024 and model.dynamics.n_target >= 1024
    source, target = absorbing_share(model.dynamics.source_buffer), absorbing_share(model.dynamics.target_buffer)
    assert 0.0 < source < 1.0 and 0.0 < target < 1.0
    assert all(info["l"] == 1000 for info in model.generator.ep_info_buffer)


def test_bad_env_kwargs_are_refused():
    with pytest.raises(TypeError, match="env_kwargs must be a dict"):
        AIRL("MlpPolicy", ANT.target_id, env_kwargs=["terminate_when_unhealthy"], **TINY)


class _ConstantPolicy:
    """``predict`` always gives the same action."""

    def __init__(self, action):
        self.action = action

    def predict(self, obs, deterministic=True):
        return self.action, None


def test_evaluations_tell_terminated_episodes_from_time_limits():
    # Why it matters: on Ant a policy trained with the fixed horizon can hop above healthy_z_range and
    # be terminated at evaluation, which the return alone does not say (docs/results-locomotion.md).
    from sb3_odirl.benchmark.evaluation import evaluate

    falls = evaluate(_ConstantPolicy(0), "CartPole-v1", n_episodes=3).summary()  # pushed left: falls within ~10 steps
    assert falls["terminated_rate"] == 1.0 and falls["length_mean"] < 50
    maze = evaluate(_ConstantPolicy(np.zeros(2, dtype=np.float32)), "OdirlPointMaze-target-v1", n_episodes=2)
    assert maze.summary()["terminated_rate"] == 0.0 and list(maze.lengths) == [300, 300]  # the fixed horizon
    short = evaluate(
        _ConstantPolicy(np.zeros(2, dtype=np.float32)),
        "OdirlPointMaze-target-v1",
        2,
        env_kwargs={"max_episode_steps": 5},
    )
    assert list(short.lengths) == [5, 5]  # env_kwargs reach gym.make
