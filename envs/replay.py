"""Replays in a domain's simulator: the next observation its own dynamics give from ``(s, a)``.

The off-dynamics setting has the target as a simulator, and demonstrations are source
transitions ``(s, a, s')``; replaying a demonstration's ``(s, a)`` in the target gives the
target's own next state ``s'_T`` at exactly the expert's support. Every pair's members
can be replayed from their observations alone: the mazes observe the whole state, and
the locomotion robots leave out only the root's position, which their dynamics do not
depend on.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def replay_transitions(env: Any, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The next observations of one simulator step from each ``(obs[i], actions[i])`` in ``env``.

    :param env: a member of a registered pair, as an env (any wrapping; reset it first,
        and keep it for replays: its episode is not restored) or as an env id (a fresh
        env is made, used and closed).
    :param obs: observations, shape (N, *observation_space.shape).
    :param actions: actions, shape (N, *action_space.shape).
    :return: next observations, shape (N, *observation_space.shape).
    :raises TypeError: for an env of no registered pair, naming what it is.
    """
    if isinstance(env, str):
        import gymnasium as gym

        made = gym.make(env)
        made.reset(seed=0)
        try:
            return replay_transitions(made, obs, actions)
        finally:
            made.close()
    from gymnasium.envs.mujoco.ant_v4 import AntEnv
    from gymnasium.envs.mujoco.half_cheetah_v4 import HalfCheetahEnv

    from odirl_envs import locomotion, paper_maze, point_maze

    base = env.unwrapped
    if isinstance(base, paper_maze.PaperPointMazeEnv):
        return paper_maze.replay_transitions(env, obs, actions)
    if isinstance(base, point_maze.OdirlPointMazeEnv):
        return point_maze.replay_transitions(env, obs, actions)
    if isinstance(base, (HalfCheetahEnv, AntEnv)):
        return locomotion.replay_transitions(env, obs, actions)
    raise TypeError(
        f"No replay is known for {type(base).__name__}: replays are defined for the registered pairs' "
        "envs (OdirlPointMaze, OdirlPointMazeHardExploration, OdirlHalfCheetah, OdirlAnt)."
    )
