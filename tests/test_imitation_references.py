"""Every method on the paper's maze (v1), behaviour cloning, and BC pretraining of the generator."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from test_odirl import TINY as ODIRL_TINY
from test_odirl import TINY_DD

import odirl_envs
from sb3_odirl import AIRL, BC, GAIL, ODIRL
from sb3_odirl.benchmark.methods import METHODS, train_and_evaluate

TARGET, SOURCE = "OdirlPointMaze-target-v1", "OdirlPointMaze-source-v1"
#: test_odirl's tiny generator and discriminator, with 128-step rounds.
TINY = {**ODIRL_TINY, "n_steps": 128, "demo_batch_size": 64}


@pytest.fixture(scope="module")
def demos():
    return list(odirl_envs.load_demonstrations("OdirlPointMaze"))[:4]


def demo_mean_action_error(model, trajectories) -> float:
    """On the route (the first 30 steps; afterwards the expert holds the goal with near-zero actions)."""
    obs = np.concatenate([t.obs[:30] for t in trajectories])
    acts = np.concatenate([t.acts[:30] for t in trajectories])
    predicted, _ = model.predict(obs, deterministic=True)
    return float(np.abs(predicted - acts).mean())


@pytest.mark.parametrize("cls", [AIRL, GAIL, ODIRL])
def test_smoke_learn_and_save_load_on_the_papers_maze(cls, demos, tmp_path):
    kwargs = {**TINY, **(TINY_DD if cls is ODIRL else {})}
    if cls is GAIL:
        kwargs["reward_net_kwargs"] = dict(hid_sizes=(16,))
    model = cls("MlpPolicy", TARGET, demos, seed=0, **kwargs)
    model.learn(256)
    assert model.num_timesteps == 256
    if cls is ODIRL:
        assert model.source_env.get_attr("spec")[0].id == SOURCE and model.source_steps > 0
    model.save(tmp_path / "m")
    loaded = cls.load(tmp_path / "m.zip")
    obs = demos[0].obs[:5]
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    assert loaded.num_timesteps == 256


def test_bc_clones_the_demonstrations_and_round_trips(demos, tmp_path):
    model = BC("MlpPolicy", TARGET, demos, batch_size=64, seed=0, policy_kwargs=dict(net_arch=[32, 32]))
    before = demo_mean_action_error(model, demos)
    model.learn(64 * 400)
    after = demo_mean_action_error(model, demos)
    assert after < 0.5 * before and model.num_timesteps == 0 and model.samples_seen == 64 * 400
    model.save(tmp_path / "bc")
    loaded = BC.load(tmp_path / "bc.zip")
    obs = demos[0].obs[:5]
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])
    with pytest.raises(ValueError, match="total_timesteps must be >= 1"):
        model.learn(0)


def test_bc_pretraining_starts_the_game_from_the_clone_and_only_once(demos, tmp_path):
    kwargs = dict(TINY, bc_pretrain_samples=64 * 1500, bc_kwargs=dict(batch_size=64))
    plain = AIRL("MlpPolicy", TARGET, demos, seed=0, **TINY)
    cloned = AIRL("MlpPolicy", TARGET, demos, seed=0, **kwargs)
    assert not cloned.bc_pretrained
    before = demo_mean_action_error(cloned, demos)
    cloned.pretrain_generator_by_bc(64 * 1500)
    assert demo_mean_action_error(cloned, demos) < 0.5 * before
    assert demo_mean_action_error(plain, demos) == pytest.approx(before)  # same seed, same initial policy
    cloned.save(tmp_path / "c")
    loaded = AIRL.load(tmp_path / "c.zip")
    assert loaded.bc_pretrained
    params = [p.detach().clone() for p in loaded.generator.policy.parameters()]
    calls = []
    loaded.pretrain_generator_by_bc = lambda n: calls.append(n)  # a loaded clone is not cloned again
    loaded.learn(128)
    assert not calls
    assert any(not th.equal(a, b) for a, b in zip(params, loaded.generator.policy.parameters(), strict=True))
    with pytest.raises(ValueError, match="bc_pretrain_samples must be >= 0"):
        AIRL("MlpPolicy", TARGET, demos, bc_pretrain_samples=-1, **TINY)


def test_target_demonstration_methods_train_on_the_target_experts_data(monkeypatch, tmp_path):
    """The reference methods get the bundled target demonstrations, the others the source's."""
    seen = {}
    real = odirl_envs.load_demonstrations

    def spy(pair, domain="source"):
        seen["domain"] = domain
        return list(real(pair, domain))[:2]

    monkeypatch.setattr(odirl_envs, "load_demonstrations", spy)
    assert METHODS["AIRL (target demonstrations)"][1]["demonstrations"] == "target"
    result = train_and_evaluate(
        "BC (target demonstrations)", 0, 512, 1, 1, str(tmp_path), {"batch_size": 64}, env_id=TARGET
    )
    assert seen["domain"] == "target"
    assert result["history"][0]["demonstration_samples"] == 512 and result["final"]["episodes"] == 1
