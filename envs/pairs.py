"""The paired-domain registry: which source and target ids form a pair, and what differs.

This module is imported by Gymnasium's plugin loader while ``gymnasium`` itself is
still half-imported, so it must not import ``gymnasium`` at top level, nor any
simulator. Entry points are strings, resolved only when an env is made.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from typing import Any


class UnknownPairError(KeyError):
    """Raised for a pair name or env id that is not registered; the message lists the known ones."""

    def __str__(self) -> str:  # KeyError would print the message with quotes around it
        return str(self.args[0]) if self.args else ""


@dataclasses.dataclass(frozen=True)
class EnvPair:
    """One source/target pair of domains.

    Both members share observation space, action space, initial-state distribution,
    horizon and ground-truth reward; only the transition dynamics differ.

    :param name: the pair's name, e.g. ``"OdirlAnt"``.
    :param source_id: Gymnasium id of the source domain (where the expert demonstrated).
    :param target_id: Gymnasium id of the target domain (where we train).
    :param shift: one line saying how the target's dynamics differ from the source's.
    :param entry_point: ``"module:callable"`` that builds either member.
    :param source_kwargs: keyword arguments of the source member.
    :param target_kwargs: keyword arguments of the target member.
    :param max_episode_steps: the shared horizon (the longest an episode runs).
    :param fixed_horizon: whether every episode runs exactly ``max_episode_steps``
        (AIRL-style methods are biased otherwise; imitation refuses variable horizons
        unless told to allow them).
    """

    name: str
    source_id: str
    target_id: str
    shift: str
    entry_point: str
    source_kwargs: Mapping[str, Any]
    target_kwargs: Mapping[str, Any]
    max_episode_steps: int
    fixed_horizon: bool = True
    #: The paper's r for this task: target steps per source step (30 PointMaze, 100 locomotion).
    source_ratio: int = 100

    @property
    def ids(self) -> tuple[str, str]:
        """``(source_id, target_id)``."""
        return self.source_id, self.target_id

    def domain_of(self, env_id: str) -> str:
        """Return ``"source"`` or ``"target"`` for a member id of this pair."""
        if env_id == self.source_id:
            return "source"
        if env_id == self.target_id:
            return "target"
        raise UnknownPairError(f"{env_id!r} is not a member of pair {self.name!r} (members: {self.ids}).")


def _pair(
    name: str,
    shift: str,
    entry_point: str,
    source: dict,
    target: dict,
    horizon: int,
    fixed: bool = True,
    source_ratio: int = 100,
    version: int = 0,
) -> EnvPair:
    return EnvPair(
        name=name,
        source_id=f"{name}-source-v{version}",
        target_id=f"{name}-target-v{version}",
        shift=shift,
        entry_point=entry_point,
        source_kwargs=source,
        target_kwargs=target,
        max_episode_steps=horizon,
        fixed_horizon=fixed,
        source_ratio=source_ratio,
    )


class _PairRegistry(Mapping[str, EnvPair]):
    """Read-only mapping from pair name to :class:`EnvPair` with a helpful missing-key error."""

    def __init__(self, pairs: list[EnvPair]) -> None:
        self._pairs = {p.name: p for p in pairs}

    def __getitem__(self, name: str) -> EnvPair:
        try:
            return self._pairs[name]
        except KeyError:
            raise UnknownPairError(
                f"Unknown pair {name!r}. Registered pairs: {', '.join(self._pairs)}. "
                f"Env ids are '<pair>-source-v<N>' and '<pair>-target-v<N>'."
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._pairs)

    def __len__(self) -> int:
        return len(self._pairs)

    def __repr__(self) -> str:
        return f"PAIRS({list(self._pairs)})"


PAIRS: Mapping[str, EnvPair] = _PairRegistry(
    [
        _pair(
            "OdirlPointMaze",
            "the wall at y = 0.3 reaches x = 0.4 instead of 0.2 (the paper's 'the obstacle is wider'), "
            "closing the part of the opening the source expert passes through",
            "odirl_envs.paper_maze:make_paper_maze",
            {"domain": "source"},
            {"domain": "target"},
            300,
            source_ratio=30,  # the paper's r for PointMaze
            version=1,  # v0 was the gymnasium-robotics maze, now OdirlPointMazeHardExploration-*-v0
        ),
        _pair(
            "OdirlPointMazeHardExploration",
            "the horizontal obstacle between start and goal is three cells wide instead of one, "
            "closing the gap next to it: the way around is two cells further right",
            "odirl_envs.point_maze:make_point_maze",
            {"domain": "source"},
            {"domain": "target"},
            300,
            source_ratio=30,
        ),
        _pair(
            "OdirlHalfCheetah",
            "back-thigh and front-thigh actuators (action 0 and 3) disabled: their entries are zeroed",
            "odirl_envs.locomotion:make_half_cheetah",
            {"disable_thighs": False},
            {"disable_thighs": True},
            1000,
        ),
        _pair(
            "OdirlAnt",
            "the four actuators (hip and ankle) of the two hind legs disabled: their entries are zeroed",
            "odirl_envs.locomotion:make_ant",
            {"disable_hind_legs": False},
            {"disable_hind_legs": True},
            1000,
            fixed=False,  # Ant-v4 ends an episode when the torso leaves its healthy range
        ),
    ]
)


def env_ids() -> list[str]:
    """Every registered id, source and target of every pair."""
    return [env_id for pair in PAIRS.values() for env_id in pair.ids]


def pair_of(env_id: str) -> EnvPair:
    """Return the pair that ``env_id`` (a source or target id, or a pair name) belongs to.

    :raises UnknownPairError: naming the registered ids when ``env_id`` is none of them.
    """
    for pair in PAIRS.values():
        if env_id in pair.ids or env_id == pair.name:
            return pair
    raise UnknownPairError(f"{env_id!r} is not a registered ODIRL env id. Registered ids: {', '.join(env_ids())}.")


def register_envs() -> None:
    """Register every pair's source and target id with Gymnasium (idempotent).

    Called by Gymnasium's plugin loader through the ``gymnasium.envs`` entry point
    (``__root__`` key) on ``import gymnasium``.
    """
    # `gym.register` does not exist yet while gymnasium is half-imported.
    from gymnasium.envs.registration import register, registry

    for pair in PAIRS.values():
        for env_id, kwargs in ((pair.source_id, pair.source_kwargs), (pair.target_id, pair.target_kwargs)):
            if env_id in registry:
                continue
            register(
                id=env_id,
                entry_point=pair.entry_point,
                kwargs=dict(kwargs),
                max_episode_steps=pair.max_episode_steps,
            )
