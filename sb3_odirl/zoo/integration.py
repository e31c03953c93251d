"""rl-baselines3-zoo integration: our algorithms in rl_zoo3's own train, enjoy and optimize.

rl_zoo3 2.2.1 fixes its ``--algo`` choices when it builds its parser, from the
``ALGOS`` dict that ``rl_zoo3``, ``rl_zoo3.train``, ``rl_zoo3.exp_manager`` and
``rl_zoo3.enjoy`` share; registering into it before calling ``rl_zoo3.train.train()``
makes ``--algo odirl`` a zoo algorithm like any other. Our YAML files use one key
rl_zoo3 does not know, ``inherit``; :func:`resolved_config` merges it away and checks
every key against the algorithm before the zoo sees the file.
"""

from __future__ import annotations

import difflib
import inspect
import pathlib
import tempfile
from typing import Any

import yaml
from stable_baselines3 import PPO

from sb3_odirl.baselines import AIRL, GAIL
from sb3_odirl.dynail import DYNAIL
from sb3_odirl.i2l import I2L
from sb3_odirl.odirl import CORRECTIONS, ODIRL
from sb3_odirl.sail import SAIL
from sb3_odirl.surrogate_irl import SurrogateIRL
from sb3_odirl.zoo.config import INHERIT_KEY, config_path, load_hyperparams

#: Our algorithms, by zoo name.
# SAIL is a PPO subclass (sb3_odirl/sail.py); rl-zoo's PPO sampler tunes its generator.
OUR_ALGOS: dict[str, type] = {
    "odirl": ODIRL,
    "airl": AIRL,
    "gail": GAIL,
    "dynail": DYNAIL,
    "i2l": I2L,
    "sail": SAIL,
    "surrogate_irl": SurrogateIRL,
}
#: Keys rl_zoo3's ExperimentManager consumes itself (exp_manager._preprocess_hyperparams).
ZOO_KEYS = frozenset(
    {
        "n_timesteps",
        "policy",
        "n_envs",
        "normalize",
        "normalize_kwargs",
        "frame_stack",
        "env_wrapper",
        "vec_env_wrapper",
        "callback",
        "monitor_kwargs",
        "noise_type",
        "noise_std",
    }
)
REQUIRED_KEYS = ("n_timesteps", "policy")
#: The envs' ``gym.make`` keyword arguments: rl_zoo3 takes them on its command line only (``--env-kwargs``),
#: so :func:`zoo_argv` passes an entry's there; our algorithms also get them, for the envs they make.
ENV_KWARGS_KEY = "env_kwargs"


#: Our facades' option for the policy's observation normalization. SB3's PPO has no such argument, but the
#: zoo's ``ppo`` (the oracle) shares the generator's entry, so :func:`resolved_config` gives it the same
#: features extractor (imitation's ``NormalizeFeaturesExtractor``, a ``RunningNorm``) through ``policy_kwargs``.
FEATURES_KEY = "normalize_policy_features"
#: Our facades' option for the generator's reward scaling by its return's std: for the zoo's ``ppo``,
#: :func:`resolved_config` turns it into rl-zoo's own ``normalize`` of the reward only (SB3's VecNormalize,
#: with the entry's gamma), which scales the true reward the same way.
RETURN_NORM_KEY = "normalize_policy_reward"


class ConfigError(ValueError):
    """A hyperparameter file entry rl_zoo3 would mis-run; the message names the key and the file."""


def constructor_params(cls: type) -> set[str]:
    """Keyword arguments ``cls(...)`` accepts, following ``**kwargs`` up its bases."""
    names: set[str] = set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = inspect.signature(init).parameters
        names |= {n for n, p in params.items() if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and n != "self"}
        if not any(p.kind == p.VAR_KEYWORD for p in params.values()):
            break
    return names


def check_entry(params: dict[str, Any], cls: type, path: pathlib.Path, env_id: str) -> None:
    """Raise :class:`ConfigError` for a missing required key, an unknown key, or an unsupported setting."""
    where = f"{path}, entry {env_id!r}"
    for key in REQUIRED_KEYS:
        if key not in params:
            raise ConfigError(f"{where}: missing required key {key!r}.")
    known = constructor_params(cls) | ZOO_KEYS | {ENV_KWARGS_KEY, FEATURES_KEY, RETURN_NORM_KEY}
    for key in params:
        if key not in known:
            close = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"{where}: unknown key {key!r} for {cls.__name__}.{hint}")


def policy_kwargs_with_normalized_features(policy_kwargs: Any, path: pathlib.Path, env_id: str) -> str:
    """An rl-zoo ``policy_kwargs`` expression with imitation's ``NormalizeFeaturesExtractor`` added.

    The zoo evaluates the expression in ``rl_zoo3.exp_manager``'s namespace, where :func:`register`
    puts the class (rl_zoo3 has no other way to name a class in a YAML file).
    """
    if policy_kwargs is not None and not isinstance(policy_kwargs, str):
        raise ConfigError(f"{path}, entry {env_id!r}: policy_kwargs must be an rl-zoo expression string here.")
    if policy_kwargs is not None and "features_extractor_class" in policy_kwargs:
        raise ConfigError(
            f"{path}, entry {env_id!r}: {FEATURES_KEY}: true sets the policy's features extractor, but "
            "policy_kwargs already names one; use one or the other."
        )
    return f"dict(**{policy_kwargs or 'dict()'}, features_extractor_class=NormalizeFeaturesExtractor)"


def resolved_config(algo: str, env_id: str, conf_file: str | None = None) -> pathlib.Path:
    """A flat rl-zoo YAML file for ``algo`` on ``env_id``: ``inherit`` merged, keys checked.

    :param conf_file: the user's ``--conf-file``; default ``zoo_configs/<algo>.yml``.
    """
    path = pathlib.Path(conf_file) if conf_file else config_path(algo)
    try:
        params = load_hyperparams(algo, env_id, path, evaluate=False)
    except (FileNotFoundError, KeyError) as e:
        raise ConfigError(f"{e.args[0]} (--algo {algo})") from None
    params.pop(INHERIT_KEY, None)
    cls = OUR_ALGOS.get(algo, PPO if algo == "ppo" else None)
    if cls is not None:
        check_entry(params, cls, path, env_id)
    if algo not in OUR_ALGOS:  # SB3's own algorithms take no env_kwargs; the zoo gets them from zoo_argv
        params.pop(ENV_KWARGS_KEY, None)
        if params.pop(FEATURES_KEY, False):
            params["policy_kwargs"] = policy_kwargs_with_normalized_features(params.get("policy_kwargs"), path, env_id)
        if params.pop(RETURN_NORM_KEY, False):
            if params.get("normalize"):
                raise ConfigError(
                    f"{path}, entry {env_id!r}: {RETURN_NORM_KEY}: true is rl-zoo's normalize of the reward only, but "
                    "the entry has normalize too; use one or the other."
                )
            params["normalize"] = "{'norm_obs': False, 'norm_reward': True}"
    out = pathlib.Path(tempfile.mkdtemp(prefix="sb3_odirl_zoo_")) / f"{algo}.yml"
    out.write_text(yaml.safe_dump({env_id: params}, sort_keys=True))
    return out


def sample_adversarial_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna sampler for AIRL/GAIL: rl-zoo's PPO sampler for the generator, plus the discriminator."""
    from rl_zoo3.hyperparams_opt import sample_ppo_params

    params = sample_ppo_params(trial, n_actions, n_envs, additional_args)
    params["disc_learning_rate"] = trial.suggest_float("disc_learning_rate", 1e-5, 1e-2, log=True)
    params["n_disc_updates_per_round"] = trial.suggest_categorical("n_disc_updates_per_round", [1, 2, 4, 8, 16])
    return params


def sample_odirl_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna sampler for ODIRL: AIRL's, plus alpha, the correction and the source ratio."""
    params = sample_adversarial_params(trial, n_actions, n_envs, additional_args)
    params["alpha"] = trial.suggest_float("alpha", 0.1, 100.0, log=True)
    params["correction"] = trial.suggest_categorical("correction", list(CORRECTIONS))
    params["source_ratio"] = trial.suggest_categorical("source_ratio", [10, 30, 100])
    updates = [5, 10, 20, 50, 100]  # 20: the paper's code's rate for 2048-step rounds
    params["classifier_updates_per_round"] = trial.suggest_categorical("classifier_updates_per_round", updates)
    return params


def sample_dynail_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna sampler for DYNAIL: AIRL's, plus eta (its scripts: 64 and 256)."""
    params = sample_adversarial_params(trial, n_actions, n_envs, additional_args)
    params["eta"] = trial.suggest_float("eta", 0.01, 512.0, log=True)
    return params


def sample_i2l_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna sampler for I2L: AIRL's, plus the buffer's size K and its re-scoring interval (I2L: 5 and 5)."""
    params = sample_adversarial_params(trial, n_actions, n_envs, additional_args)
    params["buffer_size"] = trial.suggest_categorical("buffer_size", [1, 3, 5, 10, 20])
    params["rescore_interval"] = trial.suggest_categorical("rescore_interval", [1, 5, 20])
    return params


def register() -> None:
    """Make our algorithms (:data:`OUR_ALGOS`) zoo algorithms, with their Optuna samplers (idempotent)."""
    import rl_zoo3
    import rl_zoo3.exp_manager
    from imitation.policies.base import NormalizeFeaturesExtractor
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER

    for name, cls in OUR_ALGOS.items():
        rl_zoo3.ALGOS[name] = cls  # the one dict that train, exp_manager and enjoy import
    # The name policy_kwargs_with_normalized_features writes: exp_manager evals policy_kwargs in its globals.
    rl_zoo3.exp_manager.NormalizeFeaturesExtractor = NormalizeFeaturesExtractor  # type: ignore[attr-defined]
    HYPERPARAMS_SAMPLER["odirl"] = sample_odirl_params
    HYPERPARAMS_SAMPLER["airl"] = sample_adversarial_params
    HYPERPARAMS_SAMPLER["gail"] = sample_adversarial_params
    HYPERPARAMS_SAMPLER["dynail"] = sample_dynail_params
    HYPERPARAMS_SAMPLER["i2l"] = sample_i2l_params
    HYPERPARAMS_SAMPLER["surrogate_irl"] = sample_i2l_params
    HYPERPARAMS_SAMPLER["sail"] = HYPERPARAMS_SAMPLER["ppo"]


def _arg(argv: list[str], *names: str) -> str | None:
    for i, a in enumerate(argv):
        for name in names:
            if a == name and i + 1 < len(argv):
                return argv[i + 1]
            if a.startswith(name + "="):
                return a.split("=", 1)[1]
    return None


def zoo_argv(argv: list[str]) -> list[str]:
    """The user's zoo arguments, with ``--conf-file`` pointing at the resolved, checked file."""
    algo, env_id = _arg(argv, "--algo") or "ppo", _arg(argv, "--env")
    if env_id is None or (algo not in OUR_ALGOS and algo != "ppo"):
        return argv
    conf = _arg(argv, "--conf-file", "-conf", "--conf")
    if conf is None and algo == "ppo" and not config_path("ppo").is_file():
        return argv
    resolved = str(resolved_config(algo, env_id, conf))
    env_kwargs = load_hyperparams(algo, env_id, pathlib.Path(conf) if conf else None, evaluate=False).get(
        ENV_KWARGS_KEY
    )
    if env_kwargs and _arg(argv, "--env-kwargs") is not None:
        raise ConfigError(
            f"env_kwargs are set both in the {algo} entry for {env_id!r} and by --env-kwargs; set them in one place."
        )
    rest, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a in ("--conf-file", "-conf", "--conf"):
            skip = True
            continue
        if a.startswith(("--conf-file=", "-conf=", "--conf=")):
            continue
        rest.append(a)
    extra = ["--env-kwargs", *(f"{k}:{v!r}" for k, v in env_kwargs.items())] if env_kwargs else []
    return [*rest, "--conf-file", resolved, *extra]
