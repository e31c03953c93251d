"""The benchmark's methods by label, and one run of one: train in a target, evaluate during training.

:data:`METHODS` maps each label the benchmarks write ("AIRL", "ODIRL (paper)", ...) to its
algorithm and its overrides of the algorithm's ``zoo_configs`` entry; :func:`train_and_evaluate`
runs one of them on one seed (checkpointed, resumable) and returns its results.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
from typing import Any

import numpy as np

import odirl_envs
from sb3_odirl.benchmark.diagnostics import HARD_MAZE_ID, ExactMazeDD, dd_diagnostics, reward_grid

#: The demo's (and the benchmarks' default) target: the paper's own maze.
ENV_ID = "OdirlPointMaze-target-v1"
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
    # State-only imitation under a dynamics mismatch (sb3_odirl/i2l.py): AIRL against the learner's own
    # top-K trajectories, ranked by a Wasserstein critic against the demonstrations' states.
    "I2L": ("i2l", {}),
    # State alignment (sb3_odirl/sail.py; issue #41): a PPO with a Wasserstein state reward and a local-alignment loss.
    "SAIL": ("sail", {}),
    # Issue #42's screen: I2L with a random-network-distillation bonus on the generator's reward
    # (sb3_odirl/exploration.py; beta 2 from the screens on tuning seeds 100-103, docs/transfer-method.md).
    "I2L (exploration bonus)": ("i2l", {"exploration_bonus": {"beta": 2.0}}),
    # Issue #42's next candidate: explore until the surrogate buffer is expert-like to the critic, then imitate
    # it (I2L's gate_by_buffer_quality: the learned reward times w, the bonus times 1 - w).
    "I2L (quality-gated exploration)": ("i2l", {"exploration_bonus": {"beta": 2.0}, "gate_by_buffer_quality": True}),
    # The same with a state-only g(s) (the AIRL paper's condition for a reward that transfers; I2L's g is on (s, a)).
    "I2L (quality-gated exploration, state-only g)": (
        "i2l",
        {"exploration_bonus": {"beta": 2.0}, "gate_by_buffer_quality": True, "state_only": True},
    ),
    "I2L (quality-gated exploration, state-only g, reward re-trained)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration, state-only g)"},
    ),
    # The state-only gate without the comparison's BC start (the generator starts uncommitted to the source's
    # route): tuning seeds 104-109, 5 of 6 at the goal against 3 of 6 with the BC start.
    # Since 2026-12-22 this library's transfer method, sb3_odirl.SurrogateIRL, whose defaults are these settings
    # (the runs before it: "i2l" with exploration_bonus {beta 2}, gate_by_buffer_quality, state_only and
    # bc_pretrain_samples 0; the same model, zoo_configs/surrogate_irl.yml).
    "I2L (quality-gated exploration, state-only g, no BC start)": ("surrogate_irl", {}),
    "I2L (quality-gated exploration, state-only g, no BC start, reward re-trained)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration, state-only g, no BC start)"},
    ),
    # The same frozen g(s), a fresh PPO with the bonus: on report seeds 1-2 g(s) ranks the goal-reaching buffer
    # far above the parked episodes (reward_along_rollouts --buffer) and a plain fresh PPO still parks, as PPO
    # on the true reward does without the bonus (with it, 10 of 10).
    "I2L (quality-gated exploration, state-only g, reward re-trained with the bonus)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration, state-only g)", "exploration_bonus": {"beta": 2.0}},
    ),
    # The state-only gate with the buffer cloned into the policy after each round (w x 2,048 samples): report
    # seed 1's state-only run held five goal-reaching episodes (f about +1,000 each against -3,740 on its own
    # parked episode) and still parked, PPO's small steps never leaving the spot its reward ranks far lower.
    "I2L (quality-gated exploration, state-only g, buffer cloned)": (
        "i2l",
        {
            "exploration_bonus": {"beta": 2.0},
            "gate_by_buffer_quality": True,
            "state_only": True,
            "buffer_bc_samples": 2048,
        },
    ),
    "I2L (quality-gated exploration, state-only g, buffer cloned, reward re-trained)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration, state-only g, buffer cloned)"},
    ),
    # The oracle: PPO with the same settings on the target's ground-truth reward. How far the
    # generator gets in this budget when the reward is the task's own (no demonstrations).
    "PPO (ground truth)": ("ppo", {}),
    # The oracle with the exploration bonus of "I2L (exploration bonus)": the upper reference for a method
    # that explores (issue #42 asks for it beside the plain oracle).
    "PPO (ground truth, exploration bonus)": ("ppo", {"exploration_bonus": {"beta": 2.0}}),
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
    "I2L (reward re-trained)": ("retrain", {"reward_of": "I2L"}),
    "I2L (reward re-trained with the bonus)": ("retrain", {"reward_of": "I2L", "exploration_bonus": {"beta": 2.0}}),
    "I2L (exploration bonus, reward re-trained)": ("retrain", {"reward_of": "I2L (exploration bonus)"}),
    "I2L (quality-gated exploration, reward re-trained)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration)"},
    ),
    "I2L (quality-gated exploration, reward re-trained with the bonus)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration)", "exploration_bonus": {"beta": 2.0}},
    ),
    # The frozen state critic c(s') / mean_E c of I2L (expert states against the surrogate buffer's) as the
    # fresh PPO's whole reward, in place of the discriminator's g (issue #42: g(s, a) of the buffer-vs-policy
    # game rates the re-trained agent's corner above the goal; c compares states with the expert's).
    "I2L (critic re-trained)": ("retrain", {"reward_of": "I2L", "reward": "critic"}),
    "I2L (quality-gated exploration, critic re-trained)": (
        "retrain",
        {"reward_of": "I2L (quality-gated exploration)", "reward": "critic"},
    ),
    # The fresh PPO with the same bonus on top of the frozen reward: whether the reward is right and a plain
    # PPO only fails to find its optimum (the maze's trap, which stops the oracle too).
    "I2L (exploration bonus, reward re-trained with the bonus)": (
        "retrain",
        {"reward_of": "I2L (exploration bonus)", "exploration_bonus": {"beta": 2.0}},
    ),
}
#: What ``make demo`` runs: the baseline and the paper's form, one per core (``--methods`` adds others).
DEMO_METHODS = ("AIRL", "ODIRL (paper)")
#: The pairs whose runs also record the learned g(s) over the maze (the reward maps).
MAZE_PAIRS = ("OdirlPointMaze", "OdirlPointMazeHardExploration")


def sb3_default(cls: type, name: str) -> Any:
    """The default of the constructor argument ``name`` of ``cls`` (e.g. SB3's PPO ``n_steps``)."""
    import inspect

    return inspect.signature(cls.__init__).parameters[name].default


def settings_algo(algo: str) -> str:
    """The YAML file (``<algo>.yml``) a method's settings come from: PPO's for the oracle's relatives."""
    return "ppo" if algo in ("airl_on_source", "retrain") else algo


def settings_candidates(algo: str, conf_dir: str | os.PathLike | None = None) -> list[pathlib.Path]:
    """Where ``algo``'s settings are looked for, first first: ``<conf_dir>/<algo>.yml``, ``zoo_configs/<algo>.yml``."""
    from sb3_odirl.zoo.config import config_path

    return [*([] if conf_dir is None else [pathlib.Path(conf_dir) / f"{algo}.yml"]), config_path(algo)]


def settings_file(algo: str, env_id: str, conf_dir: str | os.PathLike | None = None) -> pathlib.Path | None:
    """The first of :func:`settings_candidates` with an entry for ``env_id``, or None."""
    import yaml

    for path in settings_candidates(algo, conf_dir):
        if path.is_file():
            with open(path) as f:
                if env_id in (yaml.safe_load(f) or {}):
                    return path
    return None


def has_settings(algo: str, env_id: str, conf_dir: str | os.PathLike | None = None) -> bool:
    """Whether ``algo`` has an entry for ``env_id`` (:func:`settings_file`)."""
    return settings_file(algo, env_id, conf_dir) is not None


def run_settings(
    algo: str, env_id: str, conf_dir: str | os.PathLike | None = None, n_timesteps: int | None = None
) -> tuple[int, str, dict[str, Any]]:
    """``(budget, policy, constructor kwargs)`` of ``algo`` (a :func:`settings_algo` name) in ``env_id``.

    The entry of :func:`settings_file`; for a user pair's env id without one, the class's defaults
    (``MlpPolicy``, no keyword arguments) with the budget ``n_timesteps``. ``n_timesteps`` also
    overrides an entry's budget.

    :raises ValueError: for an env id without an entry that is not a user pair's, or one without a
        budget, naming the files looked in and what to pass.
    """
    from sb3_odirl.zoo.config import load_hyperparams, split_run_keys

    path = settings_file(algo, env_id, conf_dir)
    if path is not None:  # as zoo.config.model_kwargs, with -n for an entry that has no budget
        run, kwargs = split_run_keys(load_hyperparams(algo, env_id, path))
        if "n_envs" in run:
            kwargs["n_envs"] = int(run["n_envs"])
        budget = n_timesteps or run.get("n_timesteps")
        if budget is None:
            raise ValueError(f"The entry for {env_id!r} in {path} has no n_timesteps: add one, or pass -n N.")
        return int(budget), run.get("policy", "MlpPolicy"), kwargs
    looked = " or ".join(str(p) for p in settings_candidates(algo, conf_dir))
    user_pair = env_id in odirl_envs.env_ids() and not odirl_envs.pair_of(env_id).builtin
    if not user_pair:
        raise ValueError(f"No settings for {env_id!r} in {looked}: add an entry for it (rl-zoo format).")
    if n_timesteps is None:
        raise ValueError(
            f"No settings for the user pair's {env_id!r} in {looked}, so no budget: pass -n N (the class's "
            f"defaults then run for N steps), or --conf-dir DIR with {algo}.yml keyed by {env_id!r}."
        )
    return int(n_timesteps), "MlpPolicy", {}


def plain_generator(policy: str, env: Any, seed: int, kwargs: dict[str, Any]) -> tuple[Any, int]:
    """The adversarial methods' generator alone (PPO, or ``generator_class``), and its steps per round.

    The same keys as the facades take: ``generator_class`` and ``generator_kwargs`` (e.g. a SAC
    generator's), ``gen_train_timesteps`` (default: one PPO rollout; 1,000 steps off-policy), so
    that one ``--set`` gives every method of a candidate the same generator.
    """
    from sb3_odirl.adversarial import default_round_steps, resolve_generator_class

    kwargs = {k: v for k, v in kwargs.items() if v is not None}  # None keeps SB3's default, as in the facades
    cls = resolve_generator_class(kwargs.pop("generator_class", "PPO"))
    round_steps = kwargs.pop("gen_train_timesteps", None)
    kwargs.update(kwargs.pop("generator_kwargs", None) or {})
    model = cls(policy, env, seed=seed, **kwargs)
    return model, int(default_round_steps(model) if round_steps is None else round_steps)


def normalized_returns(env: Any, kwargs: dict[str, Any]) -> Any:
    """``env``, in SB3's reward-only ``VecNormalize`` if ``kwargs`` (popped) has ``normalize_policy_reward``.

    The facades' option for the plain-PPO generators: the same scaling by the running std of the
    discounted return (:class:`~sb3_odirl.callbacks.ReturnNormalizingCallback`), done by SB3's own
    wrapper where the reward is the env's; observations stay raw.
    """
    from sb3_odirl.callbacks import with_return_normalized_rewards

    if not kwargs.pop("normalize_policy_reward", False):
        return env
    return with_return_normalized_rewards(env, kwargs.get("gamma"))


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
    conf_dir: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Train one method in ``env_id`` (a target); evaluate it there ``n_evals`` times during training.

    The evaluations run the registered ``env_id`` as it is: settings' ``env_kwargs`` (e.g. a fixed
    horizon for training) change the envs the method trains in, never the task it is scored on.
    Where they are given, each point is also evaluated in the env as trained (``as_trained`` in the
    history; on Ant: without the health check's termination, as imitation's seals/Ant scores), a
    diagnostic that tells a lost skill from an episode the registered env ends early.

    Runs in a worker. On the maze it also records the learned g(s) over the maze and
    the DD diagnostics; with ``exact_dd`` (a diagnostic, not a method: it needs both
    domains' simulators), ODIRL's estimated DD is replaced by :class:`ExactMazeDD`.

    With ``checkpoint_dir``, the run is checkpointed there at every evaluation point
    (:func:`checkpoint_for`) and, if a checkpoint of the same run and settings is there,
    resumed from it: the evaluations made before are kept as they were, and ``resumed``
    lists the target steps (and demonstration samples for BC) each resume started from.

    The settings are the YAML entries of :func:`run_settings`: ``conf_dir``'s ``<algo>.yml``, else
    ``zoo_configs/``'s; a user pair's env id without an entry runs with the class's defaults.
    """
    import torch as th
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_odirl import BC, ODIRL, SAIL
    from sb3_odirl.adversarial import with_normalized_features
    from sb3_odirl.benchmark.evaluation import evaluate
    from sb3_odirl.reward_env import learned_reward_env
    from sb3_odirl.transfer import AIRLOnSource
    from sb3_odirl.zoo.config import evaluate_expressions
    from sb3_odirl.zoo.integration import OUR_ALGOS

    th.set_num_threads(1)
    algo, method_overrides = METHODS[label]
    pair_name = odirl_envs.pair_of(env_id).name
    maze = pair_name in MAZE_PAIRS
    if exact_dd and env_id != HARD_MAZE_ID:
        raise ValueError(f"exact_dd replays transitions in {HARD_MAZE_ID} only, not in {env_id}.")
    budget, policy, kwargs = run_settings(settings_algo(algo), env_id, conf_dir, n_timesteps)
    kwargs.update({k: v for k, v in method_overrides.items()})
    kwargs.update(evaluate_expressions(overrides or {}))  # --set policy_kwargs="dict(...)" as in a YAML file
    if kwargs.get("alpha", 0) is None:
        kwargs.pop("alpha")
    trained_env_kwargs = kwargs.get("env_kwargs") or None  # for the "as trained" evaluation
    settings = {"algo": algo, "kwargs": json.loads(json.dumps(kwargs, sort_keys=True, default=repr)), "budget": budget}
    if kwargs.get("demonstrations") in ("source", "target"):  # which of the pair's bundled sets
        kwargs["demonstrations"] = odirl_envs.load_demonstrations(env_id, kwargs["demonstrations"])
    started = time.time()
    if algo in ("ppo", "retrain", "airl_on_source") and kwargs.pop("normalize_policy_features", False):
        # The facades' option, for the plain-PPO generators too (one --set for every method of a candidate).
        kwargs["policy_kwargs"] = with_normalized_features(kwargs.get("policy_kwargs"))
    if algo == "ppo":
        env = make_vec_env(env_id, n_envs=kwargs.pop("n_envs", 1), seed=seed, env_kwargs=kwargs.pop("env_kwargs", None))
        from sb3_odirl.exploration import with_exploration_bonus  # the oracle with a bonus, the reference

        env = with_exploration_bonus(env, kwargs.pop("exploration_bonus", None), seed)
        model, per_round = plain_generator(policy, normalized_returns(env, kwargs), seed, kwargs)
    elif algo == "bc":
        model = BC(policy, env_id, seed=seed, **kwargs)
        per_round = model.batch_size
    elif algo == "retrain":
        reward_of = kwargs.pop("reward_of")
        learned = load_run_model(find_run_model_dir(out_dir, reward_of, seed), reward_of, seed, label)
        n_envs, env_kwargs = kwargs.pop("n_envs", 1), kwargs.pop("env_kwargs", None)  # None: the learned model's
        which = kwargs.pop("reward", "discriminator")  # "critic": I2L's state critic, frozen, as the reward
        env = learned_reward_env(learned, env_id, reward=which, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs)
        from sb3_odirl.exploration import with_exploration_bonus  # a re-training that explores as the method did

        env = with_exploration_bonus(env, kwargs.pop("exploration_bonus", None), seed)
        model, per_round = plain_generator(policy, normalized_returns(env, kwargs), seed, kwargs)
    elif algo == "airl_on_source":  # the target generator is the PPO oracle's; the source AIRL is airl.yml's
        pair = odirl_envs.pair_of(env_id)
        multiplier = kwargs.pop("update_multiplier", 1)
        ppo_kwargs = kwargs
        per_round = ppo_kwargs.get("n_steps", sb3_default(PPO, "n_steps")) * ppo_kwargs.get("n_envs", 1)
        source_steps = (budget // per_round * per_round) // pair.source_ratio  # what ODIRL takes for this budget
        model = AIRLOnSource(
            policy,
            env_id,
            source_steps=int(source_steps),
            update_multiplier=pair.source_ratio if multiplier == "r" else int(multiplier),
            airl_kwargs=run_settings("airl", pair.source_id, conf_dir, budget)[2],
            ppo_kwargs=ppo_kwargs,
            seed=seed,
        )
    elif algo == "sail":
        model = SAIL(policy, env_id, seed=seed, **kwargs)
        per_round = model.n_steps * model.n_envs
    else:
        critic_reward = kwargs.pop("critic_reward", None)
        model = OUR_ALGOS[algo](policy, env_id, seed=seed, **kwargs)  # the adversarial facades
        if critic_reward is not None:  # #42's screen: I2L's critic c(s') in the generator's reward
            from sb3_odirl.critic_reward import CriticStateReward

            if model.vec_normalize is not None or not hasattr(model, "critic"):
                raise ValueError("critic_reward needs a method with a state critic (I2L) and no VecNormalize")
            model.trainer.venv_train = CriticStateReward(
                model.trainer.venv_train, model.critic, seed=seed, **critic_reward
            )
            model.generator.set_env(model.trainer.venv_train)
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
            (point - done) * per_round, **({"reset_num_timesteps": False} if algo in ("ppo", "retrain", "sail") else {})
        )
        done = point
        result = evaluate(model, env_id, n_episodes)
        step = {"demonstration_samples": model.samples_seen} if algo == "bc" else {}
        disc = {"disc": dict(model.disc_stats)} if getattr(model, "disc_stats", None) else {}  # the game's balance
        disc.update(surrogate_stats(model))
        as_trained = {}
        if trained_env_kwargs is not None:
            as_trained = {"as_trained": evaluate(model, env_id, n_episodes, env_kwargs=trained_env_kwargs).summary()}
        history.append({"target_steps": model.num_timesteps, **step, **result.summary(), **as_trained, **disc})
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


def surrogate_stats(model: Any) -> dict[str, Any]:
    """What a surrogate-demonstration method's buffer holds now: ``{"surrogate": {...}}``, or ``{}`` without one.

    The buffer's quality to the critic (``SurrogateDemonstrations.quality``), the gate's imitation weight,
    and the buffer episodes' returns under the env's own reward (a diagnostic only: the method never sees
    that reward), best first, which say whether the buffer holds a way to the goal or parked episodes.
    """
    surrogate = getattr(model, "surrogate", None)
    if surrogate is None:
        return {}
    returns = sorted((float(np.sum(t.rews)) for t in surrogate.buffer.trajectories if hasattr(t, "rews")), reverse=True)
    return {
        "surrogate": {
            "quality": surrogate.quality(),
            "imitation_weight": float(getattr(model.trainer, "imitation_weight", 1.0)),
            "buffer_returns": [round(r, 2) for r in returns],
        }
    }


def file_tag(label: str) -> str:
    """A method label as it appears in model and checkpoint names: spaces to ``_``, no parentheses."""
    return label.replace(" ", "_").replace("(", "").replace(")", "")


def run_model_path(models_dir: str | os.PathLike, label: str, seed: int) -> pathlib.Path:
    """Where :func:`train_and_evaluate` saves the model of one run."""
    return pathlib.Path(models_dir) / f"{file_tag(label)}_seed{seed}.zip"


def repository_models_dir(models_dir: str | os.PathLike) -> pathlib.Path | None:
    """For a storage folder ``<x>/runs/models/<folder>``, the repository's ``<x>/benchmarks/models/<folder>``.

    Where the models a committed result re-reads stay (a reward re-training's, a reward map's), while
    new runs write theirs to ``runs/``; None for any other folder.
    """
    parts = pathlib.Path(models_dir).parts
    for i in range(len(parts) - 1):
        if parts[i : i + 2] == ("runs", "models"):
            return pathlib.Path(*parts[:i], "benchmarks", "models", *parts[i + 2 :])
    return None


def find_run_model_dir(models_dir: str | os.PathLike, label: str, seed: int) -> pathlib.Path:
    """``models_dir`` if the run's model is there, else :func:`repository_models_dir` if it is there, else the first."""
    other = repository_models_dir(models_dir)
    if run_model_path(models_dir, label, seed).is_file() or other is None:
        return pathlib.Path(models_dir)
    return other if run_model_path(other, label, seed).is_file() else pathlib.Path(models_dir)


def load_run_model(models_dir: str | os.PathLike, label: str, seed: int, needed_by: str) -> Any:
    """The saved model of the run ``label`` / ``seed`` in ``models_dir``, loaded with its method's class.

    The adversarial methods load as their facades, the oracle and the reward re-trainings as SB3's
    PPO; ``needed_by`` names the caller in the error when the model is missing.
    """
    from stable_baselines3 import PPO

    from sb3_odirl.zoo.integration import OUR_ALGOS

    classes = {**OUR_ALGOS, "ppo": PPO, "retrain": PPO}
    algo = METHODS[label][0]
    if algo not in classes:
        raise ValueError(
            f"{needed_by} needs a saved model of {label!r}, which has none to load here: pick an adversarial "
            "method, the PPO oracle or a reward re-training."
        )
    path = run_model_path(models_dir, label, seed)
    if not path.is_file():
        raise FileNotFoundError(
            f"{needed_by} needs the saved model of the run {label!r} seed {seed}, but {path} is missing: "
            f"run {label!r} seed {seed} in the same benchmark folder first."
        )
    return classes[algo].load(path)


def checkpoint_for(
    checkpoint_dir: str | os.PathLike, label: str, seed: int, env_id: str, settings: dict[str, Any]
) -> Any:
    """The :class:`~sb3_odirl.benchmark.checkpoint.RunCheckpoint` of one run (method, seed, env)."""
    from sb3_odirl.benchmark.checkpoint import RunCheckpoint

    name = f"{file_tag(env_id)}_{file_tag(label)}_seed{seed}"
    return RunCheckpoint(pathlib.Path(checkpoint_dir) / name, settings)
