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
