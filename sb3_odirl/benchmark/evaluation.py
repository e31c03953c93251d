"""Evaluate trained policies in a domain by its ground truth: return, and for mazes, success."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np


@dataclasses.dataclass
class Evaluation:
    """Ground-truth results of ``n`` episodes.

    :param returns: ground-truth return per episode.
    :param reached: whether ``info["is_success"]`` was true at any step (None where undefined).
    :param final_success: ``info["is_success"]`` at the last step (None where undefined).
    :param xy: per episode, the (T+1, 2) positions (the first two observation entries) for plots.
    :param terminated: whether the episode ended by termination (Ant's health check: the torso
        outside ``healthy_z_range``), not by the time limit.
    """

    returns: np.ndarray
    reached: np.ndarray | None
    final_success: np.ndarray | None
    xy: list[np.ndarray]
    terminated: np.ndarray

    @property
    def lengths(self) -> np.ndarray:
        """Steps per episode."""
        return np.array([len(path) - 1 for path in self.xy])

    def summary(self) -> dict[str, float]:
        """Means over episodes (return std too; ``terminated_rate``: the share ended by termination)."""
        out = {
            "return_mean": float(self.returns.mean()),
            "return_std": float(self.returns.std()),
            "episodes": len(self.returns),
            "length_mean": float(self.lengths.mean()),
            "terminated_rate": float(self.terminated.mean()),
        }
        if self.reached is not None:
            out["reached_rate"] = float(self.reached.mean())
            out["success_rate"] = float(self.final_success.mean())
        return out


def evaluate(
    model: Any,
    env_id: str,
    n_episodes: int = 20,
    seed: int = 10_000,
    deterministic: bool = True,
    env_kwargs: dict[str, Any] | None = None,
) -> Evaluation:
    """Run ``model.predict`` for ``n_episodes`` episodes of ``env_id`` (seeded ``seed``, ``seed + 1``, ...).

    :param env_kwargs: ``gym.make`` arguments (None: the registered env as it is, the task scored on).
    """
    env = gym.make(env_id, **(env_kwargs or {}))
    norm = model.get_vec_normalize_env() if hasattr(model, "get_vec_normalize_env") else None
    returns, reached, final, paths, ended = [], [], [], [], []
    has_success = None
    try:
        for episode in range(n_episodes):
            obs, info = env.reset(seed=seed + episode)
            ret, hit, xy = 0.0, False, [np.asarray(obs[:2])]
            done = False
            while not done:
                policy_obs = obs if norm is None else norm.normalize_obs(obs)  # models act on what they trained on
                action, _ = model.predict(policy_obs, deterministic=deterministic)
                obs, reward, terminated, truncated, info = env.step(action)
                ret += float(reward)
                has_success = "is_success" in info
                hit |= bool(info.get("is_success", False))
                xy.append(np.asarray(obs[:2]))
                done = terminated or truncated
            returns.append(ret)
            reached.append(hit)
            final.append(bool(info.get("is_success", False)))
            paths.append(np.stack(xy))
            ended.append(bool(terminated))
    finally:
        env.close()
    return Evaluation(
        np.array(returns),
        np.array(reached) if has_success else None,
        np.array(final) if has_success else None,
        paths,
        np.array(ended),
    )
