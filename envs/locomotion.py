"""Locomotion pairs: the target robot has some actuators disabled.

A disabled actuator's action entry is forced to zero before simulation (the
paper's code does the same). Which entries is derived from the MuJoCo model,
not from magic numbers: by actuator name for HalfCheetah, and by leg geometry
for Ant, whose XML names the legs inconsistently and leaves actuators unnamed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.mujoco.ant_v4 import AntEnv
from gymnasium.envs.mujoco.half_cheetah_v4 import HalfCheetahEnv

#: HalfCheetah actuators the paper calls "shoulder joint and hip joint".
HALF_CHEETAH_DISABLED = ("bthigh", "fthigh")


class DisabledActuators(gym.ActionWrapper):
    """Force some action entries to zero before they reach the simulator.

    The caller's action array is never modified; a copy is zeroed.

    :param env: the env to wrap (Box action space).
    :param indices: action indices to disable.
    """

    def __init__(self, env: gym.Env, indices: Sequence[int]) -> None:
        super().__init__(env)
        if not isinstance(env.action_space, gym.spaces.Box):
            raise TypeError(f"DisabledActuators needs a Box action space, got {env.action_space}.")
        n = env.action_space.shape[0]
        bad = [i for i in indices if not 0 <= i < n]
        if bad:
            raise ValueError(f"Actuator indices {bad} are out of range for an action space of size {n}.")
        self.disabled = tuple(sorted(int(i) for i in indices))

    def action(self, action: np.ndarray) -> np.ndarray:
        """A copy of ``action`` with the disabled entries set to zero."""
        action = np.array(action, copy=True)
        action[..., list(self.disabled)] = 0
        return action


class AbsorbingTermination(gym.Wrapper):
    """After the env terminates, stay in an absorbing state until the time limit instead of ending.

    Kostrikov et al.'s absorbing states (Discriminator-Actor-Critic, ICLR 2019), for adversarial
    imitation on an env that terminates: the step that terminates returns ``absorbing_obs`` (its
    reward is the env's), and every later step returns it again with reward 0 whatever the action,
    until the ``TimeLimit`` outside truncates the episode. Episodes then all have the time limit's
    length, so a learned reward cannot be earned or avoided by ending early (the variable-horizon
    bias of AIRL-style rewards), and the reward learned for the absorbing state prices the
    termination: the expert's data never holds it. The ground-truth return is the terminating
    env's. ``info["absorbing"]`` marks the steps from the one that terminated on.

    :param env: the env to wrap.
    :param absorbing_obs: an observation no real state has (Ant: zeros, whose orientation quaternion
        has norm 0, never 1); the env's observation space must contain it.
    """

    def __init__(self, env: gym.Env, absorbing_obs: np.ndarray) -> None:
        super().__init__(env)
        self.absorbing_obs = np.asarray(absorbing_obs, dtype=env.observation_space.dtype)
        if not env.observation_space.contains(self.absorbing_obs):
            raise ValueError(f"absorbing_obs {self.absorbing_obs} is not in {env.observation_space}.")
        self.absorbed = False

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the env and leave the absorbing state."""
        self.absorbed = False
        return self.env.reset(**kwargs)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """The env's step until it terminates; from then on the absorbing state, reward 0."""
        if self.absorbed:
            return self.absorbing_obs.copy(), 0.0, False, False, {"absorbing": True}
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated:
            self.absorbed = True
            return self.absorbing_obs.copy(), reward, False, truncated, {**info, "absorbing": True}
        return obs, reward, terminated, truncated, info


def actuators_by_name(model: mujoco.MjModel, names: Sequence[str]) -> tuple[int, ...]:
    """Indices of the named actuators in ``model``."""
    return tuple(model.actuator(name).id for name in names)


def hind_leg_actuators(model: mujoco.MjModel, root: str = "torso") -> tuple[int, ...]:
    """Indices of the actuators that drive the legs behind the ``root`` body along +x.

    Follows actuator -> joint -> body -> leg (the subtree under one child of
    ``root``). A leg is "hind" when its hip body, the top-most body in the leg that
    carries a joint, lies at x below the root's x in the model's initial pose.
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root_id = model.body(root).id
    hind = []
    for actuator in range(model.nu):
        body = model.jnt_bodyid[model.actuator_trnid[actuator, 0]]
        chain = [body]  # from the actuated body up to the leg's top body (a child of root)
        while model.body_parentid[chain[-1]] != root_id:
            if chain[-1] == 0:
                raise ValueError(f"Actuator {actuator} does not drive a body under {root!r}.")
            chain.append(model.body_parentid[chain[-1]])
        hip = next(b for b in reversed(chain) if model.body_jntnum[b] > 0)
        if data.xpos[hip, 0] < data.xpos[root_id, 0]:
            hind.append(actuator)
    return tuple(hind)


def make_half_cheetah(disable_thighs: bool, **kwargs: Any) -> gym.Env:
    """HalfCheetah-v4; with ``disable_thighs`` the back- and front-thigh actuators are disabled."""
    env = HalfCheetahEnv(**kwargs)
    if not disable_thighs:
        return env
    return DisabledActuators(env, actuators_by_name(env.model, HALF_CHEETAH_DISABLED))


def make_ant(disable_hind_legs: bool, absorbing_termination: bool = False, **kwargs: Any) -> gym.Env:
    """Ant-v4; with ``disable_hind_legs`` the hip and ankle actuators of both hind legs are disabled.

    :param absorbing_termination: the health check's termination becomes an absorbing state
        (:class:`AbsorbingTermination`, the zero observation) until the time limit: a fixed horizon
        whose learned reward can still price falling or hopping out of ``healthy_z_range``.
    :param kwargs: Ant-v4's own (``terminate_when_unhealthy``, ``healthy_z_range``, ...).
    """
    if absorbing_termination and not kwargs.get("terminate_when_unhealthy", True):
        raise ValueError(
            "absorbing_termination=True absorbs the health check's termination, which "
            "terminate_when_unhealthy=False switches off; drop one of the two."
        )
    env: gym.Env = AntEnv(**kwargs)
    if disable_hind_legs:
        env = DisabledActuators(env, hind_leg_actuators(env.model))
    if absorbing_termination:
        env = AbsorbingTermination(env, np.zeros(env.observation_space.shape))
    return env


def replay_transitions(env: gym.Env, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The next observations ``env``'s own dynamics give from each ``(s, a)`` (one env step each).

    The observations of HalfCheetah-v4 and Ant-v4 leave out the root's x (and y for Ant);
    the dynamics do not depend on them (a flat floor), so the state is set with them at 0.
    The action goes through the env's :class:`DisabledActuators` (the target's zeroed
    entries), then ``frame_skip`` simulator steps, as ``env.step`` would. MuJoCo's contact
    solver warm-starts from the previous step, so a replay of a feasible transition gives
    its ``s'`` back to about 1e-8, not bit for bit. The env's episode (step count, its state)
    is not restored: use an env kept for replays.

    :param env: a HalfCheetah or Ant member of a locomotion pair (any wrapping); reset it first.
    :param obs: observations, shape (N, obs_dim).
    :param actions: actions, shape (N, act_dim).
    :return: next observations, shape (N, obs_dim).
    """
    robot = env.unwrapped
    if not isinstance(robot, (HalfCheetahEnv, AntEnv)):
        raise TypeError(f"replay_transitions needs a HalfCheetah or Ant env, got {type(robot).__name__}.")
    if not robot._exclude_current_positions_from_observation:
        raise ValueError("replay_transitions needs observations without the root position (the pairs' default).")
    n_root = 1 if isinstance(robot, HalfCheetahEnv) else 2  # root x (HalfCheetah), root x and y (Ant)
    disabled = next((w for w in _wrappers(env) if isinstance(w, DisabledActuators)), None)
    obs, actions = np.asarray(obs, dtype=np.float64), np.asarray(actions, dtype=np.float64)
    nq_obs = robot.model.nq - n_root
    out = np.empty_like(obs)
    for i in range(len(obs)):
        qpos = np.concatenate([np.zeros(n_root), obs[i, :nq_obs]])
        robot.set_state(qpos, obs[i, nq_obs : nq_obs + robot.model.nv].copy())
        action = actions[i] if disabled is None else disabled.action(actions[i])
        robot.do_simulation(action, robot.frame_skip)
        out[i] = robot._get_obs()
    return out


def _wrappers(env: gym.Env) -> list[gym.Env]:
    """``env`` and every wrapper inside it, outermost first."""
    chain = [env]
    while isinstance(chain[-1], gym.Wrapper):
        chain.append(chain[-1].env)
    return chain
