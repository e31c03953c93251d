"""Shared fixtures: env ids, env factories, and helpers that the tests build on."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th

import odirl_envs
from odirl_envs.point_maze import WaypointController

ALL_IDS = odirl_envs.env_ids()
PAIR_NAMES = list(odirl_envs.PAIRS)
LOCOMOTION_PAIRS = ["OdirlHalfCheetah", "OdirlAnt"]

# pytest-xdist runs one worker per core; more torch threads per worker only contend.
th.set_num_threads(1)


@pytest.fixture
def make_env():
    """``make_env(env_id, **kwargs)``: gym.make that closes every env it made at teardown."""
    made: list[gym.Env] = []

    def _make(env_id: str, **kwargs) -> gym.Env:
        env = gym.make(env_id, **kwargs)
        made.append(env)
        return env

    yield _make
    for env in made:
        env.close()


def run_controller(env: gym.Env, controller: WaypointController, seed: int) -> dict:
    """Run one full episode of a scripted maze controller; summarise what happened."""
    obs, _ = env.reset(seed=seed)
    controller.reset()
    reached, ret, steps = False, 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(controller(obs))
        reached |= bool(info["is_success"])
        ret += reward
        steps += 1
    return {
        "reached": reached,
        "final_success": bool(info["is_success"]),
        "return": ret,
        "steps": steps,
        "terminated": terminated,
        "final_xy": np.asarray(obs[:2]),
    }


def set_mujoco_state(env: gym.Env, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """Put any member env (maze or locomotion) into the simulator state ``(qpos, qvel)``."""
    sim = getattr(env.unwrapped, "point_env", env.unwrapped)
    sim.set_state(qpos, qvel)


def mujoco_state(env: gym.Env) -> tuple[np.ndarray, np.ndarray]:
    """``(qpos, qvel)`` copies of any member env's simulator state."""
    sim = getattr(env.unwrapped, "point_env", env.unwrapped)
    return sim.data.qpos.copy(), sim.data.qvel.copy()


def scripted_maze_demonstrations(n_episodes: int = 4, seed: int = 0, path=None):
    """Demonstrations of the scripted gap-path controller in the PointMaze *source*, via imitation's rollout."""
    from imitation.data import rollout
    from imitation.data.wrappers import RolloutInfoWrapper
    from stable_baselines3.common.env_util import make_vec_env

    from odirl_envs.point_maze import SOURCE_GAP_PATH

    venv = make_vec_env(
        "OdirlPointMazeHardExploration-source-v0", n_envs=1, seed=seed, wrapper_class=RolloutInfoWrapper
    )
    controller = WaypointController(venv.envs[0], path or SOURCE_GAP_PATH)

    def policy(obs, states, episode_starts):
        if episode_starts is not None and episode_starts[0]:
            controller.reset()
        return controller(obs[0])[None], None

    trajectories = rollout.rollout(policy, venv, rollout.make_min_episodes(n_episodes), rng=np.random.default_rng(seed))
    venv.close()
    return list(trajectories)[:n_episodes]


@pytest.fixture(scope="session")
def maze_demos():
    """Four scripted source-domain PointMaze demonstrations (300 transitions each)."""
    return scripted_maze_demonstrations()
