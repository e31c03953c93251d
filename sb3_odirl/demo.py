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

import numpy as np

import odirl_envs
from sb3_odirl.demos import provenance

#: The demo's (and the benchmarks' default) target: the paper's own maze.
ENV_ID = "OdirlPointMaze-target-v1"
#: The gymnasium-robotics maze of the earlier results (its gap-cell and exact-DD diagnostics).
HARD_MAZE_ID = "OdirlPointMazeHardExploration-target-v0"
#: The methods of the demo: (label, algo, overrides of the algo's YAML entry).
METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "AIRL": ("airl", {}),
    "GAIL": ("gail", {}),
    "ODIRL (paper)": ("odirl", {}),
    "ODIRL (consistent)": ("odirl", {"correction": "consistent", "alpha": None}),  # alpha: the variant's default
    "ODIRL (expert_neg)": ("odirl", {"correction": "expert_neg", "alpha": None}),
    # The paper's form with the other DD estimators (not the paper's: issue #13, docs/dd-estimators.md).
    "ODIRL (paper, replay DD)": ("odirl", {"dd_estimator": "replay"}),
    "ODIRL (paper, classifiers+support DD)": ("odirl", {"dd_estimator": "classifiers+support"}),
    "ODIRL (expert_neg, replay DD)": ("odirl", {"correction": "expert_neg", "alpha": None, "dd_estimator": "replay"}),
    "ODIRL (consistent, replay DD)": ("odirl", {"correction": "consistent", "alpha": None, "dd_estimator": "replay"}),
    # The alpha ablation (the paper's Fig. 6; alpha 0 is AIRL, 100 is "ODIRL (paper)"): sb3_odirl/benchmark/ablation.py.
    "ODIRL (paper, alpha 1)": ("odirl", {"alpha": 1.0}),
    "ODIRL (paper, alpha 10)": ("odirl", {"alpha": 10.0}),
    # The closest published peer (sb3_odirl/dynail.py): eta * clip(DD) on every logit, no source rollouts.
    "DYNAIL": ("dynail", {}),
    # The oracle: PPO with the same settings on the target's ground-truth reward. How far the
    # generator gets in this budget when the reward is the task's own (no demonstrations).
    "PPO (ground truth)": ("ppo", {}),
    # The upper reference for any learned reward in a target: AIRL on a *target* expert's
    # demonstrations (no shift between demonstrations and training; OdirlPointMaze only).
    "AIRL (target demonstrations)": ("airl", {"demonstrations": "target"}),
    # Behaviour cloning of the generator's policy (no env steps; its budget counts demonstration samples).
    "BC": ("bc", {}),
    "BC (target demonstrations)": ("bc", {"demonstrations": "target"}),
    # The paper's "AIRL on source": AIRL in the source with ODIRL's source steps, its g(s) moved to a
    # fresh PPO in the target; "(Nx)" with the pair's r times the updates per source transition.
    "AIRL on source": ("airl_on_source", {}),
    "AIRL on source (Nx)": ("airl_on_source", {"update_multiplier": "r"}),
    # Reward re-training, the test of a learned reward rather than of its generator: a fresh PPO
    # (the oracle's settings) in the target on the frozen g(s) of that method's run of the same
    # seed in the same benchmark folder (learned_reward_env); compare with "PPO (ground truth)".
    "AIRL (reward re-trained)": ("retrain", {"reward_of": "AIRL"}),
    "ODIRL (paper, reward re-trained)": ("retrain", {"reward_of": "ODIRL (paper)"}),
    "DYNAIL (reward re-trained)": ("retrain", {"reward_of": "DYNAIL"}),
}
#: What ``make demo`` runs: the baseline and the paper's form, one per core (``--methods`` adds others).
DEMO_METHODS = ("AIRL", "ODIRL (paper)")


def train_and_evaluate(
    label: str,
    seed: int,
    n_timesteps: int | None,
    n_evals: int,
    n_episodes: int,
    out_dir: str,
    overrides: dict[str, Any] | None = None,
    exact_dd: bool = False,
    env_id: str = ENV_ID,
    checkpoint_dir: str | None = None,
) -> dict[str, Any]:
    """Train one method in ``env_id`` (a target); evaluate it there ``n_evals`` times during training.

    Runs in a worker. On the maze it also records the learned g(s) over the maze and
    the DD diagnostics; with ``exact_dd`` (a diagnostic, not a method: it needs both
    domains' simulators), ODIRL's estimated DD is replaced by :class:`ExactMazeDD`.

    With ``checkpoint_dir``, the run is checkpointed there at every evaluation point
    (:func:`checkpoint_for`) and, if a checkpoint of the same run and settings is there,
    resumed from it: the evaluations made before are kept as they were, and ``resumed``
    lists the target steps (and demonstration samples for BC) each resume started from.
    """
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_odirl import AIRL, BC, DYNAIL, GAIL, ODIRL
    from sb3_odirl.evaluation import evaluate
    from sb3_odirl.reward_env import learned_reward_env
    from sb3_odirl.transfer import AIRLOnSource
    from sb3_odirl.zoo_config import model_kwargs

    th.set_num_threads(1)
    algo, method_overrides = METHODS[label]
    pair_name = odirl_envs.pair_of(env_id).name
    maze = pair_name in ("OdirlPointMaze", "OdirlPointMazeHardExploration")
    if exact_dd and env_id != HARD_MAZE_ID:
        raise ValueError(f"exact_dd replays transitions in {HARD_MAZE_ID} only, not in {env_id}.")
    budget, policy, kwargs = model_kwargs("ppo" if algo in ("airl_on_source", "retrain") else algo, env_id)
    kwargs.update({k: v for k, v in method_overrides.items()})
    kwargs.update(overrides or {})
    if kwargs.get("alpha", 0) is None:
        kwargs.pop("alpha")
    budget = n_timesteps or budget
    settings = {"algo": algo, "kwargs": json.loads(json.dumps(kwargs, sort_keys=True, default=repr)), "budget": budget}
    if kwargs.get("demonstrations") in ("source", "target"):  # which of the pair's bundled sets
        kwargs["demonstrations"] = odirl_envs.load_demonstrations(env_id, kwargs["demonstrations"])
    started = time.time()
    if algo == "ppo":
        env = make_vec_env(env_id, n_envs=kwargs.pop("n_envs", 1), seed=seed)
        model: Any = PPO(policy, env, seed=seed, **kwargs)
        per_round = model.n_steps * env.num_envs
    elif algo == "bc":
        model = BC(policy, env_id, seed=seed, **kwargs)
        per_round = model.batch_size
    elif algo == "retrain":
        reward_of = kwargs.pop("reward_of")
        learned = load_run_model(out_dir, reward_of, seed, label)
        env = learned_reward_env(learned, env_id, n_envs=kwargs.pop("n_envs", 1), seed=seed)
        model = PPO(policy, env, seed=seed, **kwargs)
        per_round = model.n_steps * env.num_envs
    elif algo == "airl_on_source":  # the target generator is the PPO oracle's; the source AIRL is airl.yml's
        pair = odirl_envs.pair_of(env_id)
        multiplier = kwargs.pop("update_multiplier", 1)
        ppo_kwargs = kwargs
        per_round = ppo_kwargs["n_steps"] * ppo_kwargs.get("n_envs", 1)
        source_steps = (budget // per_round * per_round) // pair.source_ratio  # what ODIRL takes for this budget
        model = AIRLOnSource(
            policy,
            env_id,
            source_steps=int(source_steps),
            update_multiplier=pair.source_ratio if multiplier == "r" else int(multiplier),
            airl_kwargs=model_kwargs("airl", pair.source_id)[2],
            ppo_kwargs=ppo_kwargs,
            seed=seed,
        )
    else:
        model = {"airl": AIRL, "gail": GAIL, "odirl": ODIRL, "dynail": DYNAIL}[algo](
            policy, env_id, seed=seed, **kwargs
        )
        per_round = model.trainer.gen_train_timesteps
    rounds = budget // per_round
    points = sorted({max(1, round(rounds * (i + 1) / n_evals)) for i in range(n_evals)})
    history: list[dict[str, Any]] = []
    done, train_s_before, resumed = 0, 0.0, []
    ckpt = None
    if checkpoint_dir is not None:
        settings.update(points=points, n_episodes=n_episodes, exact_dd=exact_dd)
        ckpt = checkpoint_for(checkpoint_dir, label, seed, env_id, settings)
        progress = ckpt.load()
        if progress is not None:
            model = ckpt.restore(model, progress)
            history, done, train_s_before = progress["history"], progress["points_done"], progress["train_s"]
            step = {"demonstration_samples": model.samples_seen} if algo == "bc" else {}
            resumed = [*progress["resumed"], {"from_target_steps": model.num_timesteps, **step}]
    if exact_dd and isinstance(model, ODIRL):
        model.dynamics.dd = ExactMazeDD()  # type: ignore[method-assign]
    result = None
    for point in points:
        if point <= done:  # evaluated before the run was interrupted
            continue
        # SB3's PPO restarts its step counter on each learn() unless told not to; our facades continue.
        model.learn(
            (point - done) * per_round, **({"reset_num_timesteps": False} if algo in ("ppo", "retrain") else {})
        )
        done = point
        result = evaluate(model, env_id, n_episodes)
        step = {"demonstration_samples": model.samples_seen} if algo == "bc" else {}
        history.append({"target_steps": model.num_timesteps, **step, **result.summary()})
        if ckpt is not None:
            progress = {"history": history, "points_done": done, "resumed": resumed}
            ckpt.save(model, {**progress, "train_s": train_s_before + time.time() - started})
    if result is None:  # every point was done before the interruption: the trajectories of the last one
        result = evaluate(model, env_id, n_episodes)
    train_s = train_s_before + time.time() - started
    diagnostics = dd_diagnostics(model) if isinstance(model, ODIRL) else {}
    model.save(run_model_path(out_dir, label, seed))
    return {
        "label": label,
        "env_id": env_id,
        "seed": seed,
        "history": history,
        "final": history[-1],
        "xy": result.xy,
        "reward_grid": reward_grid(model)
        if maze and algo in ("airl", "odirl", "dynail", "airl_on_source")
        else None,  # g(s)
        "source_steps": getattr(model, "source_steps", 0),
        "replay_steps": getattr(model, "replay_steps", 0),  # target simulator steps of DD replays, not rollouts
        "wall_s": round(train_s, 1),
        "dd": diagnostics,
        "resumed": resumed,
    }


def run_model_path(models_dir: str | os.PathLike, label: str, seed: int) -> pathlib.Path:
    """Where :func:`train_and_evaluate` saves the model of one run."""
    tag = label.replace(" ", "_").replace("(", "").replace(")", "")
    return pathlib.Path(models_dir) / f"{tag}_seed{seed}.zip"


def load_run_model(models_dir: str | os.PathLike, label: str, seed: int, needed_by: str) -> Any:
    """The saved model of the run ``label`` / ``seed`` in ``models_dir``, loaded with its method's class."""
    from sb3_odirl import AIRL, DYNAIL, GAIL, ODIRL

    path = run_model_path(models_dir, label, seed)
    if not path.is_file():
        raise FileNotFoundError(
            f"{needed_by!r} re-trains the reward of the run {label!r} seed {seed}, but its model {path} is missing: "
            f"run {label!r} seed {seed} in the same benchmark folder first."
        )
    return {"airl": AIRL, "gail": GAIL, "odirl": ODIRL, "dynail": DYNAIL}[METHODS[label][0]].load(path)


def checkpoint_for(
    checkpoint_dir: str | os.PathLike, label: str, seed: int, env_id: str, settings: dict[str, Any]
) -> Any:
    """The :class:`~sb3_odirl.benchmark.checkpoint.RunCheckpoint` of one run (method, seed, env)."""
    from sb3_odirl.benchmark.checkpoint import RunCheckpoint

    name = f"{env_id}_{label}_seed{seed}".replace(" ", "_").replace("(", "").replace(")", "")
    return RunCheckpoint(pathlib.Path(checkpoint_dir) / name, settings)


#: The source's gap cell (row, col), closed in the target: expert transitions there are infeasible in the target.
GAP_CELL = (2, 2)


def expert_transitions(trajectories: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(obs, acts, next_obs)`` of every transition of the demonstrations (imitation's flattening)."""
    from imitation.data import rollout

    transitions = rollout.flatten_trajectories(list(trajectories))
    return transitions.obs, transitions.acts, transitions.next_obs


def dd_diagnostics(model: Any) -> dict[str, Any]:
    """DD on all expert transitions against their target replays (:func:`dd_on_infeasible`), and the support.

    On the hard-exploration maze also DD on the transitions that start in its closed gap cell.
    """
    if model.trainer.uses_classifiers and model.dynamics.n_updates == 0:
        return {"untrained": True}  # a run too short for a classifier update: no DD to score
    obs, acts, next_obs = expert_transitions(model.demonstrations)
    dd = model.dynamics.dd(obs, acts, next_obs)
    out = {
        "dd_expert_mean": float(dd.mean()),
        "dd_expert_std": float(dd.std()),
        "expert_support": model.trainer.expert_support()
        if model.dynamics.n_source and model.dynamics.n_target
        else None,
        **dd_on_infeasible(obs, acts, next_obs, dd, target_id=model.pair.target_id),
    }
    if model.pair.name == "OdirlPointMazeHardExploration":
        maze = model.env.envs[0].unwrapped.maze
        centre = maze.cell_rowcol_to_xy(np.array(GAP_CELL))
        in_gap = np.all(np.abs(obs[:, :2] - centre) <= 0.5, axis=1)
        out["dd_gap_mean"] = float(dd[in_gap].mean()) if in_gap.any() else float("nan")
        out["gap_transitions"] = int(in_gap.sum())
    return out


class ExactMazeDD:
    """The exact DD of OdirlPointMaze transitions, clipped to ``[-clip, clip]``, from replays in both mazes.

    The mazes are deterministic, so DD is 0 where both make the transition, ``-inf``
    (here ``-clip``) where only the source does, and ``+inf`` (``+clip``) where only the
    target does. Called as ``DynamicsDifference.dd`` is.

    :param clip: the value that stands for an infinite DD.
    :param tol: largest replay error that still counts as the same next state.
    """

    def __init__(self, clip: float = 10.0, tol: float = 1e-6) -> None:
        import gymnasium as gym

        self.clip, self.tol = clip, tol
        self.envs = {domain: gym.make(f"OdirlPointMazeHardExploration-{domain}-v0") for domain in ("source", "target")}
        for env in self.envs.values():
            env.reset(seed=0)

    def __call__(self, obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        """DD in nats for N transitions, shape (N,)."""
        from odirl_envs.point_maze import infeasible_transitions

        miss = {domain: infeasible_transitions(env, obs, acts, next_obs, self.tol) for domain, env in self.envs.items()}
        only_source = miss["target"] & ~miss["source"]
        only_target = miss["source"] & ~miss["target"]
        return np.where(only_source, -self.clip, np.where(only_target, self.clip, 0.0))


def dd_on_infeasible(
    obs: np.ndarray,
    acts: np.ndarray,
    next_obs: np.ndarray,
    dd: np.ndarray,
    tol: float = 1e-6,
    target_id: str = HARD_MAZE_ID,
) -> dict[str, float]:
    """DD against the truth on expert transitions, from their replays in a fresh env ``target_id``.

    Each transition's ``(s, a)`` is replayed in the target (:func:`odirl_envs.replay_transitions`;
    its dynamics are deterministic), and the transition is infeasible there when the replay
    misses the recorded s' by more than ``tol`` (true DD -inf, elsewhere 0).
    ``dd_infeasible_auc`` is the probability that a random infeasible transition gets a lower
    DD than a random feasible one: 1 for an estimator that ranks them right, 0.5 for a blind
    one (only where both kinds occur). ``dd_miss_spearman`` is the rank correlation of DD with
    ``-|s' - s'_T|``, the replay's miss: the measure where (as in locomotion) almost every
    transition misses by some amount.
    """
    diff = (odirl_envs.replay_transitions(target_id, obs, acts) - np.asarray(next_obs)).reshape(len(obs), -1)
    miss, infeasible = np.linalg.norm(diff, axis=1), np.abs(diff).max(axis=1) > tol
    result = {"infeasible_share": float(infeasible.mean()), "dd_miss_spearman": spearman(dd, -miss)}
    if infeasible.any() and not infeasible.all():
        bad, good = dd[infeasible], dd[~infeasible]
        lower = (bad[:, None] < good[None, :]).mean()  # all pairs: a few thousand by a few hundred
        ties = (bad[:, None] == good[None, :]).mean()
        result.update(
            dd_infeasible_mean=float(bad.mean()),
            dd_feasible_mean=float(good.mean()),
            dd_infeasible_auc=float(lower + 0.5 * ties),
        )
    return result


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation (ties get their mean rank); nan where either is constant."""

    def ranks(v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        order = np.argsort(v, kind="stable")
        r = np.empty(len(v))
        r[order] = np.arange(len(v))
        _, inverse, counts = np.unique(v, return_inverse=True, return_counts=True)
        sums = np.bincount(inverse, weights=r)
        return sums[inverse] / counts[inverse]

    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def reward_grid(model: Any, resolution: int = 60) -> dict[str, Any]:
    """g(s) at zero velocity over the maze (reward net in eval mode; walls included)."""
    env = model.env.envs[0].unwrapped
    if model.pair.name == "OdirlPointMaze":
        from odirl_envs.paper_maze import ARENA_HIGH, ARENA_LOW

        xs = ys = np.linspace(ARENA_LOW, ARENA_HIGH, resolution)
    else:
        maze = env.maze
        half_w, half_h = maze.map_width / 2 * maze.maze_size_scaling, maze.map_length / 2 * maze.maze_size_scaling
        xs, ys = np.linspace(-half_w, half_w, resolution), np.linspace(-half_h, half_h, resolution)
    gx, gy = np.meshgrid(xs, ys)
    obs = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size), np.zeros(gx.size)], axis=1)
    acts = np.zeros((len(obs), *model.env.action_space.shape))
    g = model.reward(obs, acts, obs, shaped=False).reshape(gx.shape)
    return {"x": xs, "y": ys, "g": g}


def _draw_paper_maze_walls(ax: Any) -> tuple[float, float]:
    """The paper's maze on ``ax``: borders and the source's wall grey, the target's extension red; the goal."""
    from odirl_envs import paper_maze as pm

    lo, hi = pm.ARENA_LOW, pm.ARENA_HIGH
    ax.plot([lo, hi, hi, lo, lo], [lo, lo, hi, hi, lo], color="dimgray", lw=3)
    ax.plot([lo, pm.WALL_END_X["source"]], [pm.WALL_Y, pm.WALL_Y], color="dimgray", lw=4)
    ax.plot([pm.WALL_END_X["source"], pm.WALL_END_X["target"]], [pm.WALL_Y, pm.WALL_Y], color="red", lw=4, alpha=0.7)
    ax.set_xlim(lo - 0.03, hi + 0.03)
    ax.set_ylim(lo - 0.03, hi + 0.03)
    return pm.GOAL


def _draw_hard_maze_walls(ax: Any) -> tuple[float, float]:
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

    env_id = results[0]["env_id"]
    paper = odirl_envs.pair_of(env_id).name == "OdirlPointMaze"
    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.8), squeeze=False)
    for ax, res in zip(axes[0], results, strict=True):
        grid = res["reward_grid"]  # None for the PPO oracle and BC: they learn no reward
        if grid is not None:
            extent = (grid["x"][0], grid["x"][-1], grid["y"][0], grid["y"][-1])
            im = ax.imshow(grid["g"], origin="lower", extent=extent, cmap="viridis")
            fig.colorbar(im, ax=ax, fraction=0.046, label="g(s)")
        goal = _draw_paper_maze_walls(ax) if paper else _draw_hard_maze_walls(ax)
        for xy in res["xy"]:
            ax.plot(xy[:, 0], xy[:, 1], color="white", lw=0.8, alpha=0.7)
            ax.plot(*xy[-1], "o", color="orange", ms=3)
        ax.plot(*goal, "*", color="lime", ms=12)
        f = res["final"]
        ax.set_title(f"{res['label']}\nreached {f['reached_rate']:.2f}, return {f['return_mean']:.0f}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"{env_id}: learned g(s) (red: wall only in the target), target trajectories")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    """Command line: ``python -m sb3_odirl.demo [--seed S] [--n-timesteps N]``."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.demo", description=__doc__)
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
