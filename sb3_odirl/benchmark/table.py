"""Results tables from benchmark runs, so that no table is typed by hand.

``python -m sb3_odirl.benchmark.table benchmarks/paper_maze_references [more folders]`` reads
every run JSON (``<label>_seed<N>.json``, as :mod:`sb3_odirl.benchmark.compare` writes
them) in the folders and prints one markdown row per (env, method): the seeds, how many
reached the goal at the final evaluation in at least ``--reached`` of the episodes, and per
seed the final ``reached_rate`` / ``success_rate`` / return, plus the reached rate at every
evaluation point. Partial folders (runs still missing) print what is there.
"""

from __future__ import annotations

import argparse
import json
import pathlib
from collections import defaultdict
from typing import Any


def load_runs(folders: list[str]) -> list[dict[str, Any]]:
    """Every run JSON in ``folders`` (``summary.json`` skipped: it repeats them)."""
    runs = []
    for folder in folders:
        for path in sorted(pathlib.Path(folder).glob("*_seed*.json")):
            runs.append({**json.loads(path.read_text()), "folder": pathlib.Path(folder).name})
    return runs


def rows(runs: list[dict[str, Any]], reached: float = 0.9) -> list[str]:
    """Markdown rows, one per (env id, label), seeds in order."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        groups[(run.get("folder", ""), run["env_id"], run["label"])].append(run)
    out = [
        "| results | env | method | seeds | final reached ≥ "
        f"{reached:g} | per seed: reached / final-step success / return at the end | reached at each evaluation |",
        "|---|---|---|---|---|---|---|",
    ]
    for (folder, env_id, label), group in groups.items():
        group.sort(key=lambda r: r["seed"])
        finals = [r["final"] for r in group]
        if "reached_rate" in finals[0]:
            n_ok = sum(f["reached_rate"] >= reached for f in finals)
            per_seed = "; ".join(
                f"{r['seed']}: {f['reached_rate']:.2f} / {f['success_rate']:.2f} / {f['return_mean']:.1f}"
                for r, f in zip(group, finals, strict=True)
            )
            curves = "; ".join(
                f"{r['seed']}: " + " ".join(f"{h['reached_rate']:.1f}" for h in r["history"]) for r in group
            )
        else:
            n_ok = "n/a"
            per_seed = "; ".join(f"{r['seed']}: {f['return_mean']:.1f}" for r, f in zip(group, finals, strict=True))
            curves = "; ".join(
                f"{r['seed']}: " + " ".join(f"{h['return_mean']:.0f}" for h in r["history"]) for r in group
            )
        seeds = ",".join(str(r["seed"]) for r in group)
        ok = f"{n_ok} of {len(group)}" if n_ok != "n/a" else n_ok
        out.append(f"| {folder} | {env_id} | {label} | {seeds} | {ok} | {per_seed} | {curves} |")
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line; see the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.table", description=__doc__)
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--reached", type=float, default=0.9, help="a seed counts when its final reached_rate >= this")
    args = parser.parse_args(argv)
    print("\n".join(rows(load_runs(args.folders), args.reached)))


if __name__ == "__main__":
    main()
