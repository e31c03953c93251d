"""Provenance of every result: the command, the commit, the machine, package versions, wall time."""

from __future__ import annotations

import datetime
import importlib.metadata
import os
import platform
import shlex
import subprocess
import sys
import time
from typing import Any

#: Packages whose versions go into every stats file and benchmark result.
PROVENANCE_PACKAGES = (
    "sb3-odirl",
    "stable-baselines3",
    "imitation",
    "gymnasium",
    "gymnasium-robotics",
    "mujoco",
    "torch",
    "numpy",
)


def git_state() -> tuple[str, bool | None]:
    """``(HEAD commit, whether tracked files differ from it)`` of the checkout in the working directory."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = bool(
            subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True, text=True, check=True
            ).stdout.strip()
        )
    except (OSError, subprocess.CalledProcessError):
        return "unknown", None
    return commit, dirty


#: The checkout when this process imported us: the code a long benchmark runs, whatever is committed meanwhile.
GIT_AT_START = git_state()


def provenance(started: float) -> dict[str, Any]:
    """Command, commit (at the start and at the end), machine, package versions and wall time of this process."""
    commit, dirty = git_state()
    versions = {}
    for name in PROVENANCE_PACKAGES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "command": " ".join(shlex.quote(a) for a in [os.path.basename(sys.executable), *sys.orig_argv[1:]]),
        "commit": commit,
        "uncommitted_changes": dirty,
        "commit_at_start": GIT_AT_START[0],
        "uncommitted_changes_at_start": GIT_AT_START[1],
        "machine": f"{platform.node()} {platform.machine()} {os.cpu_count()} cores, {platform.platform()}",
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "packages": versions,
        "wall_s": round(time.time() - started, 1),
    }
