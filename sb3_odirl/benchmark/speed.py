"""Speed of ODIRL against AIRL and PPO, and the classifier schedule's cost against DD quality.

``python -m sb3_odirl.benchmark.speed`` (``make bench-speed``) times, on each pair and
with the same generator settings (``zoo_configs/airl.yml`` where the pair has an
entry, the AIRL facade's defaults otherwise):

- PPO on the ground-truth reward (the oracle, no discriminator);
- imitation's AIRL;
- ODIRL as ``zoo_configs/odirl.yml`` sets it (the paper's source ratio and its code's
  classifier schedule, one update per 100 target steps), and with each other schedule
  of ``--schedules`` classifier updates per round;

and splits each run's wall time into simulation (target and source env steps),
discriminator, classifiers, PPO updates and the rest (mostly policy inference).
Each method is timed ``--repeats`` times, interleaved with the others; the median counts.
It also measures, on the analytic linear-Gaussian pair of ``tests/test_dynamics.py``
with data arriving as in ODIRL, how many rounds each schedule needs before DD
correlates with the truth at 0.9. Results go to a JSON with provenance.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import pathlib
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

import odirl_envs
from sb3_odirl import AIRL, ODIRL
from sb3_odirl.adversarial import GENERATOR_ARGS
from sb3_odirl.benchmark.provenance import provenance
from sb3_odirl.dynamics import DynamicsDifference
from sb3_odirl.zoo.config import config_path, evaluate_expressions, model_kwargs, parse_overrides


class Timers:
    """Accumulated wall time per named part."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextlib.contextmanager
    def part(self, name: str) -> Iterator[None]:
        """Time the enclosed block under ``name``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - start

    def wrap(self, obj: Any, method: str, name: str) -> None:
        """Time every call of ``obj.method`` under ``name``."""
        original: Callable = getattr(obj, method)

        def timed(*args: Any, **kwargs: Any) -> Any:
            with self.part(name):
                return original(*args, **kwargs)

        setattr(obj, method, timed)


class TimedVecEnv(VecEnvWrapper):
    """Counts the time a VecEnv spends stepping and resetting (the simulation)."""

    def __init__(self, venv: VecEnv, timers: Timers, name: str = "simulation") -> None:
        super().__init__(venv)
        self.timers, self.name = timers, name

    def reset(self) -> Any:
        """Timed reset."""
        with self.timers.part(self.name):
            return self.venv.reset()

    def step_wait(self) -> Any:
        """Timed step."""
        with self.timers.part(self.name):
            return self.venv.step_wait()


def method_settings(algo: str, pair: odirl_envs.EnvPair) -> tuple[str, dict[str, Any]]:
    """Policy and kwargs of ``algo`` (``"airl"`` or ``"odirl"``) for a pair, from its zoo_configs entry.

    AIRL's entry holds the generator and discriminator that every method shares; ODIRL's
    inherits it and adds ODIRL's own keys (alpha, classifiers, schedule).
    """
    try:
        _, policy, kwargs = model_kwargs(algo, pair.target_id)
    except KeyError:
        policy, kwargs = "MlpPolicy", {"n_envs": 8, "n_steps": 256}
    return policy, kwargs


def time_method(
    method: str,
    pair: odirl_envs.EnvPair,
    rounds: int,
    extra: dict[str, Any],
    seed: int,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train one method for ``rounds`` generator rounds; return its timing breakdown.

    ``"AIRL (predict_processed)"`` is AIRL with each step's reward computed the way imitation's
    trainer wires it (``reward_train.predict_processed``) instead of :class:`~sb3_odirl.step_reward.StepReward`.
    ``overrides`` replace the pair's YAML settings for every method (``--set``).
    """
    from stable_baselines3.common.env_util import make_vec_env

    policy, kwargs = method_settings("odirl" if method.startswith("ODIRL") else "airl", pair)
    kwargs.update(overrides or {})
    timers = Timers()
    n_envs = kwargs.pop("n_envs", 1)
    env = TimedVecEnv(make_vec_env(pair.target_id, n_envs=n_envs, seed=seed), timers)
    if method == "PPO":
        gen_keys = (*GENERATOR_ARGS, "policy_kwargs")
        model: Any = PPO(policy, env, seed=seed, **{k: v for k, v in kwargs.items() if k in gen_keys})
        timers.wrap(model, "train", "ppo_update")
        per_round = model.n_steps * n_envs
        start = time.perf_counter()
        model.learn(rounds * per_round)
    else:
        cls = ODIRL if method.startswith("ODIRL") else AIRL
        if cls is ODIRL:
            kwargs["source_env"] = TimedVecEnv(make_vec_env(pair.source_id, n_envs=1, seed=seed + 1), timers)
            kwargs.setdefault("source_ratio", pair.source_ratio)
        model = cls(policy, env, demonstrations=_demos(pair), seed=seed, **{**kwargs, **extra})
        timers.wrap(model.generator, "train", "ppo_update")
        timers.wrap(model.trainer, "train_disc", "discriminator")
        if method == "AIRL (predict_processed)":
            model.trainer.venv_wrapped.reward_fn = model.trainer.venv_wrapped.reward_fn.net.predict_processed
        timers.wrap(model.trainer.venv_wrapped, "reward_fn", "learned_reward")
        if cls is ODIRL:
            timers.wrap(model.trainer, "train_classifiers", "classifiers")
        per_round = model.trainer.gen_train_timesteps
        start = time.perf_counter()
        model.learn(rounds * per_round)
    wall = time.perf_counter() - start
    steps = rounds * per_round
    parts = dict(timers.seconds)
    parts["other"] = wall - sum(parts.values())
    return {
        "method": method,
        "pair": pair.name,
        "target_steps": steps,
        "wall_s": round(wall, 3),
        "steps_per_s": round(steps / wall, 1),
        "us_per_target_step": round(1e6 * wall / steps, 1),
        "share": {k: round(v / wall, 4) for k, v in sorted(parts.items())},
        "settings": extra,
        "source_steps": getattr(model, "source_steps", 0),
    }


def median_interval(values: list[float], level: float = 0.9, n_resamples: int = 2000, seed: int = 0) -> list[float]:
    """Percentile-bootstrap interval of the median of ``values`` (resampled with replacement)."""
    draws = np.random.default_rng(seed).choice(np.asarray(values), size=(n_resamples, len(values)))
    medians = np.median(draws, axis=1)
    return [round(float(q), 3) for q in np.quantile(medians, [(1 - level) / 2, (1 + level) / 2])]


def median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The repeat with the median time per target step (the lower middle one for an even count), with all times."""
    ordered = sorted(runs, key=lambda r: r["us_per_target_step"])
    return {**ordered[(len(ordered) - 1) // 2], "us_per_target_step_repeats": [r["us_per_target_step"] for r in runs]}


def _demos(pair: odirl_envs.EnvPair) -> Any:
    try:
        return odirl_envs.load_demonstrations(pair.name)
    except odirl_envs.BundledDataError:  # no bundle yet: random source demonstrations (timing only)
        from imitation.data import rollout
        from imitation.data.wrappers import RolloutInfoWrapper
        from stable_baselines3.common.env_util import make_vec_env

        venv = make_vec_env(pair.source_id, n_envs=1, seed=0, wrapper_class=RolloutInfoWrapper)
        until = rollout.make_sample_until(min_timesteps=4096, min_episodes=1)
        return rollout.rollout(None, venv, until, rng=np.random.default_rng(0))


def dd_quality_by_schedule(
    updates_per_round: int,
    rounds: int,
    source_ratio: int,
    per_round: int,
    seed: int = 0,
    classifier_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """How well DD tracks the analytic DD, round by round, when data arrives as in ODIRL.

    Each round adds ``per_round`` target and ``per_round // source_ratio`` source
    transitions, then trains ``updates_per_round`` steps of a
    :class:`~sb3_odirl.dynamics.DynamicsDifference` built with ``classifier_kwargs``.
    The pair is ``tests/test_dynamics.py``'s: s' = s + B a + 0.5 eps, with B differing
    between domains.
    """
    classifier_kwargs = dict(classifier_kwargs or {})
    b_source, b_target, sigma = np.eye(2), np.array([[0.5, 0.0], [0.0, 1.5]]), 0.5
    rng = np.random.default_rng(seed)

    def data(b: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
        s, a = rng.normal(size=(n, 2)), rng.uniform(-1, 1, size=(n, 2))
        return s, a, s + a @ b.T + sigma * rng.normal(size=(n, 2))

    test = [np.concatenate(p) for p in zip(data(b_source, 2000), data(b_target, 2000), strict=True)]

    def log_p(b: np.ndarray) -> np.ndarray:
        return -0.5 * np.sum((test[2] - test[0] - test[1] @ b.T) ** 2, axis=1) / sigma**2

    truth = log_p(b_target) - log_p(b_source)
    est = DynamicsDifference(spaces.Box(-np.inf, np.inf, (2,)), spaces.Box(-1, 1, (2,)), seed=seed, **classifier_kwargs)
    curve, started = [], time.perf_counter()
    for _ in range(rounds):
        est.add_target(*data(b_target, per_round))
        est.add_source(*data(b_source, max(1, per_round // source_ratio)))
        est.train(updates_per_round)
        curve.append(round(float(np.corrcoef(truth, est.dd(*test))[0, 1]), 3))
    reach = {
        f"rounds_to_corr_{c}": next((r + 1 for r, v in enumerate(curve) if v >= c), None) for c in (0.8, 0.85, 0.9)
    }
    return {
        "updates_per_round": updates_per_round,
        "input_noise": est.input_noise,
        "batch_size": est.batch_size,
        **reach,
        "corr_by_round": curve,
        "classifier_s_per_round": round((time.perf_counter() - started) / rounds, 4),
    }


def main(argv: list[str] | None = None) -> None:
    """Command line: ``python -m sb3_odirl.benchmark.speed [--pairs ...] [--rounds N] [--out F]``."""
    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.speed", description=__doc__)
    parser.add_argument("--pairs", nargs="*", default=list(odirl_envs.PAIRS))
    parser.add_argument("--rounds", type=int, default=12, help="generator rounds timed per method")
    parser.add_argument(
        "--schedules",
        type=int,
        nargs="*",
        default=[5, 10, 100],
        help="classifier updates/round to compare with odirl.yml's (100: five times the paper's rate)",
    )
    parser.add_argument("--repeats", type=int, default=3, help="interleaved timings per method (median kept)")
    parser.add_argument("--dd-rounds", type=int, default=40, help="rounds of the DD-quality study (0: skip it)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--step-reward",
        action="store_true",
        help="time only AIRL against AIRL (predict_processed): the per-step reward's cost (step_reward.py)",
    )
    parser.add_argument(
        "--set", nargs="*", default=[], metavar="KEY=VALUE", help="override YAML settings (YAML values)"
    )
    parser.add_argument("--out", default="benchmarks/speed.json")
    args = parser.parse_args(argv)
    overrides = evaluate_expressions(parse_overrides(args.set))  # policy_kwargs=dict(...) as in a YAML file
    th.set_num_threads(1)
    started = time.time()
    runs = []
    for name in args.pairs:
        pair = odirl_envs.PAIRS[name]
        methods = [("PPO", {}), ("AIRL", {}), ("ODIRL", {})]  # ODIRL: odirl.yml's schedule
        methods += [(f"ODIRL-{k}", {"classifier_updates_per_round": k}) for k in args.schedules]
        if args.step_reward:
            methods = [("PPO", {}), ("AIRL", {}), ("AIRL (predict_processed)", {})]
        # Interleaved repeats (every method once, then again), so that a slow spell of the
        # machine hits all methods alike; each method's figure is its median repeat.
        repeats: dict[str, list[dict[str, Any]]] = {m: [] for m, _ in methods}
        for _ in range(args.repeats):
            for m, extra in methods:
                repeats[m].append(time_method(m, pair, args.rounds, extra, args.seed, overrides))
        results = {m: median_run(rs) for m, rs in repeats.items()}
        for m, r in results.items():
            r["ratio_to_AIRL"] = round(r["us_per_target_step"] / results["AIRL"]["us_per_target_step"], 3)
            r["ratio_to_PPO"] = round(r["us_per_target_step"] / results["PPO"]["us_per_target_step"], 3)
            # The same ratio within each repeat (runs minutes apart rather than the medians'),
            # and its median: the paired view of the same measurements.
            pairs = zip(repeats[m], repeats["AIRL"], strict=True)
            paired = [a["us_per_target_step"] / b["us_per_target_step"] for a, b in pairs]
            r["ratio_to_AIRL_by_repeat"] = [round(x, 3) for x in paired]
            r["ratio_to_AIRL_paired_median"] = round(float(np.median(paired)), 3)
            r["ratio_to_AIRL_paired_median_ci90"] = median_interval(paired)
            low, high = r["ratio_to_AIRL_paired_median_ci90"]
            print(
                f"{name:<17} {m:<10} {r['us_per_target_step']:>8.1f} us/step  x{r['ratio_to_AIRL']:.2f} AIRL "
                f"(paired x{r['ratio_to_AIRL_paired_median']:.2f}, 90% {low:.2f}-{high:.2f})  "
                f"x{r['ratio_to_PPO']:.2f} PPO  {r['share']}",
                flush=True,
            )
            runs.append(r)
    # DD quality with the PointMaze entry's classifiers and ratio, data arriving in 2048-step rounds.
    _, odirl = method_settings("odirl", odirl_envs.PAIRS["OdirlPointMazeHardExploration"])
    default, clf = odirl.get("classifier_updates_per_round", 20), odirl.get("classifier_kwargs", {})
    ratio = odirl.get("source_ratio", 30)
    quality = []
    if args.dd_rounds > 0:
        quality = [
            dd_quality_by_schedule(k, args.dd_rounds, ratio, 2048, args.seed, clf) for k in [default, *args.schedules]
        ]
        darc = {**clf, "input_noise": 1.0}  # DARC's training noise, at odirl.yml's schedule
        quality.append(dd_quality_by_schedule(default, args.dd_rounds, ratio, 2048, args.seed, darc))
    for q in quality:
        reach = ", ".join(f"{c}: {q[f'rounds_to_corr_{c}']}" for c in (0.8, 0.85, 0.9))
        print(
            f"DD quality: {q['updates_per_round']} updates/round, noise {q['input_noise']}, batch {q['batch_size']}: "
            f"rounds to corr {reach}"
        )
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    result = {
        "runs": runs,
        "dd_quality": quality,
        "rounds": args.rounds,
        "repeats": args.repeats,
        "seed": args.seed,
        "overrides": args.set,
        "config": str(config_path("airl")),
        "provenance": provenance(started),
    }
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
