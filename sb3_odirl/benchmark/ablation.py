"""The alpha ablation on the paper's maze (the paper's Figure 6): trajectories and target success against alpha.

``python -m sb3_odirl.benchmark.ablation benchmarks/paper_maze benchmarks/paper_maze_alpha --out F.png``
reads the runs of :data:`ALPHAS` (alpha 0 is ``AIRL``: ODIRL with ``alpha=0`` is exactly
imitation's AIRL, bit for bit, ``tests/test_odirl.py``; alpha 100 is ``ODIRL (paper)``) from
the folders, and the models those runs saved (``<models root>/<folder name>/``, where
:mod:`sb3_odirl.benchmark.compare` puts them). Top row, per alpha: every seed's
deterministic trajectory in the target (red) and in the source (purple), walls drawn.
Bottom: each seed's final ``reached_rate`` in the target against alpha, and their mean.
"""

from __future__ import annotations

import argparse
import pathlib
from typing import Any

import numpy as np

from sb3_odirl.benchmark.methods import find_run_model_dir, run_model_path
from sb3_odirl.benchmark.table import load_runs

#: alpha -> the benchmark method that ran it on the paper's maze.
ALPHAS: dict[float, str] = {
    0.0: "AIRL",
    1.0: "ODIRL (paper, alpha 1)",
    10.0: "ODIRL (paper, alpha 10)",
    100.0: "ODIRL (paper)",
}
TARGET_ID, SOURCE_ID = "OdirlPointMaze-target-v1", "OdirlPointMaze-source-v1"


def models_dir(models_root: str | pathlib.Path, folder: str | pathlib.Path) -> pathlib.Path:
    """Where :mod:`sb3_odirl.benchmark.compare` saves the models of the runs of ``folder``."""
    from sb3_odirl.benchmark.compare import models_subdir

    return pathlib.Path(models_root) / models_subdir(folder)


def trajectories(models: pathlib.Path, label: str, seed: int, n_episodes: int = 1) -> dict[str, list[np.ndarray]]:
    """The saved model's deterministic (x, y) paths in the target and in the source."""
    from sb3_odirl.benchmark.evaluation import evaluate
    from sb3_odirl.benchmark.methods import load_run_model

    model = load_run_model(models, label, seed, "the alpha ablation")
    return {
        domain: evaluate(model, env_id, n_episodes).xy
        for domain, env_id in (("target", TARGET_ID), ("source", SOURCE_ID))
    }


def collect(folders: list[str], models_root: str, seeds: list[int], n_episodes: int) -> dict[float, dict[str, Any]]:
    """Per alpha: ``reached`` (seed -> final target reached_rate) and ``paths`` (seed -> trajectories)."""
    runs = [r for r in load_runs(folders) if r["env_id"] == TARGET_ID]
    out: dict[float, dict[str, Any]] = {}
    for alpha, label in ALPHAS.items():
        reached, paths = {}, {}
        for run in runs:
            if run["label"] != label or run["seed"] not in seeds:
                continue
            reached[run["seed"]] = run["final"]["reached_rate"]
            for folder in folders:  # the run's storage folder, else the repository's (find_run_model_dir)
                found = find_run_model_dir(models_dir(models_root, folder), label, run["seed"])
                if run_model_path(found, label, run["seed"]).is_file():
                    paths[run["seed"]] = trajectories(found, label, run["seed"], n_episodes)
                    break
        out[alpha] = {"label": label, "reached": reached, "paths": paths}
    return out


def draw(data: dict[float, dict[str, Any]], out: str | pathlib.Path) -> None:
    """The figure (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_odirl.benchmark.demo import draw_paper_maze_walls
    from sb3_odirl.benchmark.figures import save_figure

    fig = plt.figure(figsize=(3.2 * len(data), 6.4))
    grid = fig.add_gridspec(2, len(data), height_ratios=[1.3, 1])
    for i, (alpha, d) in enumerate(sorted(data.items())):
        ax = fig.add_subplot(grid[0, i])
        goal = draw_paper_maze_walls(ax)
        for paths in d["paths"].values():
            for domain, color, lw in (("source", "purple", 3.0), ("target", "red", 1.2)):  # source below, wider
                for xy in paths[domain]:
                    ax.plot(xy[:, 0], xy[:, 1], color=color, lw=lw, alpha=0.5)
        ax.plot(*goal, marker="*", color="gold", ms=14, mec="black")
        ax.set_title(f"alpha = {alpha:g} ({d['label']}, {len(d['paths'])} seeds)", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    ax = fig.add_subplot(grid[1, :])
    xs = np.arange(len(data))
    for x, (_, d) in zip(xs, sorted(data.items()), strict=True):
        values = np.array(list(d["reached"].values()), dtype=float)
        if len(values):
            ax.scatter(np.full(len(values), x) + np.linspace(-0.08, 0.08, len(values)), values, color="red", s=14)
            ax.plot([x - 0.2, x + 0.2], [values.mean()] * 2, color="black", lw=2)
    ax.set_xticks(xs, [f"alpha = {a:g}\n({len(d['reached'])} seeds)" for a, d in sorted(data.items())])
    ax.set_ylabel("final reached rate in the target")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("dots: seeds; bar: mean. Red paths: target, purple: source (deterministic policy)", fontsize=9)
    fig.suptitle(f"{TARGET_ID}: ODIRL (paper) against alpha", fontsize=10)
    save_figure(fig, out)


def main(argv: list[str] | None = None) -> None:
    """Command line; see the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.ablation", description=__doc__)
    parser.add_argument("folders", nargs="+", help="benchmark folders holding the runs of every alpha")
    parser.add_argument("--models-root", default="benchmarks/models", help="where each folder's models are")
    parser.add_argument("--seeds", default="0,1,2,3,4,5,6,7,8,9")
    parser.add_argument("--episodes", type=int, default=1, help="trajectories per seed and domain")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    data = collect(args.folders, args.models_root, [int(s) for s in args.seeds.split(",")], args.episodes)
    draw(data, args.out)
    for alpha, d in sorted(data.items()):
        n_reach = sum(v >= 0.9 for v in d["reached"].values())
        print(f"alpha {alpha:g} ({d['label']}): {n_reach} of {len(d['reached'])} seeds reach the goal")
    print(args.out)


if __name__ == "__main__":
    main()
