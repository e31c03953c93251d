"""The paper's own maze (OdirlPointMaze v1): geometry, scripted experts, replays, bundled data."""

from __future__ import annotations

import os
import tempfile

import gymnasium as gym
import numpy as np
import pytest

import odirl_envs
from odirl_envs import paper_maze as pm

IDS = ("OdirlPointMaze-source-v1", "OdirlPointMaze-target-v1")


def run_route(env: gym.Env, opening_x: float, seed: int = 0, noise: float = 0.0) -> dict:
    controller = pm.RouteController(opening_x, noise_std=noise, seed=seed)
    obs, _ = env.reset(seed=seed)
    first, ret, path = None, 0.0, [obs[:2]]
    for t in range(pm.HORIZON):
        obs, reward, terminated, truncated, info = env.step(controller(obs))
        ret += reward
        path.append(obs[:2])
        if info["is_success"] and first is None:
            first = t + 1
        assert not terminated
    assert truncated  # the fixed horizon ends every episode, at exactly 300 steps
    return {"first": first, "final": info["is_success"], "return": ret, "xy": np.array(path)}


def test_the_pair_is_registered_as_v1_with_the_papers_ratio():
    pair = odirl_envs.pair_of("OdirlPointMaze-target-v1")
    assert pair.name == "OdirlPointMaze" and pair.ids == IDS
    assert pair.source_ratio == 30 and pair.max_episode_steps == 300 and pair.fixed_horizon
    assert odirl_envs.pair_of("OdirlPointMazeHardExploration-target-v0").name == "OdirlPointMazeHardExploration"


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_start_and_seeding(env_id, make_env):
    env = make_env(env_id)
    assert env.observation_space.shape == (4,) and env.action_space.shape == (2,)
    np.testing.assert_array_equal(env.action_space.low, [-1, -1])
    obs, _ = env.reset(seed=3)
    np.testing.assert_allclose(obs[:2], pm.START)  # the paper's fixed start
    assert np.all(np.abs(obs[2:]) <= pm.START_VELOCITY_NOISE) and np.any(obs[2:] != 0)
    again, _ = make_env(env_id).reset(seed=3)
    np.testing.assert_array_equal(obs, again)
    other, _ = make_env(env_id).reset(seed=4)
    assert not np.array_equal(obs, other)


def test_route_through_the_opening_reaches_the_goal_in_the_source_only(make_env):
    source = run_route(make_env(IDS[0]), pm.SOURCE_ROUTE_X)
    target = run_route(make_env(IDS[1]), pm.SOURCE_ROUTE_X)
    assert source["first"] is not None and source["first"] < 40 and source["final"]
    assert target["first"] is None and not target["final"]
    # Blocked on top of the target's longer wall, at the route's x.
    x, y = target["xy"][-1]
    assert abs(x - pm.SOURCE_ROUTE_X) < 0.02 and pm.WALL_Y < y < pm.WALL_Y + 0.06


@pytest.mark.parametrize("env_id", IDS)
def test_route_round_the_longer_wall_reaches_the_goal_in_both(env_id, make_env):
    result = run_route(make_env(env_id), pm.DETOUR_ROUTE_X, noise=0.1)
    assert result["first"] is not None and result["first"] < 50 and result["final"]


def test_reward_is_minus_the_distance_of_the_state_acted_in_and_the_control_cost(make_env):
    env = make_env(IDS[0])
    obs, _ = env.reset(seed=0)
    action = np.array([0.5, -2.0])  # the second entry is clipped to -1 before it costs anything
    _, reward, _, _, info = env.step(action)
    expected = -np.linalg.norm(obs[:2] - np.array(pm.GOAL)) - pm.CONTROL_COST * (0.25 + 1.0)
    assert reward == pytest.approx(expected)
    assert info["reward_dist"] == pytest.approx(-np.linalg.norm(obs[:2]))


def test_success_radius_covers_the_goal_corner_and_nothing_beyond(make_env):
    env = make_env(IDS[0])
    env.reset(seed=0)
    maze = env.unwrapped
    # Push into the bottom-left corner from below the wall: the closest the particle gets to it.
    maze.set_point_state(np.array([0.3, 0.1, 0.0, 0.0]))
    for _ in range(60):
        _, _, _, _, info = env.step(np.array([-1.0, -1.0]))
    corner = maze.data.qpos[:2].copy()
    np.testing.assert_allclose(corner, [-0.05, -0.05], atol=0.005)  # border radius + particle radius
    assert info["is_success"] and np.linalg.norm(corner) < pm.SUCCESS_RADIUS
    maze.set_point_state(np.array([0.0, 0.11, 0.0, 0.0]))
    _, _, _, _, info = env.step(np.zeros(2))
    assert not info["is_success"]


def test_walls_block_where_the_geometry_says(make_env):
    """Straight down at x = 0.3 passes the source's wall and stops on the target's."""
    for env_id, passes in zip(IDS, (True, False), strict=True):
        env = make_env(env_id)
        env.reset(seed=0)
        env.unwrapped.set_point_state(np.array([0.3, 0.45, 0.0, 0.0]))
        for _ in range(20):
            obs, *_ = env.step(np.array([0.0, -1.0]))
        assert (obs[1] < pm.WALL_Y - 0.1) == passes
        # The arena's borders hold in every domain.
        env.unwrapped.set_point_state(np.array([0.6, 0.6, 0.0, 0.0]))
        for _ in range(30):
            obs, *_ = env.step(np.array([1.0, 1.0]))
        assert np.all(obs[:2] <= pm.ARENA_HIGH - pm.BORDER_RADIUS - pm.PARTICLE_RADIUS + 0.005)


def test_replay_gives_a_feasible_transition_back_and_flags_the_opening(make_env):
    source, target = make_env(IDS[0]), make_env(IDS[1])
    for env in (source, target):
        env.reset(seed=0)
    demo = odirl_envs.load_demonstrations("OdirlPointMaze")[0]
    obs, acts, next_obs = demo.obs[:-1], demo.acts, demo.obs[1:]
    np.testing.assert_allclose(pm.replay_transitions(source, obs, acts), next_obs, atol=1e-8)
    in_target = np.abs(pm.replay_transitions(target, obs, acts) - next_obs).max(axis=1) > 1e-6
    assert 0 < in_target.sum() < 10  # a few steps, where the expert passes the closed opening
    xs = obs[in_target, 0]
    assert np.all((xs > pm.WALL_END_X["source"]) & (xs < pm.WALL_END_X["target"] + 0.05))


def test_construction_leaves_no_temp_files(make_env, monkeypatch):
    # Record the files this construction writes (watching the whole temp folder would also see
    # other processes' mazes being built at the same moment), then check they are gone.
    written = []
    named = tempfile.NamedTemporaryFile

    def recording(*args, **kwargs):
        f = named(*args, **kwargs)
        written.append(f.name)
        return f

    monkeypatch.setattr(pm.tempfile, "NamedTemporaryFile", recording)
    make_env(IDS[1]).reset(seed=0)
    assert len(written) == 1 and os.path.basename(written[0]).startswith("odirl_maze_")
    assert not os.path.exists(written[0])


def test_bundled_demonstrations_and_experts_match_their_stats():
    stats = odirl_envs.load_stats("OdirlPointMaze")
    source = odirl_envs.load_demonstrations("OdirlPointMaze")
    target = odirl_envs.load_demonstrations("OdirlPointMaze", domain="target")
    assert len(source) == len(target) == 50 and all(len(t.acts) == 300 for t in [*source, *target])
    share = stats["demonstrations"]["forbidden_in_target"]["share"]
    assert 0 < share < 0.05
    # The experts: the source's is blocked in the target, the target's reaches the goal in both.
    assert stats["source"]["reached_rate"] == 1.0 and stats["target"]["reached_rate"] == 0.0
    assert stats["target_expert"]["in_source"]["reached_rate"] == 1.0
    assert stats["target_expert"]["in_target"]["reached_rate"] == 1.0
    expert = odirl_envs.load_expert("OdirlPointMaze")
    assert isinstance(expert, pm.RouteController) and expert.opening_x == pm.SOURCE_ROUTE_X
    assert odirl_envs.load_expert("OdirlPointMaze", domain="target").opening_x == pm.DETOUR_ROUTE_X
    # Source demonstrations end at the goal; their start is the env's.
    assert all(np.linalg.norm(t.obs[-1, :2]) < pm.SUCCESS_RADIUS for t in source)
    np.testing.assert_allclose(source[0].obs[0, :2], pm.START)


def test_no_target_demonstrations_for_pairs_without_them():
    with pytest.raises(odirl_envs.BundledDataError, match="target-domain demonstrations"):
        odirl_envs.load_demonstrations("OdirlHalfCheetah", domain="target")
    with pytest.raises(ValueError, match="'source' or 'target'"):
        odirl_envs.load_demonstrations("OdirlPointMaze", domain="real")
