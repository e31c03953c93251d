"""Learning curves of every method over target steps, from benchmark runs: the paper's Figure 4.

``python -m sb3_odirl.benchmark.figures benchmarks/paper_maze --metric reached_rate --out F.png``
reads every run JSON of the folders (as :mod:`sb3_odirl.benchmark.compare` writes them),
groups them by method, and draws per method the mean over seeds of ``--metric`` at each
evaluation point with the min-max range over seeds shaded. The references are levels,
dashed: the source expert executed in the target (the bundle's stats) and the ground-truth
oracle (``PPO (ground truth)``: the mean of its seeds' final evaluations). Methods that take
no target steps (BC) are drawn as levels too (their final mean, dotted).
"""

from __future__ import annotations

import argparse
import pathlib
from collections import defaultdict
from typing import Any

import numpy as np

import odirl_envs
from sb3_odirl.benchmark.table import ORACLE, load_runs


def curves(runs: list[dict[str, Any]], metric: str) -> dict[str, dict[str, np.ndarray]]:
    """Per method: ``steps`` (target steps of the evaluation points), ``mean``, ``low``, ``high`` over seeds.

    The seeds of one method must share their evaluation points (one benchmark setting);
    ``n`` is how many seeds there are.
    """
    by_label: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        by_label[run["label"]].append(run)
    out = {}
    for label, group in by_label.items():
        steps = [tuple(h["target_steps"] for h in run["history"]) for run in group]
        if len(set(steps)) != 1:
            raise ValueError(f"{label}: the seeds were evaluated at different target steps ({sorted(set(steps))}).")
        values = np.array([[h[metric] for h in run["history"]] for run in group], dtype=float)
        out[label] = {
            "steps": np.array(steps[0]),
            "mean": values.mean(axis=0),
            "low": values.min(axis=0),
            "high": values.max(axis=0),
            "n": np.array(len(group)),
        }
    return out


def draw_curves(runs: list[dict[str, Any]], metric: str, path: str | pathlib.Path, title: str | None = None) -> None:
    """The figure: one line per method with its min-max band, dashed reference levels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env_ids = {run["env_id"] for run in runs}
    if len(env_ids) != 1:
        raise ValueError(f"One figure per env: these runs come from {sorted(env_ids)}.")
    (env_id,) = env_ids
    data = curves(runs, metric)
    fig, ax = plt.subplots(figsize=(10, 4.5))
    colors = iter(plt.get_cmap("tab20").colors * 2)  # one color per method, for up to 20 methods
    for label, c in sorted(data.items()):
        color = next(colors)
        name = f"{label} ({int(c['n'])} seeds)"
        if label == ORACLE or not c["steps"].any():  # the oracle, and BC (no target steps): levels
            ax.axhline(c["mean"][-1], color=color, ls="--" if label == ORACLE else ":", lw=1.5, label=name)
            continue
        ax.plot(c["steps"], c["mean"], color=color, lw=1.8, marker="o", ms=3, label=name)
        ax.fill_between(c["steps"], c["low"], c["high"], color=color, alpha=0.15)
    expert = odirl_envs.load_stats(odirl_envs.pair_of(env_id).name)["target"]
    if metric in expert:
        ax.axhline(expert[metric], color="black", ls="--", lw=1.2, label="expert (source) in target")
    ax.set_xlabel("target steps")
    ax.set_ylabel(metric.replace("_", " "))
    ax.set_title(title or f"{env_id}: mean over seeds, min-max shaded", fontsize=10)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    save_figure(fig, path)


def save_figure(fig: Any, path: str | pathlib.Path) -> None:
    """Lay out ``fig``, write it as a PNG at ``path`` (folders made as needed) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """Command line; see the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.figures", description=__doc__)
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--metric", default="return_mean", help="a field of each evaluation, e.g. reached_rate")
    parser.add_argument("--methods", nargs="*", default=None, help="only these labels (default: all)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--title", default=None)
    args = parser.parse_args(argv)
    runs = [r for r in load_runs(args.folders) if args.methods is None or r["label"] in args.methods]
    draw_curves(runs, args.metric, args.out, args.title)
    print(args.out)


if __name__ == "__main__":
    main()
