"""Is the learned reward right, whatever its generator did? Scripted routes ranked by it in the target.

On the paper's maze the generator's outcome cannot tell a good reward from the true one: PPO on
the true reward parks above the wall too. This measures the reward alone. Three deterministic
scripted routes (:class:`odirl_envs.paper_maze.RouteController`) run in the target:

- ``detour``: round the target's longer wall (x = 0.55), reaches the goal (true return about -16);
- ``source route``: the source expert's way (x = 0.3), blocked by the longer wall, ends pressed
  against it;
- ``park above goal``: straight down (x = 0), blocked by the wall right above the goal, where
  AIRL's and ODIRL's generators end (true return about -107);
- ``round the wall, to the bottom-right corner``: the detour, then to the corner right of the
  goal, where some generators end (true return about -190).

Each trained model's learned reward (``model.reward(..., shaped=False)``: g(s) for the AIRL
family) is summed along each route, discounted with the generator's gamma; a reward that is right
for the target ranks the detour first, as the true reward does. ``python -m
sb3_odirl.benchmark.reward_ranking benchmarks/paper_maze --out benchmarks/paper_maze/reward_ranking.json``
reads the saved models of the folder's runs (``--models-root``, where the runner saves them).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_odirl.benchmark.table import load_runs

TARGET_ID = "OdirlPointMaze-target-v1"
#: Where some generators end after going round the wall (the arena's corner right of the goal).
BOTTOM_RIGHT = (0.65, -0.05)
#: The methods whose reward is ranked (the AIRL family: a state-only g(s)).
LABELS = (
    "AIRL (target demonstrations)",
    "AIRL",
    "ODIRL (paper)",
    "ODIRL (consistent)",
    "ODIRL (expert_neg)",
    "DYNAIL",
    "ODIRL (paper, alpha 1)",
    "ODIRL (paper, alpha 10)",
)


def routes(env_id: str = TARGET_ID, seed: int = 10_000) -> dict[str, dict[str, Any]]:
    """The three scripted routes' transitions in ``env_id`` (deterministic), with their true returns."""
    from odirl_envs.paper_maze import DETOUR_ROUTE_X, GOAL, SOURCE_ROUTE_X, RouteController

    out = {}
    plans = (
        ("detour", DETOUR_ROUTE_X, GOAL),
        ("source route", SOURCE_ROUTE_X, GOAL),
        ("park above goal", 0.0, GOAL),
        ("round the wall, to the bottom-right corner", DETOUR_ROUTE_X, BOTTOM_RIGHT),
    )
    for name, x, goal in plans:
        env, controller = gym.make(env_id), RouteController(x, goal=goal)
        obs, _ = env.reset(seed=seed)
        path, acts, ret, done = [obs], [], 0.0, False
        while not done:
            action = controller(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            path.append(obs)
            acts.append(action)
            ret += float(reward)
            done = terminated or truncated
        env.close()
        path_arr = np.asarray(path)
        out[name] = {"obs": path_arr[:-1], "acts": np.asarray(acts), "next_obs": path_arr[1:], "true_return": ret}
    return out


def learned_returns(model: Any, routes_: dict[str, dict[str, Any]], gamma: float) -> dict[str, float]:
    """Discounted sum of the model's unshaped learned reward along each route."""
    discounts = None
    out = {}
    for name, r in routes_.items():
        rewards = model.reward(r["obs"], r["acts"], r["next_obs"], shaped=False)
        discounts = (
            gamma ** np.arange(len(rewards)) if discounts is None or len(discounts) != len(rewards) else discounts
        )
        out[name] = float(np.sum(discounts * rewards))
    return out


def rank(folders: list[str], models_root: str, labels: tuple[str, ...] = LABELS) -> dict[str, Any]:
    """Per method and seed: the learned returns of the routes, and whether the detour comes first."""
    from sb3_odirl.benchmark.ablation import models_dir
    from sb3_odirl.benchmark.methods import METHODS, load_run_model, run_model_path

    routes_ = routes()
    results: dict[str, Any] = {
        "true_returns": {n: r["true_return"] for n, r in routes_.items()},
        "methods": {},
    }
    retrained_of = {kw["reward_of"]: label for label, (algo, kw) in METHODS.items() if algo == "retrain"}
    runs = [r for r in load_runs(folders) if r["env_id"] == TARGET_ID]
    oracle = {str(r["seed"]): r["final"]["reached_rate"] for r in runs if r["label"] == "PPO (ground truth)"}
    if oracle:
        results["oracle"] = f"{sum(v >= 0.9 for v in oracle.values())} of {len(oracle)} (PPO on it)"
    for run in runs:  # a fresh PPO trained on the frozen reward alone (the "(reward re-trained)" methods)
        of = next((m for m, label in retrained_of.items() if label == run["label"]), None)
        if of is not None:
            retrained = results.setdefault("retrained", {}).setdefault(of, {})
            retrained[str(run["seed"])] = run["final"]["reached_rate"]
    for run in runs:
        if run["label"] not in labels:
            continue
        for folder in folders:
            models = models_dir(models_root, folder)
            if run_model_path(models, run["label"], run["seed"]).is_file():
                model = load_run_model(models, run["label"], run["seed"], "the reward ranking")
                learned = learned_returns(model, routes_, model.generator.gamma)
                best = max(learned, key=learned.get)
                per_method = results["methods"].setdefault(run["label"], {})
                per_method[str(run["seed"])] = {
                    "learned": learned,
                    "first": best,
                    "reached": run["final"]["reached_rate"],
                }
                break
    return results


ROUND, PARK = "round the wall, to the bottom-right corner", "park above goal"


def table(results: dict[str, Any]) -> str:
    """The ranking as a markdown table, one row per method.

    Per method: on how many seeds the reward ranks the detour first, and going round the wall
    (even to the wrong corner) above parking above the goal; the routes' mean learned returns.
    """
    names = list(results["true_returns"])
    true = results["true_returns"]
    retrained = results.get("retrained", {})

    def reaching(seeds: dict[str, float] | None) -> str:
        return "-" if not seeds else f"{sum(v >= 0.9 for v in seeds.values())} of {len(seeds)}"

    oracle = results.get("oracle", "see PPO (ground truth)")
    lines = [
        "| reward of | seeds | detour ranked first | round the wall above parking | fresh PPO on it reaches the goal | "
        + " | ".join(f"learned return: {n}" for n in names)
        + " |",
        "|---|---|---|---|---|" + "---|" * len(names),
        f"| the true reward | - | yes | {'yes' if true[ROUND] > true[PARK] else 'no'} | {oracle} | "
        + " | ".join(f"{true[n]:.1f}" for n in names)
        + " |",
    ]
    for label in LABELS:
        seeds = results["methods"].get(label)
        if not seeds:
            continue
        first = sum(s["first"] == "detour" for s in seeds.values())
        round_first = sum(s["learned"][ROUND] > s["learned"][PARK] for s in seeds.values())
        means = [np.mean([s["learned"][n] for s in seeds.values()]) for n in names]
        n = len(seeds)
        lines.append(
            f"| {label} | {n} | {first} of {n} | {round_first} of {n} | {reaching(retrained.get(label))} | "
            + " | ".join(f"{m:.1f}" for m in means)
            + " |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line; see the module docstring."""
    from sb3_odirl.benchmark.provenance import provenance

    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.reward_ranking", description=__doc__)
    parser.add_argument("folders", nargs="+")
    parser.add_argument("--models-root", default="benchmarks/models")
    parser.add_argument("--out", default=None, help="write the results (with provenance) to this JSON")
    args = parser.parse_args(argv)
    started = time.time()
    results = rank(args.folders, args.models_root)
    print(table(results))
    if args.out:
        results["provenance"] = provenance(started)
        pathlib.Path(args.out).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
