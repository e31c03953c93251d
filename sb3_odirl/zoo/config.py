"""Read rl-zoo-style hyperparameter files from ``zoo_configs/`` (the one home of every hyperparameter).

The files live in the checkout's top-level ``zoo_configs/``; ``sb3_odirl/zoo_configs`` is a
symbolic link to it, which a build follows, so a wheel carries the files as package data
(``setup.cfg``). :func:`config_dir` finds them through :mod:`importlib.resources` next to
whichever ``sb3_odirl`` was imported: an installed wheel's, an editable install's checkout,
or a checkout on ``sys.path``.
"""

from __future__ import annotations

import importlib.resources
import pathlib
from typing import Any

import torch as th
import yaml

#: The folder of package data, inside ``sb3_odirl``, that holds the ``<algo>.yml`` files.
CONFIG_FOLDER = "zoo_configs"

# Keys whose string values rl_zoo3 evaluates as Python expressions (exp_manager.py).
_EVALUATED_KEYS = ("policy_kwargs", "replay_buffer_kwargs", "classifier_kwargs", "reward_net_kwargs")
#: Our own key: take another algorithm's entry for the same env id, then override it.
INHERIT_KEY = "inherit"
# Keys that describe the run rather than the algorithm's constructor.
RUN_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_wrapper", "frame_stack")


def config_dir() -> pathlib.Path:
    """The folder that holds the bundled ``<algo>.yml`` files, keyed by env id.

    :raises FileNotFoundError: when the package has no such folder (installed zipped, or
        a checkout whose ``sb3_odirl/zoo_configs`` link is missing).
    """
    folder = importlib.resources.files("sb3_odirl") / CONFIG_FOLDER
    if not isinstance(folder, pathlib.Path) or not folder.is_dir():
        raise FileNotFoundError(
            f"No hyperparameter folder {folder} in the installed sb3_odirl (a checkout needs the "
            "symlink sb3_odirl/zoo_configs -> ../zoo_configs; a zipped install is not supported)."
        )
    return folder


def config_path(algo: str) -> pathlib.Path:
    """Path of the bundled YAML file of ``algo`` (e.g. ``"sac"``)."""
    return config_dir() / f"{algo}.yml"


def load_hyperparams(
    algo: str, env_id: str, path: str | pathlib.Path | None = None, evaluate: bool = True
) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id``, ``inherit`` resolved, rl-zoo's expressions evaluated.

    :param algo: algorithm name, the file's stem.
    :param env_id: the key in the file.
    :param path: another YAML file to read instead of ``zoo_configs/<algo>.yml``.
    :param evaluate: evaluate rl-zoo's string expressions (``policy_kwargs``); False keeps
        them as strings, as rl_zoo3 expects them in a config file.
    :raises FileNotFoundError: when the file does not exist.
    :raises KeyError: naming the file and its keys when ``env_id`` has no entry.
    """
    path = pathlib.Path(path) if path is not None else config_path(algo)
    if not path.is_file():
        raise FileNotFoundError(f"No hyperparameter file {path}.")
    with open(path) as f:
        table = yaml.safe_load(f) or {}
    if env_id not in table:
        raise KeyError(f"{path} has no entry for {env_id!r}; its entries: {', '.join(table)}.")
    params = dict(table[env_id])
    parent = params.pop(INHERIT_KEY, None)
    if parent is not None:
        params = {**load_hyperparams(parent, env_id, path.with_name(f"{parent}.yml"), evaluate), **params}
    return evaluate_expressions(params) if evaluate else params


def evaluate_expressions(params: dict[str, Any]) -> dict[str, Any]:
    """``params`` with rl-zoo's string expressions evaluated (``policy_kwargs: "dict(net_arch=[64])"``).

    Same convention as rl_zoo3: these keys may hold Python expressions such as
    ``"dict(net_arch=[256, 256], activation_fn=nn.Tanh)"``; only ``dict``, ``nn`` and ``th`` are in scope.
    """
    params = dict(params)
    for key in _EVALUATED_KEYS:
        if isinstance(params.get(key), str):
            params[key] = eval(params[key], {"__builtins__": {}}, {"dict": dict, "nn": th.nn, "th": th})
    return params


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings of a ``--set`` option as a dict of YAML values.

    The values are read as a YAML file's would be, so rl-zoo's string expressions stay strings
    (``policy_kwargs=dict(net_arch=[64])``); :func:`evaluate_expressions` turns them into objects.

    :raises ValueError: naming the item when one has no ``=``.
    """
    overrides = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(
                f"--set takes KEY=VALUE items; got {item!r} (e.g. n_steps=512 'policy_kwargs=dict(net_arch=[64])')"
            )
        overrides[key] = yaml.safe_load(value)
    return overrides


def model_kwargs(algo: str, env_id: str, path: str | pathlib.Path | None = None) -> tuple[int, str, dict[str, Any]]:
    """``(n_timesteps, policy, constructor kwargs)`` of one of our algorithms from its YAML entry."""
    run, kwargs = split_run_keys(load_hyperparams(algo, env_id, path))
    if "n_envs" in run:
        kwargs["n_envs"] = int(run["n_envs"])
    return int(run["n_timesteps"]), run.get("policy", "MlpPolicy"), kwargs


def split_run_keys(params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split hyperparameters into (run settings, constructor kwargs)."""
    run = {k: params[k] for k in RUN_KEYS if k in params}
    kwargs = {k: v for k, v in params.items() if k not in RUN_KEYS}
    return run, kwargs
