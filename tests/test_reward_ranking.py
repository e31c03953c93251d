"""The reward ranking: scripted routes in the paper's maze target, summed under a given reward."""

from __future__ import annotations

import types

import numpy as np

from sb3_odirl.benchmark.reward_ranking import learned_returns, routes


def fake_model(reward_of_xy):
    return types.SimpleNamespace(reward=lambda obs, acts, next_obs, shaped: reward_of_xy(np.asarray(next_obs)[:, :2]))


def test_routes_are_the_detour_the_blocked_source_route_and_parking_above_the_goal():
    r = routes()
    assert set(r) == {"detour", "source route", "park above goal", "round the wall, to the bottom-right corner"}
    assert all(len(v["acts"]) == 300 for v in r.values())  # the fixed horizon
    np.testing.assert_allclose(r["detour"]["next_obs"][-1][:2], [0.0, 0.0], atol=0.02)  # at the goal
    for blocked in ("source route", "park above goal"):
        assert r[blocked]["next_obs"][-1][1] > 0.3  # stopped above the wall
    np.testing.assert_allclose(
        r["round the wall, to the bottom-right corner"]["next_obs"][-1][:2], [0.65, -0.05], atol=0.03
    )
    assert r["detour"]["true_return"] > r["park above goal"]["true_return"] > r["source route"]["true_return"]


def test_a_reward_that_rises_to_the_goal_ranks_the_detour_first_and_one_that_rises_upwards_does_not():
    r = routes()
    towards_goal = learned_returns(fake_model(lambda xy: -np.linalg.norm(xy, axis=1)), r, gamma=0.99)
    assert max(towards_goal, key=towards_goal.get) == "detour"
    upwards = learned_returns(fake_model(lambda xy: xy[:, 1]), r, gamma=0.99)
    assert max(upwards, key=upwards.get) != "detour"


def test_the_ranking_reports_what_a_fresh_ppo_did_on_each_reward_and_on_the_true_one(tmp_path):
    import json

    from sb3_odirl.benchmark.reward_ranking import rank, table

    def run_json(label, seed, reached):
        final = {"target_steps": 1, "return_mean": -1.0, "reached_rate": reached}
        return {"label": label, "env_id": "OdirlPointMaze-target-v1", "seed": seed, "history": [final], "final": final}

    for label, seed, reached in (("AIRL (reward re-trained)", 0, 1.0), ("AIRL (reward re-trained)", 1, 0.0)):
        (tmp_path / f"{label.replace(' ', '_')}_seed{seed}.json").write_text(json.dumps(run_json(label, seed, reached)))
    (tmp_path / "PPO_(ground_truth)_seed0.json").write_text(json.dumps(run_json("PPO (ground truth)", 0, 0.0)))
    results = rank([str(tmp_path)], str(tmp_path / "no_models"))
    assert results["retrained"] == {"AIRL": {"0": 1.0, "1": 0.0}}
    assert results["oracle"] == "0 of 1 (PPO on it)" and results["methods"] == {}
    assert "| the true reward | - | yes | no | 0 of 1 (PPO on it) |" in table(results)
