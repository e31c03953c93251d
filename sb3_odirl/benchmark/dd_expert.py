"""DD on the expert's transitions against the truth, for saved ODIRL models of any pair.

``python -m sb3_odirl.benchmark.dd_expert benchmarks/models/maze_report/ODIRL_*.zip --out F``
loads each model, evaluates its DD estimator on every bundled expert transition and
compares it with the target's replay of that transition (:func:`sb3_odirl.benchmark.diagnostics.dd_on_infeasible`):
on the mazes the truth is exact (DD is 0 where the replay gives s' back and -inf where
not: the AUC); on every pair the rank correlation with ``-|s' - s'_T|``. Writes one JSON
with a row per model and provenance.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
from typing import Any

from sb3_odirl.benchmark.diagnostics import dd_on_infeasible, expert_transitions
from sb3_odirl.benchmark.provenance import provenance


def expert_dd_report(path: str | pathlib.Path) -> dict[str, Any]:
    """One saved ODIRL model: DD on its expert transitions, split by feasibility in the target."""
    from sb3_odirl import ODIRL

    model = ODIRL.load(path)
    obs, acts, next_obs = expert_transitions(model.demonstrations)
    dd = model.dynamics.dd(obs, acts, next_obs)
    return {
        "model": str(path),
        "correction": model.trainer.correction,
        "dd_estimator": model.trainer.dd_estimator,
        "replay_steps": model.replay_steps,
        "alpha": model.trainer.alpha,
        "classifier_updates": model.dynamics.n_updates,
        "transitions": len(obs),
        "dd_expert_mean": float(dd.mean()),
        "dd_expert_std": float(dd.std()),
        **dd_on_infeasible(obs, acts, next_obs, dd, target_id=model.pair.target_id),
    }


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m sb3_odirl.benchmark.dd_expert MODEL.zip ... --out F``."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.dd_expert", description=__doc__)
    parser.add_argument("models", nargs="+")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    started = time.time()
    rows = []
    for path in args.models:
        row = expert_dd_report(path)
        nan = float("nan")
        bad, good = row.get("dd_infeasible_mean", nan), row.get("dd_feasible_mean", nan)
        print(
            f"{pathlib.Path(path).name}: infeasible {row['infeasible_share']:.3f}, DD mean on infeasible "
            f"{bad:+.2f} vs feasible {good:+.2f}, AUC {row.get('dd_infeasible_auc', nan):.3f}, "
            f"Spearman with -|s' - s'_T| {row['dd_miss_spearman']:.3f}",
            flush=True,
        )
        rows.append(row)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"models": rows, "provenance": provenance(started)}, indent=1) + "\n")


if __name__ == "__main__":
    main()
