"""SAC experts in each pair's source domain: train (resumable), evaluate, select the best checkpoint.

``python -m sb3_odirl.experts train OdirlHalfCheetah`` trains with the
hyperparameters of ``zoo_configs/sac.yml`` (keyed by the source env id),
checkpoints the model and replay buffer every ``--save-freq`` steps, evaluates
in the source every ``--eval-freq`` steps and keeps the best model by mean
evaluation return (rl-zoo's ``best_model.zip``). Run the same command again after
an interruption and it resumes from the latest checkpoint.
"""

from __future__ import annotations

import json
import os
import pathlib
import re
import time
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor

import odirl_envs
from sb3_odirl.zoo.config import load_hyperparams, split_run_keys

DEFAULT_LOG_FOLDER = pathlib.Path("runs/experts")
#: Demonstration episodes bundled per pair (within the repo's 30 MB budget for all bundles).
DEMO_EPISODES = {"OdirlPointMaze": 50, "OdirlPointMazeHardExploration": 50, "OdirlHalfCheetah": 25, "OdirlAnt": 25}
#: The pair whose experts are scripted (``demonstrations.bundle_scripted_maze`` says why); nothing to train.
SCRIPTED_PAIR = "OdirlPointMaze"
_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip$")


def run_dir(pair_name: str, seed: int, log_folder: str | os.PathLike = DEFAULT_LOG_FOLDER) -> pathlib.Path:
    """The folder of one expert training run."""
    return pathlib.Path(log_folder) / f"{pair_name}_seed{seed}"


def latest_checkpoint(folder: pathlib.Path) -> tuple[pathlib.Path, int] | None:
    """The newest ``rl_model_<steps>_steps.zip`` under ``folder/checkpoints`` that has its replay buffer."""
    found = []
    for path in (folder / "checkpoints").glob("rl_model_*_steps.zip"):
        match = _CHECKPOINT.search(path.name)
        buffer = path.with_name(f"rl_model_replay_buffer_{match.group(1)}_steps.pkl") if match else None
        if match and buffer.is_file():
            found.append((int(match.group(1)), path))
    if not found:
        return None
    steps, path = max(found)
    return path, steps


class LatestBufferCheckpoint(CheckpointCallback):
    """SB3's CheckpointCallback that keeps only the newest replay buffer (each is ~100 MB for Ant).

    Model checkpoints are all kept (a few MB each); only the newest buffer is needed to resume.
    """

    def _on_step(self) -> bool:
        result = super()._on_step()
        if self.save_replay_buffer and self.n_calls % self.save_freq == 0:
            newest = self._checkpoint_path("replay_buffer_", extension="pkl")
            for old in pathlib.Path(self.save_path).glob("rl_model_replay_buffer_*_steps.pkl"):
                if old != pathlib.Path(newest):
                    old.unlink()
        return result


class ResumableEvalCallback(EvalCallback):
    """SB3's EvalCallback that carries earlier evaluations (and the best score) across a resume.

    Without this, a resumed run would forget its best score and overwrite
    ``best_model.zip`` with the first, possibly worse, evaluation after the resume.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        if self.log_path is not None and os.path.isfile(self.log_path + ".npz"):
            old = np.load(self.log_path + ".npz")
            self.evaluations_timesteps = list(old["timesteps"])
            self.evaluations_results = [list(r) for r in old["results"]]
            self.evaluations_length = [list(r) for r in old["ep_lengths"]]
            if "successes" in old:
                self._is_success_buffer = []
                self.evaluations_successes = [list(r) for r in old["successes"]]
            if self.evaluations_results:
                self.best_mean_reward = float(np.max(np.mean(old["results"], axis=1)))


def train_expert(
    pair_name: str,
    seed: int = 0,
    total_timesteps: int | None = None,
    log_folder: str | os.PathLike = DEFAULT_LOG_FOLDER,
    eval_freq: int = 10_000,
    n_eval_episodes: int = 10,
    save_freq: int = 20_000,
    progress_bar: bool = False,
    verbose: int = 1,
    config: str | os.PathLike | None = None,
) -> pathlib.Path:
    """Train (or resume) a SAC expert in the source domain of ``pair_name``; return its run folder.

    :param pair_name: a registered pair, e.g. ``"OdirlAnt"`` (or any member id).
    :param seed: seed of the run (SAC, env and evaluation env).
    :param total_timesteps: total budget; default ``n_timesteps`` from ``zoo_configs/sac.yml``.
    :param log_folder: where run folders go.
    :param eval_freq: evaluate in the source every this many steps.
    :param n_eval_episodes: episodes per evaluation.
    :param save_freq: checkpoint (model and replay buffer) every this many steps.
    :param progress_bar: show SB3's progress bar.
    :param verbose: SB3 verbosity.
    :param config: another YAML file instead of ``zoo_configs/sac.yml``.
    """
    pair = odirl_envs.pair_of(pair_name)
    run, kwargs = split_run_keys(load_hyperparams("sac", pair.source_id, config))
    budget = int(total_timesteps if total_timesteps is not None else run["n_timesteps"])
    folder = run_dir(pair.name, seed, log_folder)
    folder.mkdir(parents=True, exist_ok=True)
    th.set_num_threads(1)  # two runs share two cores; more threads only contend

    env = make_vec_env(pair.source_id, n_envs=1, seed=seed)
    eval_env = Monitor(gym.make(pair.source_id))
    eval_env.reset(seed=seed + 10_000)
    resume = latest_checkpoint(folder)
    if resume is None:
        model = SAC(
            run.get("policy", "MlpPolicy"),
            env,
            seed=seed,
            verbose=verbose,
            tensorboard_log=str(folder / "tb"),
            **kwargs,
        )
        done = 0
    else:
        path, done = resume
        model = SAC.load(path, env=env, tensorboard_log=str(folder / "tb"))
        model.load_replay_buffer(path.with_name(f"rl_model_replay_buffer_{done}_steps.pkl"))
        if verbose:
            print(f"Resuming {folder} from {path.name} ({done} steps).")
    if done >= budget:
        if verbose:
            print(f"{folder} already has {done} >= {budget} steps.")
        return folder

    callbacks = CallbackList(
        [
            LatestBufferCheckpoint(save_freq, str(folder / "checkpoints"), save_replay_buffer=True),
            ResumableEvalCallback(
                eval_env,
                n_eval_episodes=n_eval_episodes,
                eval_freq=eval_freq,
                log_path=str(folder),
                best_model_save_path=str(folder),
                deterministic=True,
            ),
        ]
    )
    started = time.time()
    model.learn(budget - done, callback=callbacks, progress_bar=progress_bar, reset_num_timesteps=resume is None)
    model.save(folder / "final_model")
    # An exact resume point at the end, too (the periodic checkpoints may lag behind).
    final = folder / "checkpoints" / f"rl_model_{model.num_timesteps}_steps"
    model.save(final)
    model.save_replay_buffer(final.with_name(f"rl_model_replay_buffer_{model.num_timesteps}_steps.pkl"))
    log = folder / "train_log.jsonl"
    with open(log, "a") as f:
        entry = {"from_steps": done, "to_steps": model.num_timesteps, "wall_s": round(time.time() - started, 1)}
        f.write(json.dumps(entry) + "\n")
    return folder


def training_facts(folder: pathlib.Path, model_file: pathlib.Path) -> dict[str, Any]:
    """What a bundle records about the run an expert came from."""
    facts: dict[str, Any] = {"run": str(folder), "model": model_file.name}
    log = folder / "train_log.jsonl"
    if log.is_file():
        entries = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
        facts["train_wall_s"] = round(sum(e["wall_s"] for e in entries), 1)
        facts["trained_steps"] = max(e["to_steps"] for e in entries)
    evals = folder / "evaluations.npz"
    if evals.is_file():
        data = np.load(evals)
        means = data["results"].mean(axis=1)
        best = int(np.argmax(means))
        facts["selected_at_steps"] = int(data["timesteps"][best])
        facts["selection_eval_return"] = float(means[best])
        facts["selection_eval_episodes"] = int(data["results"].shape[1])
    return facts
