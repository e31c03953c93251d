"""SAC experts in each pair's source domain: train (resumable), evaluate, select the best checkpoint.

``python -m sb3_odirl.experts train OdirlHalfCheetah`` trains with the
hyperparameters of ``zoo_configs/sac.yml`` (keyed by the source env id),
checkpoints the model and replay buffer every ``--save-freq`` steps, evaluates
in the source every ``--eval-freq`` steps and keeps the best model by mean
evaluation return (rl-zoo's ``best_model.zip``). Run the same command again after
an interruption and it resumes from the latest checkpoint.
"""

from __future__ import annotations

import argparse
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
from sb3_odirl import demonstrations
from sb3_odirl.zoo_config import load_hyperparams, split_run_keys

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


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m sb3_odirl.experts {train,bundle,evaluate,random} PAIR``."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.experts", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("train", help="train or resume a SAC expert in the source domain of PAIR")
    p.add_argument("pair", help=f"one of {', '.join(odirl_envs.PAIRS)}")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-n", "--n-timesteps", type=int, default=None)
    p.add_argument("--log-folder", default=str(DEFAULT_LOG_FOLDER))
    p.add_argument("--eval-freq", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--save-freq", type=int, default=20_000)
    p.add_argument("--conf-file", default=None)
    p.add_argument("-P", "--progress", action="store_true")
    b = sub.add_parser("bundle", help="write PAIR's bundled expert, demonstrations and stats from a trained run")
    b.add_argument("pair")
    b.add_argument("--seed", type=int, default=0, help="seed of the training run to take the expert from")
    b.add_argument("--log-folder", default=str(DEFAULT_LOG_FOLDER))
    b.add_argument("--model", default="best_model.zip", help="file in the run folder (best_model.zip: best evaluation)")
    b.add_argument("--episodes", type=int, default=None, help=f"demonstration episodes (default {DEMO_EPISODES})")
    b.add_argument("--rollout-seed", type=int, default=1000)
    e = sub.add_parser("evaluate", help="print the bundled experts' source and target figures")
    e.add_argument("pairs", nargs="*", help="default: every pair with a bundle")
    e.add_argument("--fresh", type=int, default=0, help="also re-run the bundled expert for this many episodes")
    r = sub.add_parser("random", help="record a uniform-random policy's returns in PAIR's stats (normalized scores' 0)")
    r.add_argument("pairs", nargs="+")
    r.add_argument("--episodes", type=int, default=10)
    r.add_argument("--seed", type=int, default=2000)
    args = parser.parse_args(argv)
    if args.command == "random":
        for name in args.pairs:
            baseline = demonstrations.add_random_baseline(odirl_envs.pair_of(name).name, args.episodes, args.seed)
            print(name, {d: round(baseline[d]["return_mean"], 1) for d in ("source", "target")})
    elif args.command == "train":
        folder = train_expert(
            args.pair,
            seed=args.seed,
            total_timesteps=args.n_timesteps,
            log_folder=args.log_folder,
            eval_freq=args.eval_freq,
            n_eval_episodes=args.eval_episodes,
            save_freq=args.save_freq,
            progress_bar=args.progress,
            config=args.conf_file,
        )
        print(folder)
    elif args.command == "bundle" and odirl_envs.pair_of(args.pair).name == SCRIPTED_PAIR:
        stats = demonstrations.bundle_scripted_maze(
            args.episodes or DEMO_EPISODES[SCRIPTED_PAIR], seed=args.rollout_seed
        )
        print(demonstrations.format_stats([stats]))
    elif args.command == "bundle":
        pair = odirl_envs.pair_of(args.pair)
        folder = run_dir(pair.name, args.seed, args.log_folder)
        model_file = folder / args.model
        if not model_file.is_file():
            parser.error(f"{model_file} does not exist; train first: python -m sb3_odirl.experts train {pair.name}")
        episodes = args.episodes or DEMO_EPISODES[pair.name]
        stats = demonstrations.bundle(
            pair.name, model_file, episodes, args.rollout_seed, expert_info=training_facts(folder, model_file)
        )
        print(demonstrations.format_stats([stats]))
    elif args.command == "evaluate":
        names = [odirl_envs.pair_of(p).name for p in args.pairs] or [
            p for p in odirl_envs.PAIRS if (odirl_envs.bundled.data_dir(p) / odirl_envs.bundled.STATS_FILE).is_file()
        ]
        if not names:
            parser.error("no pair has a bundle yet; run `python -m sb3_odirl.experts bundle PAIR`")
        print("Bundled (from stats.json):")
        print(demonstrations.format_stats([odirl_envs.load_stats(n) for n in names]))
        if args.fresh:
            fresh = []
            for n in names:
                expert, pair = odirl_envs.load_expert(n), odirl_envs.PAIRS[n]
                source = demonstrations.run_expert(expert, pair.source_id, args.fresh, seed=0)
                target = demonstrations.run_expert(expert, pair.target_id, args.fresh, seed=0)
                fresh.append({"pair": n, "source": source.stats(), "target": target.stats()})
            print(f"\nFresh evaluation ({args.fresh} episodes each, rollout seed 0):")
            print(demonstrations.format_stats(fresh))


if __name__ == "__main__":
    main()
