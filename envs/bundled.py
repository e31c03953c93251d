"""The experts and demonstrations bundled with each pair (package data of ``odirl_envs``).

Each pair's folder ``odirl_envs/data/<pair>/`` holds:

- ``expert.zip``: the SAC expert trained in the source (SB3 format, raw observations);
- ``demonstrations/``: its source-domain episodes in imitation's format;
- ``stats.json``: counts, returns, success rates in source and target, and provenance.

Regenerate with ``python -m sb3_odirl.experts bundle <pair>`` (see README, "Experts").
"""

from __future__ import annotations

import json
import pathlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from odirl_envs.pairs import pair_of

if TYPE_CHECKING:  # heavy imports stay out of gymnasium's plugin loading
    from imitation.data.types import TrajectoryWithRew
    from stable_baselines3.common.base_class import BaseAlgorithm

DATA_ROOT = pathlib.Path(__file__).resolve().parent / "data"
EXPERT_FILE, DEMONSTRATIONS_DIR, STATS_FILE = "expert.zip", "demonstrations", "stats.json"


class BundledDataError(FileNotFoundError):
    """A bundled file is missing or unreadable; the message names it and the command that regenerates it."""


def data_dir(pair_name: str) -> pathlib.Path:
    """The package-data folder of a pair (any member id or the pair name)."""
    return DATA_ROOT / pair_of(pair_name).name


def _fail(path: pathlib.Path, pair: str, problem: str) -> BundledDataError:
    return BundledDataError(
        f"{problem}: {path}. Regenerate the bundled expert, demonstrations and stats with "
        f"`python -m sb3_odirl.experts bundle {pair}` (after `python -m sb3_odirl.experts train {pair}`)."
    )


def load_stats(pair_name: str) -> dict[str, Any]:
    """The ``stats.json`` of a pair's bundle."""
    name = pair_of(pair_name).name
    path = data_dir(name) / STATS_FILE
    if not path.is_file():
        raise _fail(path, name, "No bundled stats file")
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise _fail(path, name, f"Unreadable stats file ({e})") from e


def load_demonstrations(pair_name: str) -> Sequence[TrajectoryWithRew]:
    """The bundled source-domain demonstrations of a pair, as imitation ``TrajectoryWithRew`` (raw observations).

    :raises BundledDataError: when the dataset is missing, unreadable, or does not match its stats file.
    """
    from imitation.data import serialize

    name = pair_of(pair_name).name
    path = data_dir(name) / DEMONSTRATIONS_DIR
    if not path.is_dir():
        raise _fail(path, name, "No bundled demonstrations")
    expected = load_stats(name)["demonstrations"]
    try:
        trajectories = serialize.load_with_rewards(path)
        n_transitions = sum(len(t.acts) for t in trajectories)
    except Exception as e:  # datasets raises many kinds of error on a damaged folder
        raise _fail(path, name, f"Corrupt demonstrations ({type(e).__name__}: {e})") from e
    if (len(trajectories), n_transitions) != (expected["episodes"], expected["transitions"]):
        raise _fail(
            path,
            name,
            f"Demonstrations hold {len(trajectories)} episodes / {n_transitions} transitions but "
            f"{STATS_FILE} says {expected['episodes']} / {expected['transitions']}",
        )
    return trajectories


def load_expert(pair_name: str, device: str = "cpu") -> BaseAlgorithm:
    """The bundled SAC expert of a pair; its ``predict`` takes raw observations.

    :raises BundledDataError: when the file is missing or unreadable.
    """
    from stable_baselines3 import SAC

    name = pair_of(pair_name).name
    path = data_dir(name) / EXPERT_FILE
    if not path.is_file():
        raise _fail(path, name, "No bundled expert")
    try:
        return SAC.load(path, device=device)
    except Exception as e:  # a damaged zip raises zipfile, pickle or torch errors
        raise _fail(path, name, f"Corrupt expert ({type(e).__name__}: {e})") from e
