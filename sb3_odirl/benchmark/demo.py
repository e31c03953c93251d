"""``make demo``: AIRL and ODIRL side by side on OdirlPointMaze, the paper's Figure 3.

Trains plain AIRL and ODIRL in the paper's form (``--methods`` adds any benchmark method)
from the bundled demonstrations, with the same seed and target budget (their
settings: ``zoo_configs/airl.yml`` and ``zoo_configs/odirl.yml``), evaluates each in
the target at several points of training, prints a table beside the expert executed
in the target, and draws the learned state-only reward g(s) of each method over the
maze with its policy's target trajectories.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import pathlib
import time
from typing import Any

import odirl_envs
from sb3_odirl.benchmark.methods import DEMO_METHODS, ENV_ID, HARD_MAZE_ID, METHODS, train_and_evaluate
from sb3_odirl.benchmark.provenance import provenance


def draw_paper_maze_walls(ax: Any) -> tuple[float, float]:
    """The paper's maze on ``ax``: borders and the source's wall grey, the target's extension red; the goal."""
    from odirl_envs import paper_maze as pm

    lo, hi = pm.ARENA_LOW, pm.ARENA_HIGH
    ax.plot([lo, hi, hi, lo, lo], [lo, lo, hi, hi, lo], color="dimgray", lw=3)
    ax.plot([lo, pm.WALL_END_X["source"]], [pm.WALL_Y, pm.WALL_Y], color="dimgray", lw=4)
    ax.plot([pm.WALL_END_X["source"], pm.WALL_END_X["target"]], [pm.WALL_Y, pm.WALL_Y], color="red", lw=4, alpha=0.7)
    ax.set_xlim(lo - 0.03, hi + 0.03)
    ax.set_ylim(lo - 0.03, hi + 0.03)
    return pm.GOAL


def draw_hard_maze_walls(ax: Any) -> tuple[float, float]:
    """The hard-exploration maze's cells on ``ax``: walls grey, the target-only gap red; the goal."""
    from matplotlib.patches import Rectangle

    from odirl_envs.point_maze import SOURCE_MAP, TARGET_MAP

    rows, cols = len(TARGET_MAP), len(TARGET_MAP[0])
    ax.set_xlim(-cols / 2, cols / 2)
    ax.set_ylim(-rows / 2, rows / 2)
    for i in range(rows):
        for j in range(cols):
            if TARGET_MAP[i][j] == 1:
                extra = SOURCE_MAP[i][j] != 1  # wall only in the target: the closed gap
                ax.add_patch(
                    Rectangle(
                        (j - cols / 2, rows / 2 - i - 1),
                        1,
                        1,
                        facecolor="red" if extra else "dimgray",
                        alpha=0.45 if extra else 0.85,
                        edgecolor="none",
                    )
                )
    return (-1.5, -1.0)


def draw(results: list[dict[str, Any]], path: pathlib.Path) -> None:
    """One panel per method: g(s) heatmap, the walls (red: only in the target), the target trajectories."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_odirl.benchmark.figures import save_figure

    env_id = results[0]["env_id"]
    paper = odirl_envs.pair_of(env_id).name == "OdirlPointMaze"
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), squeeze=False)
    for ax, res in zip(axes[0], results, strict=True):
        grid = res["reward_grid"]  # None for the PPO oracle and BC: they learn no reward
        if grid is not None:
            extent = (grid["x"][0], grid["x"][-1], grid["y"][0], grid["y"][-1])
            im = ax.imshow(grid["g"], origin="lower", extent=extent, cmap="viridis")
            fig.colorbar(im, ax=ax, fraction=0.046, label="g(s)")
        goal = draw_paper_maze_walls(ax) if paper else draw_hard_maze_walls(ax)
        for xy in res["xy"]:
            ax.plot(xy[:, 0], xy[:, 1], color="white", lw=0.8, alpha=0.7)
            ax.plot(*xy[-1], "o", color="orange", ms=3)
        ax.plot(*goal, "*", color="lime", ms=12)
        f = res["final"]
        ax.set_title(f"{res['label']}\nreached {f['reached_rate']:.2f}, return {f['return_mean']:.0f}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"{env_id}: learned g(s) (red: wall only in the target), target trajectories")
    save_figure(fig, path)


def saved_result(models: str | os.PathLike, run: dict[str, Any], n_episodes: int = 20) -> dict[str, Any] | None:
    """:func:`draw`'s panel for a finished benchmark run, or None when its saved model is not there.

    The final evaluation comes from the run's JSON, g(s) and the target trajectories from the model.
    """
    from sb3_odirl.benchmark.diagnostics import reward_grid
    from sb3_odirl.benchmark.evaluation import evaluate
    from sb3_odirl.benchmark.methods import load_run_model, run_model_path

    if not run_model_path(models, run["label"], run["seed"]).is_file():
        return None
    model = load_run_model(models, run["label"], run["seed"], "the reward maps")
    xy = evaluate(model, run["env_id"], n_episodes).xy
    return {**run, "xy": xy, "reward_grid": reward_grid(model)}


def table(results: list[dict[str, Any]], expert: dict[str, Any]) -> str:
    """The comparison table, with the expert executed in the target."""
    lines = [
        "| method | seed | reached goal (any step) | success (final step) | ground-truth return | source steps | at target steps |",  # noqa: E501
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        f = r["final"]
        lines.append(
            f"| {r['label']} | {r['seed']} | {f['reached_rate']:.2f} | {f['success_rate']:.2f} | "
            f"{f['return_mean']:.1f} ± {f['return_std']:.1f} | {r['source_steps']} | {f['target_steps']} |"
        )
    lines.append(
        f"| expert (source-trained) in target | - | {expert['reached_rate']:.2f} | "
        f"{expert['success_rate']:.2f} | {expert['return_mean']:.1f} ± {expert['return_std']:.1f} | - | - |"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m sb3_odirl.benchmark.demo [--seed S] [--n-timesteps N]``."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.demo", description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-n", "--n-timesteps", type=int, default=None, help="target steps per method (default: YAML)")
    parser.add_argument("--methods", nargs="*", default=list(DEMO_METHODS), choices=list(METHODS))
    parser.add_argument("--evals", type=int, default=4, help="evaluations during training")
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes")
    parser.add_argument("--out", default="runs/demo")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    parser.add_argument("--env", default=ENV_ID, help=f"the maze's target (default the paper's; or {HARD_MAZE_ID})")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.time()
    jobs = [
        (label, args.seed, args.n_timesteps, args.evals, args.episodes, str(out), None, False, args.env)
        for label in args.methods
    ]
    with mp.get_context("spawn").Pool(args.workers) as pool:
        results = pool.starmap(train_and_evaluate, jobs)
        pool.close()  # let the workers exit before the with-block's terminate(), which could leak
        pool.join()  # their semaphores (a resource_tracker warning after the table)
    expert = odirl_envs.load_stats(args.env)["target"]
    print(table(results, expert))
    for r in results:
        if r["dd"]:
            d = r["dd"]
            gap = (
                f", in the closed gap {d['dd_gap_mean']:+.2f} ({d['gap_transitions']} transitions)"
                if "dd_gap_mean" in d
                else ""
            )
            print(
                f"{r['label']}: DD on expert data {d['dd_expert_mean']:+.2f} ± {d['dd_expert_std']:.2f} nats{gap}; "
                f"expert (s, a) with classifier support: {d['expert_support'] or 0:.3f}; on the "
                f"{d['infeasible_share']:.1%} the target forbids (true DD -inf) {d.get('dd_infeasible_mean', 0):+.2f}, "
                f"elsewhere (true 0) {d.get('dd_feasible_mean', 0):+.2f}, AUC {d.get('dd_infeasible_auc', 0.5):.2f}"
            )
    print("\nDuring training (reached goal at any step / return):")
    for r in results:
        print(
            f"  {r['label']:<20}",
            "  ".join(f"{h['target_steps']}: {h['reached_rate']:.2f}/{h['return_mean']:.0f}" for h in r["history"]),
        )
    figure = out / f"reward_maps_seed{args.seed}.png"
    draw(results, figure)
    summary = {
        "provenance": provenance(started),
        "seed": args.seed,
        "wall_s": round(time.time() - started, 1),
        "figure": str(figure),
        "results": [{k: v for k, v in r.items() if k not in ("xy", "reward_grid")} for r in results],
    }
    (out / f"results_seed{args.seed}.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"\nFigure: {figure}   ({summary['wall_s']:.0f} s in all)")


if __name__ == "__main__":
    main()
