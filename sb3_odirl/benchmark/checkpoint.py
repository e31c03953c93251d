"""Checkpoints of one benchmark run: a run killed half-way resumes from its last evaluation point.

A run (one method, one seed) trains in stretches between evaluation points. After each
evaluation, :meth:`RunCheckpoint.save` writes everything that continuing needs to the
run's folder: the model (``save``), what ``save`` leaves out (the replay buffers of the
adversarial methods, including ODIRL's ``B_source`` and ``B_target``; BC's optimizer; a plain
SB3 algorithm's VecNormalize statistics),
the global RNG states, and last ``progress.json`` with the evaluations so far. The model
files carry the evaluation point in their name and ``progress.json`` names the ones it
belongs to, so a kill at any moment leaves a consistent checkpoint: the previous one
until the new ``progress.json`` has replaced it.

Under ``benchmarks/`` the checkpoints are committed with the results, so that a run a session
could not finish resumes in the next session's clone. A file over :data:`LOCAL_ONLY_BYTES` (ODIRL's
``B_target`` on Ant: about 49 MB per 100k target transitions, 490 MB at 1M) is named
``*.local.<ext>``, which git ignores; a clone without it starts that run over, with a warning.

A resumed run continues the same training, but it is not a bit-for-bit replica of an
uninterrupted one: the envs restart their episodes, and the generator's batch sampling
and the env's noise stream continue from the checkpoint's RNG states rather than from
where the killed process was.
"""

from __future__ import annotations

import json
import os
import pathlib
import random
import shutil
import warnings
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

from sb3_odirl.adversarial import AdversarialAlgorithm
from sb3_odirl.baselines import BC

#: Files of one checkpoint besides ``progress.json``, by what the algorithm needs.
_MODEL, _BUFFERS, _BC_STATE, _RNG, _VEC_NORM = "model", "buffers", "bc_state", "rng", "vec_normalize"

#: Checkpoint files larger than this stay on the machine that wrote them (``*.local.<ext>``, ignored by
#: git): GitHub refuses files over 100 MB and warns over 50 MB.
LOCAL_ONLY_BYTES = 50 * 2**20


class CheckpointMismatchError(ValueError):
    """A checkpoint was made by a run with other settings than the one that would resume it."""


class RunCheckpoint:
    """The checkpoint folder of one run.

    :param folder: where this run's checkpoint lives (one folder per method and seed).
    :param settings: what must match for a resume (budget, evaluation points, overrides...);
        a checkpoint made with other settings is refused, never mixed into this run.
    """

    def __init__(self, folder: str | os.PathLike, settings: dict[str, Any]) -> None:
        self.folder = pathlib.Path(folder)
        self.settings = json.loads(json.dumps(settings))  # as it reads back from JSON
        self.progress_file = self.folder / "progress.json"

    def load(self) -> dict[str, Any] | None:
        """The progress of the last checkpoint (``history``, ``points_done``, ...), or None if there is none.

        None too, with a warning, when a file of the checkpoint is missing: a ``*.local.*`` file does
        not travel with git, so a clone elsewhere has the checkpoint's progress but cannot resume it.
        """
        if not self.progress_file.is_file():
            return None
        progress = json.loads(self.progress_file.read_text())
        absent = sorted(name for name in progress.get("files", {}).values() if not (self.folder / name).is_file())
        if absent:
            warnings.warn(
                f"The checkpoint in {self.folder} lacks {', '.join(absent)} (files over {LOCAL_ONLY_BYTES >> 20} MiB "
                "stay on the machine that wrote them): this run starts over from step 0.",
                stacklevel=2,
            )
            return None
        if progress["settings"] != self.settings:
            keys = {**progress["settings"], **self.settings}
            changed = sorted(k for k in keys if progress["settings"].get(k) != self.settings.get(k))
            then = {k: progress["settings"].get(k) for k in changed}
            now = {k: self.settings.get(k) for k in changed}
            raise CheckpointMismatchError(
                f"The checkpoint in {self.folder} was made with other settings ({then} there, {now} now). "
                f"Resume with the same settings, or delete {self.folder} to start this run over."
            )
        return progress

    def peek(self) -> dict[str, Any] | None:
        """The last checkpoint's progress as it is (whatever its settings; for reports), or None."""
        if not self.progress_file.is_file():
            return None
        return json.loads(self.progress_file.read_text())

    def save(self, model: Any, progress: dict[str, Any]) -> None:
        """Write the model at evaluation point ``progress["points_done"]`` and then, atomically, ``progress``."""
        self.folder.mkdir(parents=True, exist_ok=True)
        tag = f"point{progress['points_done']}"
        files = {_MODEL: f"{_MODEL}_{tag}.zip", _RNG: f"{_RNG}_{tag}.pt"}
        model.save(self.folder / files[_MODEL])
        if isinstance(model, AdversarialAlgorithm):
            files[_BUFFERS] = f"{_BUFFERS}_{tag}.pkl"
            model.save_replay_buffer(self.folder / files[_BUFFERS])
        if isinstance(model, BC):
            files[_BC_STATE] = f"{_BC_STATE}_{tag}.pt"
            model.save_training_state(self.folder / files[_BC_STATE])
        norm = None if isinstance(model, (AdversarialAlgorithm, BC)) else model.get_vec_normalize_env()
        if norm is not None:  # an SB3 algorithm's VecNormalize: its statistics (SB3's save leaves them out)
            files[_VEC_NORM] = f"{_VEC_NORM}_{tag}.pkl"
            stats = {"ret_rms": norm.ret_rms, **({"obs_rms": norm.obs_rms} if norm.norm_obs else {})}
            save_to_pkl(self.folder / files[_VEC_NORM], stats)
        # The global generators PPO's action sampling and SB3's buffers draw from.
        rng = {"torch": th.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}  # noqa: NPY002
        th.save(rng, self.folder / files[_RNG])
        for key, name in files.items():
            path = self.folder / name
            if path.stat().st_size > LOCAL_ONLY_BYTES:
                files[key] = f"{path.stem}.local{path.suffix}"
                os.replace(path, self.folder / files[key])
        tmp = self.progress_file.with_suffix(".json.tmp")
        tmp.write_text(json.dumps({**progress, "settings": self.settings, "files": files}, indent=1))
        os.replace(tmp, self.progress_file)  # the checkpoint is now this one
        for stale in self.folder.iterdir():
            if stale.name not in {*files.values(), self.progress_file.name}:
                stale.unlink()

    def restore(self, model: Any, progress: dict[str, Any]) -> Any:
        """The model of the checkpoint, built from ``model`` (a fresh one of the same run); RNG states restored.

        The adversarial facades and PPO come back through their class's ``load`` (PPO on
        ``model``'s env), BC through ``load_training_state`` into ``model``.
        """
        files = progress["files"]
        path = self.folder / files[_MODEL]
        if _BC_STATE in files:
            model.load_training_state(self.folder / files[_BC_STATE])
        elif _BUFFERS in files:
            model = type(model).load(path)
            model.load_replay_buffer(self.folder / files[_BUFFERS])
        else:  # an SB3 algorithm
            model = type(model).load(path, env=model.get_env(), device=model.device)
            if _VEC_NORM in files:
                stats = load_from_pkl(self.folder / files[_VEC_NORM])
                norm = model.get_vec_normalize_env()
                for name, value in stats.items():
                    setattr(norm, name, value)
        rng = th.load(self.folder / files[_RNG], weights_only=False)
        th.set_rng_state(rng["torch"])
        np.random.set_state(rng["numpy"])  # noqa: NPY002
        random.setstate(rng["python"])
        return model

    def clear(self) -> None:
        """Delete the checkpoint (once the run's results are written)."""
        shutil.rmtree(self.folder, ignore_errors=True)
