"""The paired-domain registry: API contract, pair invariants and the dynamics shift itself."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from conftest import ALL_IDS, LOCOMOTION_PAIRS, PAIR_NAMES, mujoco_state, run_controller, set_mujoco_state
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import odirl_envs
from odirl_envs.locomotion import DisabledActuators, hind_leg_actuators
from odirl_envs.point_maze import (
    SOURCE_GAP_PATH,
    TARGET_DETOUR_PATH,
    WaypointController,
    cell_center,
    infeasible_transitions,
    replay_transitions,
)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_env_checkers_pass(env_id, make_env):
    env = make_env(env_id)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(make_env(env_id), warn=True)


@pytest.mark.parametrize("name", PAIR_NAMES)
def test_pair_members_share_spaces_horizon_and_start(name, make_env):
    pair = odirl_envs.PAIRS[name]
    source, target = make_env(pair.source_id), make_env(pair.target_id)
    assert source.observation_space == target.observation_space
    assert source.action_space == target.action_space
    assert source.spec.max_episode_steps == target.spec.max_episode_steps == pair.max_episode_steps
    for seed in range(3):  # same initial-state distribution: identical draws under the same seed
        np.testing.assert_array_equal(source.reset(seed=seed)[0], target.reset(seed=seed)[0])


def test_bare_gymnasium_import_makes_every_id():
    """The entry point is really installed: no import of odirl_envs is needed."""
    code = (
        "import gymnasium as gym\n"
        f"for env_id in {ALL_IDS!r}:\n"
        "    env = gym.make(env_id); env.reset(seed=0); env.step(env.action_space.sample()); env.close()\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith("ok")


def test_pair_lookup_and_errors():
    ant = odirl_envs.pair_of("OdirlAnt-target-v0")
    assert ant is odirl_envs.pair_of("OdirlAnt-source-v0") is odirl_envs.PAIRS["OdirlAnt"]
    assert ant.ids == ("OdirlAnt-source-v0", "OdirlAnt-target-v0")
    assert ant.domain_of("OdirlAnt-target-v0") == "target"
    assert set(ALL_IDS) <= set(gym.registry)
    with pytest.raises(
        odirl_envs.UnknownPairError, match="OdirlPointMaze, OdirlPointMazeHardExploration, OdirlHalfCheetah, OdirlAnt"
    ):
        odirl_envs.PAIRS["OdirlHopper"]
    with pytest.raises(KeyError, match="OdirlAnt-target-v0"):
        odirl_envs.pair_of("Ant-v4")
    with pytest.raises(odirl_envs.UnknownPairError, match="not a member"):
        ant.domain_of("OdirlHalfCheetah-target-v0")


def test_registering_twice_is_harmless():
    before = {i: gym.spec(i) for i in ALL_IDS}
    odirl_envs.register_envs()
    assert all(gym.spec(i) is before[i] for i in ALL_IDS)


# ---------------------------------------------------------------- locomotion


def _disabled(env: gym.Env) -> tuple[int, ...]:
    while not isinstance(env, DisabledActuators):
        if not hasattr(env, "env"):
            return ()
        env = env.env
    return env.disabled


def test_disabled_actuators_are_derived_from_the_model(make_env):
    cheetah = make_env("OdirlHalfCheetah-target-v0")
    assert _disabled(cheetah) == (0, 3)
    model = cheetah.unwrapped.model
    assert [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in _disabled(cheetah)] == [
        "bthigh",
        "fthigh",
    ]
    ant = make_env("OdirlAnt-target-v0")
    assert _disabled(ant) == (4, 5, 6, 7)  # the indices the paper's code disables
    # Independently of the helper: the hip joints of those actuators lie behind the torso.
    model, data = ant.unwrapped.model, mujoco.MjData(ant.unwrapped.model)
    mujoco.mj_forward(model, data)
    for i in range(model.nu):
        joint = model.actuator_trnid[i, 0]
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        hip = model.joint("hip_" + name.split("_")[1]).id
        behind = data.xpos[model.jnt_bodyid[hip], 0] < data.xpos[model.body("torso").id, 0]
        assert behind == (i in _disabled(ant)), name
    assert _disabled(make_env("OdirlAnt-source-v0")) == _disabled(make_env("OdirlHalfCheetah-source-v0")) == ()


@pytest.mark.parametrize("env_id", odirl_envs.PAIRS["OdirlAnt"].ids)
def test_absorbing_termination_keeps_the_horizon_and_the_return(env_id, make_env):
    # A healthy range the initial torso height (0.75) is above: the health check fires at the first step.
    unhealthy = {"healthy_z_range": (0.2, 0.5)}
    ending, absorbing = make_env(env_id, **unhealthy), make_env(env_id, absorbing_termination=True, **unhealthy)
    sb3_check_env(absorbing, warn=True)
    action = np.full(8, 0.5, dtype=np.float32)
    ending.reset(seed=0)
    obs, reward, terminated, _, _ = ending.step(action)
    assert terminated
    absorbing.reset(seed=0)
    steps = [absorbing.step(action) for _ in range(ending.spec.max_episode_steps)]
    assert steps[0][1] == reward and all(step[1] == 0.0 for step in steps[1:])  # the return is the env's
    assert not any(step[2] for step in steps) and [step[3] for step in steps] == [False] * 999 + [True]
    assert all(step[4]["absorbing"] for step in steps)
    np.testing.assert_array_equal(np.stack([step[0] for step in steps]), 0.0)  # one state, no real Ant's
    assert np.linalg.norm(obs[1:5]) == pytest.approx(1.0)  # a real state's orientation quaternion
    first, _ = absorbing.reset(seed=1)  # a reset leaves the absorbing state: the env's own step again
    ending.reset(seed=1)
    assert np.linalg.norm(first[1:5]) == pytest.approx(1.0)
    assert absorbing.step(action)[1] == ending.step(action)[1] != 0.0
    healthy = make_env(env_id, absorbing_termination=True)
    healthy.reset(seed=0)
    for _ in range(5):
        obs, _, terminated, _, info = healthy.step(np.zeros(8, dtype=np.float32))
        assert not terminated and "absorbing" not in info and np.linalg.norm(obs[1:5]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="drop one"):
        gym.make(env_id, absorbing_termination=True, terminate_when_unhealthy=False)


def test_hind_leg_detection_follows_the_geometry():
    """Turn the Ant around (mirror its legs along x) and the other two legs become hind legs."""
    ant = gym.make("Ant-v4").unwrapped
    model = ant.model
    for body in range(model.nbody):
        if model.body_parentid[body] == model.body("torso").id:
            for child in range(model.nbody):
                if model.body_parentid[child] == body:
                    model.body_pos[child, 0] *= -1
    assert hind_leg_actuators(model) == (0, 1, 2, 3)
    ant.close()


def test_disabled_actuators_do_not_mutate_the_callers_action(make_env):
    env = make_env("OdirlAnt-target-v0")
    env.reset(seed=0)
    action = np.linspace(-0.9, 0.9, 8).astype(np.float32)
    kept = action.copy()
    env.step(action)
    np.testing.assert_array_equal(action, kept)
    wrapper = DisabledActuators(gym.make("Ant-v4"), [4, 5, 6, 7])
    np.testing.assert_array_equal(wrapper.action(action)[4:], 0)
    np.testing.assert_array_equal(wrapper.action(action)[:4], action[:4])
    with pytest.raises(ValueError, match="out of range"):
        DisabledActuators(gym.make("Ant-v4"), [8])


@pytest.mark.parametrize("name", LOCOMOTION_PAIRS)
def test_only_disabled_entries_change_the_dynamics(name, make_env):
    pair = odirl_envs.PAIRS[name]
    source, target = make_env(pair.source_id), make_env(pair.target_id)
    disabled = list(_disabled(target))
    rng = np.random.default_rng(0)
    for trial in range(5):
        source.reset(seed=trial)
        target.reset(seed=trial)
        # A shared, non-trivial state: a few random steps in the source, copied into the target.
        for _ in range(10):
            source.step(source.action_space.sample())
        state = mujoco_state(source)
        action = rng.uniform(-1, 1, source.action_space.shape).astype(np.float32)
        safe = action.copy()
        safe[disabled] = 0.0
        outcomes = {}
        for label, a in (("safe", safe), ("uses_disabled", action)):
            set_mujoco_state(source, *state)
            set_mujoco_state(target, *state)
            s_obs, s_rew = source.step(a)[:2]
            t_obs, t_rew = target.step(a)[:2]
            outcomes[label] = (s_obs, t_obs, s_rew, t_rew)
        # Up to 1e-9: MuJoCo warm-starts its solver from each simulator's own history.
        s_obs, t_obs, s_rew, t_rew = outcomes["safe"]
        np.testing.assert_allclose(s_obs, t_obs, rtol=0, atol=1e-9)
        assert s_rew == pytest.approx(t_rew, abs=1e-9)  # the same ground-truth reward function
        s_obs, t_obs, _, _ = outcomes["uses_disabled"]
        assert np.abs(s_obs - t_obs).max() > 1e-3
        # In the target, the disabled entries have no effect at all.
        np.testing.assert_allclose(t_obs, outcomes["safe"][1], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- point maze


def test_point_maze_gap_path_works_only_in_the_source(make_env):
    source, target = (
        make_env("OdirlPointMazeHardExploration-source-v0"),
        make_env("OdirlPointMazeHardExploration-target-v0"),
    )
    for seed in range(3):
        through_gap_source = run_controller(source, WaypointController(source, SOURCE_GAP_PATH), seed)
        through_gap_target = run_controller(target, WaypointController(target, SOURCE_GAP_PATH), seed)
        assert through_gap_source["reached"] and through_gap_source["final_success"]
        assert not through_gap_target["reached"]
        # Blocked on top of the wider obstacle, above the closed gap.
        gap = cell_center(target, (2, 2))
        assert abs(through_gap_target["final_xy"][0] - gap[0]) < 0.3
        assert through_gap_target["final_xy"][1] > gap[1] + 0.4
        for env in (source, target):
            around = run_controller(env, WaypointController(env, TARGET_DETOUR_PATH), seed)
            assert around["reached"] and around["final_success"]
            assert around["steps"] == 300 and not around["terminated"]  # fixed horizon, no early stop
            assert through_gap_source["return"] > around["return"]  # the gap is the short way


def test_point_maze_reward_goal_and_start(make_env):
    env = make_env("OdirlPointMazeHardExploration-target-v0")
    goal = cell_center(env, (3, 1))
    start = cell_center(env, (1, 1))
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert obs.shape == (4,)
        np.testing.assert_array_equal(env.unwrapped.goal, goal)  # fixed goal, no noise
        assert np.all(np.abs(obs[:2] - start) <= 0.1 + 1e-9)  # small start noise
        assert not info["is_success"]
        obs, reward, terminated, _, info = env.step(env.action_space.sample())
        assert reward == pytest.approx(-np.linalg.norm(obs[:2] - goal))
        assert not terminated
    # Sitting on the goal: success and reward 0.
    env.reset(seed=0)
    set_mujoco_state(env, goal.copy(), np.zeros(2))
    obs, reward, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["is_success"] and reward == pytest.approx(0.0, abs=1e-9)


def test_point_maze_same_dynamics_away_from_the_obstacle(make_env):
    source, target = (
        make_env("OdirlPointMazeHardExploration-source-v0"),
        make_env("OdirlPointMazeHardExploration-target-v0"),
    )
    source.reset(seed=0)
    target.reset(seed=0)
    down = np.array([0.0, -1.0], dtype=np.float32)
    # Far from the obstacle (bottom-right), the same step gives the same next state.
    far = cell_center(source, (3, 3))
    # Just above the closed gap, moving down: free fall in the source, a wall in the target.
    above_gap = cell_center(source, (1, 2)) + np.array([0.0, -0.35])
    for xy, same in ((far, True), (above_gap, False)):
        nexts = []
        for env in (source, target):
            set_mujoco_state(env, xy.copy(), np.array([0.0, -3.0]))
            for _ in range(5):
                obs = env.step(down)[0]
            nexts.append(obs)
        assert np.allclose(nexts[0], nexts[1]) == same


def test_replaying_source_demonstrations_finds_the_ones_the_target_forbids(make_env):
    """Deterministic dynamics: the source replays its own demos exactly; the target misses near the gap."""
    demos = odirl_envs.load_demonstrations("OdirlPointMazeHardExploration")[:10]
    obs = np.concatenate([t.obs[:-1] for t in demos])
    acts = np.concatenate([t.acts for t in demos])
    next_obs = np.concatenate([t.obs[1:] for t in demos])
    source, target = (
        make_env("OdirlPointMazeHardExploration-source-v0"),
        make_env("OdirlPointMazeHardExploration-target-v0"),
    )
    for env in (source, target):
        env.reset(seed=0)
    np.testing.assert_allclose(replay_transitions(source, obs, acts), next_obs, atol=1e-9)
    infeasible = infeasible_transitions(target, obs, acts, next_obs)
    assert not infeasible_transitions(source, obs, acts, next_obs).any()
    assert 0.01 < infeasible.mean() < 0.2  # the expert's way through the gap, not the whole path
    # Every infeasible transition starts next to the gap's cell, where the walls differ.
    gap = cell_center(target, (2, 2))
    assert np.all(np.abs(obs[infeasible, :2] - gap).max(axis=1) < 1.0)


def test_point_maze_construction_leaves_no_temp_files(make_env):
    for env_id in ("OdirlPointMazeHardExploration-source-v0", "OdirlPointMazeHardExploration-target-v0"):
        path = make_env(env_id).unwrapped.maze_env.tmp_xml_file_path
        assert path.startswith(tempfile.gettempdir()) and path.endswith(".xml")
        assert not os.path.exists(path)


# ---------------------------------------------------------------- seeding


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_same_seed_same_first_100_observations(env_id, make_env):
    def rollout(seed: int) -> np.ndarray:
        env = make_env(env_id)
        env.action_space.seed(seed)
        observations = [env.reset(seed=seed)[0]]
        for _ in range(99):
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
            observations.append(obs)
            if terminated or truncated:
                observations.append(env.reset()[0])
        return np.stack(observations[:100])

    first = rollout(7)
    np.testing.assert_array_equal(first, rollout(7))
    assert not np.array_equal(first, rollout(8))
