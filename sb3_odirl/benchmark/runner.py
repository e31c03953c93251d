"""The paper's comparison on one pair, every method and seed, two runs at a time, resumable.

``python -m sb3_odirl.benchmark OdirlPointMaze`` runs, for the pair, every group of
:data:`PLANS` (the no-shift references in the source, the comparison in the target, the
source-trained baselines, the DD estimators) on the pair's report seeds, ``--workers``
runs at a time (default 2, one per core). Each run is one
``python -m sb3_odirl.benchmark.compare`` process for one method and seed with the
``zoo_configs`` settings, so it is checkpointed at every evaluation point; the same command
skips finished runs and continues unfinished ones from their checkpoints. After every run
each group's ``summary.json`` is rewritten (``partial`` and ``missing`` until all are done),
and at the end the results table of every group is printed.

A pair registered with ``odirl_envs.register_pair`` gets a default plan (:func:`pair_plan`; results
in ``<root>/<pair>/source`` and ``<root>/<pair>/target``): ``--gym-packages MODULE`` imports the module
that registers it, here and in every run's process, and ``--conf-dir DIR`` holds its settings
(``<algo>.yml`` keyed by env id; without an entry, the classes' defaults for ``-n`` steps).

``--methods`` and ``--seeds`` narrow the plan (``make bench`` runs a subset that fits in an
hour); ``--root`` puts the groups elsewhere than ``benchmarks/`` (``make bench``: ``runs/bench``);
``--dry-run`` lists the runs left; ``--summary-only`` rewrites the summaries (with the evaluations
so far of runs killed half-way) and trains nothing; ``--figures DIR`` also draws the paper's figures
from whatever runs are there (:func:`write_figures`). Logs of each run: ``runs/bench_logs/<group>/``.

Each run is written by one process at a time (its worker holds the run's lock,
:class:`~sb3_odirl.safe_files.RunLock`): a runner whose runs another process is writing is refused at
once, naming the runs and the owner's pid, unless ``--wait-for-lock``. SIGTERM or SIGINT to the runner
ends its workers (they resume from their last checkpoint), rewrites the summaries from what finished,
and exits with 128 + the signal (143, 130); a worker also ends if its runner is killed outright.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import odirl_envs
from sb3_odirl.benchmark.compare import missing_runs, run_file, write_summary
from sb3_odirl.benchmark.methods import (
    MAZE_PAIRS,
    METHODS,
    checkpoint_for,
    find_run_model_dir,
    has_settings,
    settings_algo,
)
from sb3_odirl.safe_files import DamagedFileError, describe_owner, lock_owner


@dataclasses.dataclass(frozen=True)
class Group:
    """Methods run in one env, with results in one folder (``<root>/<folder>``)."""

    folder: str
    domain: str  # "source" or "target": which of the pair's envs
    methods: tuple[str, ...]


#: The references every comparison needs to be able to decide (issue #11): imitation without a shift.
_MAZE_REFERENCES = ("AIRL (target demonstrations)", "PPO (ground truth)", "BC", "BC (target demonstrations)")
#: The paper's Figure 4 methods in the target (I2L and SAIL among them), and the closest published peer.
_COMPARISON = ("AIRL", "GAIL", "ODIRL (paper)", "ODIRL (consistent)", "ODIRL (expert_neg)", "DYNAIL", "I2L", "SAIL")
_TRANSFER = ("AIRL on source", "AIRL on source (Nx)")
#: Fresh PPO on each learned reward alone; in the folder of the runs whose models they load, after them.
_RETRAINED = (
    "AIRL (reward re-trained)",
    "ODIRL (paper, reward re-trained)",
    "DYNAIL (reward re-trained)",
    "I2L (reward re-trained)",
)
#: The transfer method of issue #42 (sb3_odirl.SurrogateIRL), under the label of its screens.
TRANSFER_METHOD = "I2L (quality-gated exploration, state-only g, no BC start)"
#: Issue #42's candidates and their references: I2L with the exploration bonus, the oracle with the same
#: bonus, I2L with the quality gate, and the re-trainings of their rewards (each after the run it reads).
_EXPLORATION = (
    "I2L (exploration bonus)",
    "PPO (ground truth, exploration bonus)",
    "I2L (exploration bonus, reward re-trained)",
    "I2L (exploration bonus, reward re-trained with the bonus)",
    "I2L (quality-gated exploration)",
    "I2L (quality-gated exploration, reward re-trained)",
    "I2L (quality-gated exploration, reward re-trained with the bonus)",
    # The method chosen (sb3_odirl.SurrogateIRL: the state-only gate without the BC start) and its reward re-trained.
    TRANSFER_METHOD,
    "I2L (quality-gated exploration, state-only g, no BC start, reward re-trained)",
)
_DD_ESTIMATORS = ("ODIRL (paper, replay DD)", "ODIRL (paper, classifiers+support DD)")
#: The variants with the replay DD (not the paper's; docs/dd-estimators.md).
_DD_VARIANTS = ("ODIRL (expert_neg, replay DD)", "ODIRL (consistent, replay DD)")

#: The learning curves' methods (the paper's Fig. 4): the references, the comparison, the source-trained
#: baselines and the DD-estimator issue's replay DD; the oracle and BC are drawn as levels.
FIGURE_METHODS = (
    "PPO (ground truth)", "BC", "AIRL (target demonstrations)", *_COMPARISON, *_TRANSFER, "ODIRL (paper, replay DD)",
    TRANSFER_METHOD,
)  # fmt: skip
#: The one figure of every pair side by side (the README's): the paper's Fig. 4 methods in the target of its
#: three tasks (I2L and SAIL among them), DYNAIL, the replay DD and SurrogateIRL; the per-pair figures have the rest.
COMPARISON_PAIRS = ("OdirlPointMaze", "OdirlHalfCheetah", "OdirlAnt")
COMPARISON_FIGURE_METHODS = (
    "PPO (ground truth)",
    "AIRL",
    "GAIL",
    "ODIRL (paper)",
    "DYNAIL",
    "I2L",
    "SAIL",
    *_TRANSFER,
    "ODIRL (paper, replay DD)",
    TRANSFER_METHOD,
)
#: Whose learned g(s) the reward maps show on the mazes (the paper's Fig. 3: AIRL beside ODIRL).
REWARD_MAP_METHODS = ("AIRL", "ODIRL (paper)")

#: Per pair: the groups of runs (folders under ``benchmarks/``), and the report seeds.
PLANS: dict[str, tuple[tuple[Group, ...], tuple[int, ...]]] = {
    "OdirlPointMaze": (
        (
            Group("paper_maze_source", "source", ("AIRL",)),
            Group("paper_maze", "target", (*_MAZE_REFERENCES, *_COMPARISON, *_RETRAINED, *_EXPLORATION)),
            Group("paper_maze_transfer", "target", _TRANSFER),
            Group("paper_maze_alpha", "target", ("ODIRL (paper, alpha 1)", "ODIRL (paper, alpha 10)")),
            Group("dd_estimators/paper_maze", "target", (*_DD_ESTIMATORS, *_DD_VARIANTS)),
        ),
        tuple(range(10)),
    ),
    "OdirlPointMazeHardExploration": (
        (
            Group("hard_maze", "target", ("PPO (ground truth)", "BC", *_COMPARISON, *_RETRAINED, *_EXPLORATION)),
            Group("dd_estimators/hard_maze", "target", _DD_ESTIMATORS),
        ),
        tuple(range(5)),
    ),
    **{
        pair: (
            (
                Group(
                    f"locomotion_source/{pair.removeprefix('Odirl')}", "source", ("AIRL", "GAIL", "PPO (ground truth)")
                ),
                Group(
                    f"locomotion_target/{pair.removeprefix('Odirl')}",
                    "target",
                    ("PPO (ground truth)", "BC", *_COMPARISON, *_RETRAINED, *_TRANSFER, *_DD_ESTIMATORS, *_EXPLORATION),
                ),
            ),
            (0, 1, 2),
        )
        for pair in ("OdirlHalfCheetah", "OdirlAnt")
    },
}


#: Per pair: (evaluations during training, episodes per evaluation), the default of ``--evals``/``--episodes``.
#: The mazes: 4 x 20 (300-step episodes); locomotion: every 10% of training (issue #12), 5 episodes of 1,000
#: steps, as the source runs of ``benchmarks/locomotion_source/run_all.sh`` (a checkpoint resumes only with
#: the evaluation schedule it was made with).
EVALUATION: dict[str, tuple[int, int]] = {
    "OdirlPointMaze": (4, 20),
    "OdirlPointMazeHardExploration": (4, 20),
    "OdirlHalfCheetah": (10, 5),
    "OdirlAnt": (10, 5),
}


#: A pair registered with ``odirl_envs.register_pair`` (a user's): its results go to ``<root>/<pair>/source``
#: and ``<root>/<pair>/target``, evaluated 10 times during training on 5 episodes, reported on seeds 0-2.
USER_PAIR_SEEDS = (0, 1, 2)
USER_PAIR_EVALUATION = (10, 5)
#: A user pair's source group: AIRL where the demonstrations were made (can they be imitated at all?).
USER_PAIR_SOURCE_METHODS = ("AIRL",)
#: A user pair's target group: the references any pair has (no target expert's demonstrations), the
#: comparison and the reward re-trainings; the DD estimators that replay the target too if it has a ``replay_fn``.
USER_PAIR_TARGET_METHODS = ("PPO (ground truth)", "BC", *_COMPARISON, *_RETRAINED)
#: What a user pair may lack, by method: left out of its plan, and named when asked for.
_NEEDS = {
    "AIRL (target demonstrations)": "a target expert's demonstrations, which register_pair does not take",
    "BC (target demonstrations)": "a target expert's demonstrations, which register_pair does not take",
    **{
        m: "replays in the target: register the pair with replay_fn=... (odirl_envs.replay_transitions for a "
        "Gymnasium MuJoCo env whose observation is its state)"
        for m in (*_DD_ESTIMATORS, *_DD_VARIANTS)
    },
}
#: Names under a root that are not a pair's group (the runner's storage beside the results, the repository's
#: earlier results); with every built-in group's first folder, no user pair may be named so.
_STORAGE_FOLDERS = ("models", "bench_logs", "checkpoints", "figures", "archive", "tuning")


def reserved_folders() -> dict[str, str]:
    """The first folders under a root that a user pair's results may not use (lower case), and whose they are."""
    owners: dict[str, list[str]] = {}
    for name, (groups, _) in PLANS.items():
        for g in groups:
            owners.setdefault(g.folder.split("/")[0].lower(), []).append(name)
    taken = {name: "the runner's storage or the repository's earlier results" for name in _STORAGE_FOLDERS}
    taken.update({folder: f"the built-in results of {', '.join(dict.fromkeys(o))}" for folder, o in owners.items()})
    return taken


def pair_plan(pair: str) -> tuple[tuple[Group, ...], tuple[int, ...]]:
    """The groups and report seeds of ``pair``: :data:`PLANS`' for a built-in pair, the default for a user pair.

    A pair registered with ``odirl_envs.register_pair`` (in this process: ``--gym-packages`` imports the
    module that registers it) gets :data:`USER_PAIR_SOURCE_METHODS` in ``<pair>/source`` and
    :data:`USER_PAIR_TARGET_METHODS` in ``<pair>/target``, on :data:`USER_PAIR_SEEDS`.

    :raises SystemExit: for a pair that is not registered, or whose name is a folder of :func:`reserved_folders`.
    """
    if pair in PLANS:
        return PLANS[pair]
    registered = odirl_envs.PAIRS.get(pair)
    if registered is None:
        users = [p for p, v in odirl_envs.PAIRS.items() if not v.builtin]
        raise SystemExit(
            f"No plan for {pair!r}: it is neither a built-in pair ({', '.join(PLANS)}) nor a pair registered with "
            f"odirl_envs.register_pair (registered here: {', '.join(users) or 'none'}). Pass --gym-packages MODULE, "
            "the module that calls register_pair, to import it first."
        )
    taken = reserved_folders().get(pair.lower())
    if taken is not None:
        raise SystemExit(
            f"A user pair's results go to <root>/{pair}/source and <root>/{pair}/target, but {pair!r} names a "
            f"folder of {taken} (names are compared without case); register the pair under another name."
        )
    target = USER_PAIR_TARGET_METHODS + (_DD_ESTIMATORS if registered.replay_fn is not None else ())
    return (Group(f"{pair}/source", "source", USER_PAIR_SOURCE_METHODS), Group(f"{pair}/target", "target", target)), (
        USER_PAIR_SEEDS
    )


def evaluation_schedule(pair: str) -> tuple[int, int]:
    """``(evaluations during training, episodes per evaluation)``: :data:`EVALUATION`'s, else a user pair's."""
    return EVALUATION.get(pair, USER_PAIR_EVALUATION)


@dataclasses.dataclass(frozen=True)
class Run:
    """One method on one seed in one group's env."""

    group: Group
    env_id: str
    label: str
    seed: int


def group_env(pair: str, group: Group) -> str:
    """The env id a group of the pair runs in (its source or its target)."""
    pair_envs = odirl_envs.PAIRS[pair]
    return pair_envs.source_id if group.domain == "source" else pair_envs.target_id


def plan(pair: str, methods: list[str] | None, seeds: list[int] | None) -> tuple[list[Group], list[Run], list[int]]:
    """The groups, the runs (seed-major, so that early stops still cover every method) and the seeds.

    :raises SystemExit: for a pair without a plan (:func:`pair_plan`), a label that is no method, or a
        method that is not in the pair's plan (naming what a user pair would need for it).
    """
    groups, report_seeds = pair_plan(pair)
    unknown = sorted(set(methods or ()) - set(METHODS))
    if unknown:
        raise SystemExit(f"Unknown methods {unknown}; known: {', '.join(METHODS)}.")
    planned = {m for g in groups for m in g.methods}
    outside = [m for m in dict.fromkeys(methods or ()) if m not in planned]
    if outside:
        user = not odirl_envs.PAIRS[pair].builtin
        why = "".join(f"; {m!r} needs {_NEEDS[m]}" for m in outside if user and m in _NEEDS)
        raise SystemExit(
            f"Not in {pair}'s plan: {outside}{why}. Its plan: "
            f"{', '.join(dict.fromkeys(m for g in groups for m in g.methods))}. A method outside the plan runs "
            "with python -m sb3_odirl.benchmark.compare --env ID --methods LABEL --out DIR."
        )
    chosen = [g for g in groups if methods is None or set(g.methods) & set(methods)]
    chosen = [
        dataclasses.replace(g, methods=tuple(m for m in g.methods if methods is None or m in methods)) for g in chosen
    ]
    seeds = list(report_seeds) if seeds is None else seeds
    runs = [Run(g, group_env(pair, g), m, s) for s in seeds for g in chosen for m in g.methods]
    return chosen, runs, seeds


def check_user_pair_runs(
    pair: str, runs: list[Run], gym_packages: list[str], conf_dir: str | None, n_timesteps: int | None
) -> None:
    """Refuse, before any run starts, the runs of a user pair that could only fail in their processes.

    Each run is a process of its own, which knows a user pair only if it imports the module that
    registers it (``--gym-packages``); every method but the PPO oracle learns from the pair's
    demonstrations; and a run needs a budget: its settings' entry (``--conf-dir``), else ``-n``.

    :raises SystemExit: naming what is missing and what to pass or register.
    """
    registered = odirl_envs.PAIRS[pair]
    if registered.builtin:
        return
    if not gym_packages:
        raise SystemExit(
            f"{pair} is a user pair, and each run is a process of its own (python -m sb3_odirl.benchmark.compare) "
            "that knows it only if it imports the module that calls odirl_envs.register_pair: pass "
            "--gym-packages MODULE (importable from this folder, or on PYTHONPATH)."
        )
    learners = sorted({r.label for r in runs if METHODS[r.label][0] != "ppo"})
    if registered.demonstrations is None and learners:
        raise SystemExit(
            f"{pair} was registered without demonstrations, which {', '.join(learners)} learn from: register it "
            "with odirl_envs.register_pair(..., demonstrations=...) (a path saved by imitation's serialize.save, "
            "trajectories, a Minari dataset id, or a callable returning one)."
        )
    if n_timesteps is None:
        needed = {(settings_algo(METHODS[r.label][0]), r.env_id) for r in runs}
        unset = sorted(f"{algo}.yml: {env_id}" for algo, env_id in needed if not has_settings(algo, env_id, conf_dir))
        if unset:
            raise SystemExit(
                f"No settings (and so no budget) for {'; '.join(unset)}: pass -n N (those runs then use the "
                "classes' defaults with N steps), or --conf-dir DIR with those files keyed by the env ids "
                "(rl-zoo format: n_timesteps, policy, the class's arguments)."
            )


def storage_dir(root: pathlib.Path) -> pathlib.Path:
    """Where the runs of ``root`` keep what git does not: ``runs/`` beside a ``benchmarks`` root, else ``root``."""
    return root.parent / "runs" if root.name == "benchmarks" else root


def models_dir(root: pathlib.Path, folder: str) -> pathlib.Path:
    """A group's models and checkpoints: ``<storage_dir(root)>/models/<folder>`` (compare's default)."""
    return storage_dir(root) / "models" / folder


def command(run: Run, root: pathlib.Path, extra: list[str], keep_models: pathlib.Path | None = None) -> list[str]:
    """The ``benchmark.compare`` call of one run (its summary is the runner's to write).

    The model goes to ``<keep_models>/<folder>`` if given, else beside its checkpoint in :func:`models_dir`.
    """
    checkpoints = models_dir(root, run.group.folder) / "checkpoints"
    models = str(checkpoints.parent if keep_models is None else keep_models / run.group.folder)
    return [
        sys.executable, "-m", "sb3_odirl.benchmark.compare", "--env", run.env_id, "--seeds", str(run.seed),
        "--methods", run.label, "--out", str(root / run.group.folder), "--models", models,
        "--checkpoints", str(checkpoints), "--no-summary", *extra,
    ]  # fmt: skip


def ready(run: Run, waiting: list[Run], root: pathlib.Path) -> bool:
    """Whether ``run`` can start: a re-training waits for the run whose model it loads, if that one is to come."""
    needs = METHODS[run.label][1].get("reward_of")
    if needs is None or run_file(root / run.group.folder, needs, run.seed).exists():
        return True
    return not any((w.group.folder, w.label, w.seed) == (run.group.folder, needs, run.seed) for w in waiting)


def run_lock_owner(run: Run, root: pathlib.Path) -> dict | None:
    """Who writes ``run`` now (its worker's lock: pid, command), or None if nobody does."""
    checkpoint = checkpoint_for(models_dir(root, run.group.folder) / "checkpoints", run.label, run.seed, run.env_id, {})
    return lock_owner(checkpoint.lock_file)


class Interrupted(Exception):
    """The runner got SIGTERM or SIGINT."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _interrupt(signum: int, frame: object) -> None:
    raise Interrupted(signum)


def _parent_death_signal() -> Callable[[], None] | None:
    """What a worker runs before it starts, so that its runner's death, even by SIGKILL, sends it SIGTERM.

    Linux's ``prctl(PR_SET_PDEATHSIG)``, looked up here in the runner: the child between fork and exec
    must not import. None where there is no such call (the runner's signal handlers still end its workers).
    """
    try:
        import ctypes

        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def end_with_parent() -> None:
        prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        if os.getppid() != parent:  # the runner died before the line above
            os.kill(os.getpid(), signal.SIGTERM)

    return end_with_parent if sys.platform.startswith("linux") else None


def start_worker(args: list[str], log: pathlib.Path) -> subprocess.Popen:
    """One run's worker process, its output in ``log``, ended with its runner."""
    with open(log, "a") as f:
        return subprocess.Popen(args, stdout=f, stderr=subprocess.STDOUT, preexec_fn=_parent_death_signal())


def stop_workers(workers: list[subprocess.Popen], grace_s: float = 30.0) -> None:
    """SIGTERM to every worker still running, then SIGKILL to those alive after ``grace_s``; all reaped."""
    for proc in workers:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for proc in workers:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def log_path(run: Run) -> pathlib.Path:
    """Where a run's worker writes its output."""
    return pathlib.Path("runs/bench_logs") / run.group.folder / f"{run.label.replace(' ', '_')}_seed{run.seed}.log"


def last_line(log: pathlib.Path) -> str:
    """The last non-empty line of a worker's log (its error, when it failed)."""
    try:
        lines = [line for line in log.read_text(errors="replace").splitlines() if line.strip()]
    except OSError:
        return ""
    return lines[-1].strip() if lines else ""


def summarize(pair: str, groups: list[Group], root: pathlib.Path, started: float) -> None:
    """Rewrite each group's summary.json from the run files there, listing what is missing.

    Missing is counted against the pair's whole plan (every method of the group, every report
    seed), whatever this call ran: a summary is complete only when the group's report is.
    """
    plan_groups, report_seeds = pair_plan(pair)
    full = {g.folder: g for g in plan_groups}
    for g in groups:
        out = root / g.folder
        out.mkdir(parents=True, exist_ok=True)
        missing = missing_runs(out, list(full[g.folder].methods), list(report_seeds))
        env_id = group_env(pair, g)
        write_summary(out, missing, started, models_dir(root, g.folder) / "checkpoints", env_id)


def write_figures(
    pair: str, groups: list[Group], root: pathlib.Path, out: pathlib.Path, seeds: list[int]
) -> list[pathlib.Path]:
    """The paper's figures from the runs under ``root`` (whatever of them is there), as PNGs in ``out``.

    Per env of the pair: the learning curves of :data:`FIGURE_METHODS` (the paper's Fig. 4;
    return, and on the mazes the reached rate). On the mazes: g(s) of :data:`REWARD_MAP_METHODS`
    with their target trajectories, seed ``seeds[0]``, from the saved models (Fig. 3). On the
    paper's maze: the alpha ablation (Fig. 6). Where the runs of more than one of
    :data:`COMPARISON_PAIRS` are there, those pairs' targets side by side (``comparison_return_mean.png``,
    :data:`COMPARISON_FIGURE_METHODS`). Returns the files written.
    """
    from sb3_odirl.benchmark import ablation, demo
    from sb3_odirl.benchmark.figures import draw_curves
    from sb3_odirl.benchmark.table import ORACLE, load_runs

    maze = pair in MAZE_PAIRS
    written = []
    for env_id in dict.fromkeys(group_env(pair, g) for g in groups):
        env_groups = [g for g in groups if group_env(pair, g) == env_id]
        runs = [r for r in load_runs([str(root / g.folder) for g in env_groups]) if r["label"] in FIGURE_METHODS]
        for metric in ("return_mean", "reached_rate") if maze else ("return_mean",):
            if any(r["label"] != ORACLE for r in runs):  # more than the dashed level
                written.append(out / f"{env_id}_{metric}.png")
                draw_curves(runs, metric, written[-1], f"{env_id}: {metric} over target steps")
        panels = []
        for g in env_groups if maze else ():  # each group's runs read once; its models are in its own folder
            wanted = {(r["label"], r["seed"]): r for r in load_runs([str(root / g.folder)])}
            for label in REWARD_MAP_METHODS:
                run = wanted.get((label, seeds[0]))
                models = None if run is None else find_run_model_dir(models_dir(root, g.folder), label, seeds[0])
                panel = None if run is None else demo.saved_result(models, run)
                if panel is not None:
                    panels.append(panel)
        if panels:
            written.append(out / f"{env_id}_reward_maps_seed{seeds[0]}.png")
            demo.draw(panels, written[-1])
    comparison = [
        r
        for p in COMPARISON_PAIRS
        for g in PLANS[p][0]
        if g.domain == "target" and (root / g.folder).is_dir()
        for r in load_runs([str(root / g.folder)])
        if r["label"] in COMPARISON_FIGURE_METHODS
    ]
    if len({r["env_id"] for r in comparison}) > 1:  # more than one pair's runs: the side-by-side figure
        written.append(out / "comparison_return_mean.png")
        draw_curves(comparison, "return_mean", written[-1], "return in the target over target steps")
    if pair == "OdirlPointMaze":
        folders = [str(root / f) for f in ("paper_maze", "paper_maze_alpha")]
        models_root = storage_dir(root) / "models"  # new runs' models, else each run's in the repository's
        data = ablation.collect(folders, str(models_root), seeds, n_episodes=1)
        if sum(len(d["reached"]) > 0 for d in data.values()) > 1:
            written.append(out / "paper_maze_alpha.png")
            ablation.draw(data, written[-1])
    return written


def figures(args: argparse.Namespace, groups: list[Group], root: pathlib.Path, seeds: list[int]) -> None:
    """``--figures``: write them and say where."""
    if args.figures:
        for path in write_figures(args.pair, groups, root, pathlib.Path(args.figures), seeds):
            print(f"figure: {path}", flush=True)


def on_ray(
    args: argparse.Namespace,
    groups: list[Group],
    todo: list[Run],
    root: pathlib.Path,
    extra: list[str],
    keep_models: pathlib.Path | None,
    started: float,
) -> list[str]:
    """``--ray``: ``todo`` as Ray tasks (:func:`sb3_odirl.benchmark.ray_engine.run_on_ray`); the failed runs.

    Every path is made absolute, so that a node with another working directory writes to the same place.
    """
    from sb3_odirl.benchmark.methods import checkpoint_for
    from sb3_odirl.benchmark.ray_engine import attempts_file, run_on_ray

    if not todo:  # nothing to submit: no need to reach the cluster
        return []
    root = root.absolute()
    keep_models = None if keep_models is None else keep_models.absolute()
    logs = storage_dir(root) / "bench_logs"
    paths = {}
    for r in todo:
        checkpoints = models_dir(root, r.group.folder) / "checkpoints"
        name = checkpoint_for(checkpoints, r.label, r.seed, r.env_id, {}).folder.name
        paths[r] = {
            "run_json": str(run_file(root / r.group.folder, r.label, r.seed)),
            "attempts": str(attempts_file(checkpoints, name)),
            "log": str(logs / r.group.folder / f"{r.label.replace(' ', '_')}_seed{r.seed}.log"),
        }
    by_key = {(r.group.folder, r.label, r.seed): r for r in todo}

    def depends_on(r: Run) -> Run | None:
        return by_key.get((r.group.folder, METHODS[r.label][1].get("reward_of"), r.seed))

    return run_on_ray(
        todo,
        {r: command(r, root, extra, keep_models) for r in todo},
        paths,
        depends_on,
        args.ray or None,
        args.ray_cpus_per_run,
        lambda: summarize(args.pair, groups, root, started),
    )


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m sb3_odirl.benchmark PAIR [--seeds 0,1] [--methods ...] [--workers 2]``."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark", description=__doc__)
    parser.add_argument("pair", help=f"a built-in pair ({', '.join(PLANS)}) or one registered with register_pair")
    parser.add_argument(
        "--gym-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first, here and in every run's process: the one that calls odirl_envs.register_pair "
        "for a user pair (as the zoo's option)",
    )
    parser.add_argument(
        "--conf-dir",
        default=None,
        metavar="DIR",
        help="a folder of rl-zoo-style <algo>.yml files keyed by env id (airl.yml, ppo.yml, ...), read before "
        "zoo_configs/; a user pair's env ids without an entry run with the classes' defaults and -n's budget",
    )
    parser.add_argument("--seeds", default=None, help="comma-separated (default: the pair's report seeds)")
    parser.add_argument("--methods", nargs="*", default=None, help="only these labels (default: the whole plan)")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time (one per core)")
    parser.add_argument("--root", default="benchmarks", help="where the groups' folders go")
    parser.add_argument("-n", "--n-timesteps", type=int, default=None, help="budget per run (default: the YAML's)")
    parser.add_argument("--evals", type=int, default=None, help="evaluations during training (default: the pair's)")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per evaluation (default: the pair's)")
    parser.add_argument("--figures", default=None, help="also write the paper's figures as PNGs in this folder")
    parser.add_argument(
        "--keep-models",
        default=None,
        metavar="DIR",
        help="put the model zips in DIR/<group> (e.g. benchmarks/models, where a committed result re-reads them); "
        "default: beside the checkpoints, in runs/models/<group> for the default root, <root>/models/<group> else",
    )
    parser.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run every run as a task on a Ray cluster (ADDRESS, e.g. 127.0.0.1:6379; none: Ray's default); "
        "--root must be on a filesystem every node sees (docs/benchmark.md)",
    )
    parser.add_argument("--ray-cpus-per-run", type=float, default=1.0, help="CPUs each Ray task reserves")
    parser.add_argument("--dry-run", action="store_true", help="list the runs left and stop")
    parser.add_argument(
        "--wait-for-lock",
        action="store_true",
        help="runs another process is writing: wait for it (and skip what it finished) instead of refusing",
    )
    parser.add_argument(
        "--summary-only",
        action="store_true",
        help="train nothing: rewrite the groups' summaries (runs killed half-way under in_progress) and stop",
    )
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}.")
    for module in args.gym_packages:
        importlib.import_module(module)
    seeds = None if args.seeds is None else [int(s) for s in args.seeds.split(",")]
    groups, runs, seeds = plan(args.pair, args.methods, seeds)
    root = pathlib.Path(args.root)
    keep_models = None if args.keep_models is None else pathlib.Path(args.keep_models)
    evals, episodes = evaluation_schedule(args.pair)
    evals, episodes = args.evals or evals, args.episodes or episodes
    extra = ["--evals", str(evals), "--episodes", str(episodes)]
    extra += [] if args.n_timesteps is None else ["-n", str(args.n_timesteps)]
    extra += ["--gym-packages", *args.gym_packages] if args.gym_packages else []
    extra += [] if args.conf_dir is None else ["--conf-dir", str(pathlib.Path(args.conf_dir).absolute())]
    todo = [r for r in runs if not run_file(root / r.group.folder, r.label, r.seed).exists()]
    print(f"{args.pair}: {len(runs)} runs, {len(runs) - len(todo)} done, {len(todo)} to run", flush=True)
    if todo and not (args.dry_run or args.summary_only):
        check_user_pair_runs(args.pair, todo, args.gym_packages, args.conf_dir, args.n_timesteps)
    if args.dry_run:
        for r in todo:
            print(f"  {r.group.folder}: {r.label} seed {r.seed} ({r.env_id})")
        return
    if args.summary_only:
        summarize(args.pair, groups, root, time.time())
        figures(args, groups, root, seeds)
        return
    if args.wait_for_lock:
        extra += ["--wait-for-lock"]
    else:  # one writer per run: refused at once, before anything starts
        owned = [(r, owner) for r in todo if (owner := run_lock_owner(r, root)) is not None]
        if owned:
            lines = "\n".join(f"  {r.group.folder}: {r.label} seed {r.seed}: {describe_owner(o)}" for r, o in owned)
            raise SystemExit(
                f"error: {len(owned)} runs of this plan are being written by other processes:\n{lines}\n"
                "Two writers would mix their checkpoints. Let them finish, stop them (kill PID), narrow this "
                "command with --seeds/--methods, or pass --wait-for-lock to wait for them."
            )
    started = time.time()
    running: list[tuple[Run, subprocess.Popen, float]] = []
    failed: list[str] = []
    on_main_thread = threading.current_thread() is threading.main_thread()  # where Python delivers signals
    handlers = {s: signal.signal(s, _interrupt) for s in (signal.SIGTERM, signal.SIGINT)} if on_main_thread else {}
    if args.ray is not None:  # every run a Ray task (ray_engine.py); nothing is left for the local loop
        failed, todo = on_ray(args, groups, todo, root, extra, keep_models, started), []
    try:
        while todo or running:
            while todo and len(running) < args.workers:
                waiting = todo + [x[0] for x in running]
                r = next((t for t in todo if ready(t, waiting, root)), None)
                if r is None:  # every run left waits for one that is running
                    break
                todo.remove(r)
                owner = None if args.wait_for_lock else run_lock_owner(r, root)
                if owner is not None:  # taken by another process since this runner started
                    failed.append(f"{r.group.folder}: {r.label} seed {r.seed}")
                    print(f"{r.group.folder}: {r.label} seed {r.seed} refused: written by {describe_owner(owner)}")
                    continue
                log_path(r).parent.mkdir(parents=True, exist_ok=True)
                running.append((r, start_worker(command(r, root, extra, keep_models), log_path(r)), time.time()))
            time.sleep(2)
            for item in [x for x in running if x[1].poll() is not None]:
                running.remove(item)
                r, proc, t0 = item
                status = "done"
                if proc.returncode != 0:
                    failed.append(f"{r.group.folder}: {r.label} seed {r.seed}")
                    status = f"FAILED (exit {proc.returncode}; log {log_path(r)}): {last_line(log_path(r))}"
                print(f"{r.group.folder}: {r.label} seed {r.seed} {status} in {time.time() - t0:.0f} s", flush=True)
                summarize(args.pair, groups, root, started)
    except Interrupted as e:
        for s in handlers:  # a second signal does not cut the clean-up short
            signal.signal(s, signal.SIG_IGN)
        print(f"{e}: ending {len(running)} running runs (they resume from their last checkpoint)", flush=True)
        stop_workers([proc for _, proc, _ in running])
        summarize(args.pair, groups, root, started)
        print(f"{e}: summaries written for the runs that finished; the same command resumes the rest", flush=True)
        raise SystemExit(128 + e.signum) from None
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)
    summarize(args.pair, groups, root, started)
    from sb3_odirl.benchmark.table import main as table

    for g in groups:
        print(f"\n== {g.folder}")
        try:
            table([str(root / g.folder), "--compact"])
        except DamagedFileError as e:  # its summary is written; the table waits for the file to be mended
            print(f"no table: {e}")
    figures(args, groups, root, seeds)
    if failed:
        raise SystemExit(f"{len(failed)} runs failed (rerun the same command to retry them): {'; '.join(failed)}")


if __name__ == "__main__":
    main()
