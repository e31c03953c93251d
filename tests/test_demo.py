"""The demo end to end on a tiny budget, and the facade with nothing but an env id."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np

import odirl_envs
from odirl_envs.point_maze import infeasible_transitions
from sb3_odirl import ODIRL
from sb3_odirl.benchmark.demo import main
from sb3_odirl.benchmark.diagnostics import dd_on_infeasible, expert_transitions, reward_grid


def test_odirl_needs_nothing_but_the_target_id():
    model = ODIRL(
        "MlpPolicy", "OdirlPointMazeHardExploration-target-v0", seed=0, n_steps=256, policy_kwargs=dict(net_arch=[8])
    )
    assert len(model.demonstrations) == 50  # the pair's bundled demonstrations
    assert model.source_env.get_attr("spec")[0].id == "OdirlPointMazeHardExploration-source-v0"
    assert model.trainer.alpha == 100.0 and model.trainer.correction == "paper"  # the paper's defaults
    assert (
        ODIRL(
            "MlpPolicy", "OdirlPointMazeHardExploration-target-v0", correction="consistent", n_steps=256
        ).trainer.alpha
        == 1.0
    )
    assert model.learn(256) is model and model.num_timesteps == 256


def test_demo_prints_the_table_and_draws_the_figure(tmp_path, capsys):
    main(
        [
            "-n",
            "2048",
            "--evals",
            "1",
            "--episodes",
            "2",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
            "--methods",
            "AIRL",
            "ODIRL (consistent)",
        ]
    )
    out = capsys.readouterr().out
    assert "| AIRL | 0 |" in out and "| ODIRL (consistent) | 0 |" in out
    assert "| expert (source-trained) in target |" in out
    assert (tmp_path / "reward_maps_seed0.png").stat().st_size > 10_000
    results = json.loads((tmp_path / "results_seed0.json").read_text())
    assert [r["label"] for r in results["results"]] == ["AIRL", "ODIRL (consistent)"]
    assert results["results"][1]["source_steps"] == 2048 // 30


def test_reward_grid_is_state_only_and_leaves_the_normalization_alone():
    model = ODIRL(
        "MlpPolicy", "OdirlPointMazeHardExploration-target-v0", seed=0, n_steps=256, policy_kwargs=dict(net_arch=[8])
    )
    model.learn(256)
    norm = model.reward_net.base.mlp.normalize_input  # RunningNorm of g's input
    before = {k: v.clone() for k, v in norm.state_dict().items()}
    grid = reward_grid(model, resolution=10)
    assert grid["g"].shape == (10, 10) and np.isfinite(grid["g"]).all()
    for k, v in norm.state_dict().items():
        assert (v == before[k]).all(), k
    # State-only: g does not depend on the action.
    obs = np.zeros((3, 4))
    g1 = model.reward(obs, np.zeros((3, 2)), obs, shaped=False)
    g2 = model.reward(obs, np.ones((3, 2)), obs, shaped=False)
    np.testing.assert_array_equal(g1, g2)


def test_dd_on_infeasible_scores_a_perfect_and_a_blind_estimator():
    obs, acts, next_obs = expert_transitions(odirl_envs.load_demonstrations("OdirlPointMazeHardExploration")[:5])
    blind = dd_on_infeasible(obs, acts, next_obs, np.zeros(len(obs)))
    assert 0 < blind["infeasible_share"] < 1
    assert blind["dd_infeasible_auc"] == 0.5  # a constant cannot rank
    # An oracle: -10 where the target cannot make the transition, 0 elsewhere.
    env = gym.make("OdirlPointMazeHardExploration-target-v0")
    env.reset(seed=0)
    truth = np.where(infeasible_transitions(env, obs, acts, next_obs), -10.0, 0.0)
    oracle = dd_on_infeasible(obs, acts, next_obs, truth)
    assert oracle["dd_infeasible_auc"] == 1.0 and oracle["infeasible_share"] == blind["infeasible_share"]
    assert oracle["dd_infeasible_mean"] == -10.0 and oracle["dd_feasible_mean"] == 0.0
    assert dd_on_infeasible(obs, acts, next_obs, -truth)["dd_infeasible_auc"] == 0.0  # the wrong sign


def test_exact_maze_dd_signs_where_the_walls_differ(make_env):
    from conftest import set_mujoco_state

    from odirl_envs.point_maze import cell_center
    from sb3_odirl.benchmark.diagnostics import ExactMazeDD

    exact = ExactMazeDD(clip=10.0)
    down = np.array([0.0, -1.0], dtype=np.float32)
    rows = []
    far, above_gap = cell_center(exact.envs["source"], (3, 3)), cell_center(exact.envs["source"], (1, 2))
    for xy in (far, above_gap + np.array([0.0, -0.45])):
        for domain in ("source", "target"):
            env = make_env(f"OdirlPointMazeHardExploration-{domain}-v0")
            env.reset(seed=0)
            vel = np.array([0.0, -3.0])
            set_mujoco_state(env, xy.copy(), vel.copy())
            rows.append((np.concatenate([xy, vel]), down, env.step(down)[0]))
    obs, acts, next_obs = (np.stack(col) for col in zip(*rows, strict=True))
    # Far from the obstacle both mazes agree; just above the closed gap, falling in is source-only
    # (DD = -inf, clipped) and bouncing off the wider obstacle is target-only (+inf).
    np.testing.assert_array_equal(exact(obs, acts, next_obs), [0.0, 0.0, -10.0, 10.0])


def test_every_method_trains_on_and_counts_the_same_target_steps(tmp_path):
    from sb3_odirl.benchmark.methods import train_and_evaluate

    overrides = {"n_steps": 64, "n_envs": 2, "batch_size": 64, "n_epochs": 1}
    for label in ("PPO (ground truth)", "AIRL"):
        extra = {} if label.startswith("PPO") else {"demo_batch_size": 64}
        r = train_and_evaluate(label, 0, 3 * 128, 3, 1, str(tmp_path), {**overrides, **extra})
        # Evaluations at 1/3, 2/3 and all of the budget: SB3's PPO must not restart its counter.
        assert [h["target_steps"] for h in r["history"]] == [128, 256, 384], label
        assert (r["reward_grid"] is None) == label.startswith("PPO")  # only learned rewards are drawn
        # Each evaluation of an adversarial method records the game's balance at that point.
        assert all(("disc" in h) == (label == "AIRL") for h in r["history"]), label
        if label == "AIRL":
            terms = {f"{t}_{c}" for t in ("f", "neg_log_pi") for c in ("expert", "gen")}
            assert set(r["history"][-1]["disc"]) == {"disc_loss", "disc_acc_expert", "disc_acc_gen", *terms}
