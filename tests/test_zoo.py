"""Our algorithms through rl_zoo3's own train, enjoy and optimize (subprocesses, tiny budgets)."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest
import torch as th
import yaml

from sb3_odirl.zoo.integration import ConfigError, constructor_params, resolved_config, zoo_argv

MAZE = "OdirlPointMazeHardExploration-target-v0"
#: Tiny overrides through rl-zoo's own -params flag.
TINY = ["n_steps:64", "n_envs:2", "batch_size:64", "n_epochs:1", "demo_batch_size:128"]
TINY_ODIRL = ["classifier_updates_per_round:2", "dd_warmup_updates:1", "dd_warmup_source:1"]


def zoo(module: str, *args: str, timeout: int = 300) -> str:
    out = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out.stdout


def zoo_train(algo: str, *args: str, timeout: int = 300) -> str:
    return zoo("sb3_odirl.train", "--algo", algo, "--env", MAZE, *args, timeout=timeout)


def zoo_enjoy(algo: str, logs, *args: str) -> str:
    return zoo("sb3_odirl.enjoy", "--algo", algo, "--env", MAZE, "-f", str(logs), "-n", "300", "--no-render", *args)


@pytest.mark.parametrize("algo", ["odirl", "airl", "gail"])
def test_zoo_train_then_enjoy_then_continue(algo, tmp_path):
    logs = tmp_path / "logs"
    params = TINY + (TINY_ODIRL if algo == "odirl" else [])
    flags = "-n 512 --seed 3 --eval-freq 256 --eval-episodes 1 --save-freq 256".split()
    zoo_train(algo, *flags, "--log-folder", str(logs), "-tb", str(tmp_path / "tb"), "-params", *params)
    run = logs / algo / f"{MAZE}_1"
    assert (run / f"{MAZE}.zip").is_file() and (run / "rl_model_512_steps.zip").is_file()
    config = dict(yaml.load((run / MAZE / "config.yml").read_text(), Loader=yaml.UnsafeLoader))  # zoo's OrderedDict
    assert config["n_steps"] == 64 and config["gamma"] == 0.995  # the YAML's, with -params applied
    if algo == "odirl":
        assert config["alpha"] == 100.0 and config["source_ratio"] == 30
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [256, 512]
    assert np.all(evaluations["results"] < 0)  # ground truth: minus the distance to the goal
    assert list((tmp_path / "tb").rglob("events.out.tfevents*"))
    out = zoo_enjoy(algo, logs, "--deterministic")
    assert "Mean reward" in out
    zoo_train(algo, "-n", "256", "--log-folder", str(logs), "-i", str(run / f"{MAZE}.zip"), "-params", *params)
    from sb3_odirl.zoo.integration import OUR_ALGOS

    continued = OUR_ALGOS[algo].load(logs / algo / f"{MAZE}_2" / f"{MAZE}.zip")
    assert continued.num_timesteps == 768


def test_zoo_optimize_two_trials_with_shared_storage(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    # --seed also seeds the sampler: the same two trials every run.
    flags = "-n 256 --seed 0 -optimize --n-trials 2 --n-jobs 1 --sampler random --pruner none --eval-episodes 1".split()
    out = zoo_train("odirl", *flags, "--log-folder", str(tmp_path), "--storage", storage, "--study-name", "odirl-test",
                    "-params", *TINY, *TINY_ODIRL, timeout=600)  # fmt: skip
    assert re.search(r"Number of finished trials:\s+2", out)
    import optuna

    study = optuna.load_study(study_name="odirl-test", storage=storage)
    assert len(study.trials) == 2
    assert {"alpha", "correction", "source_ratio"} <= set(study.trials[0].params)


def test_yaml_errors_name_the_key_and_the_file(tmp_path):
    bad = tmp_path / "odirl.yml"
    bad.write_text(yaml.safe_dump({MAZE: {"inherit": "airl", "alhpa": 3.0}}))
    (tmp_path / "airl.yml").write_text((resolved_config("airl", MAZE)).read_text())
    with pytest.raises(ConfigError, match=rf"{bad}.*unknown key 'alhpa' for ODIRL\. Did you mean 'alpha'\?"):
        resolved_config("odirl", MAZE, str(bad))
    bad.write_text(yaml.safe_dump({MAZE: {"policy": "MlpPolicy", "alpha": 1.0}}))
    with pytest.raises(ConfigError, match=rf"{bad}.*missing required key 'n_timesteps'"):
        resolved_config("odirl", MAZE, str(bad))
    bad.write_text(yaml.safe_dump({MAZE: {"n_timesteps": 10, "policy": "MlpPolicy", "n_env": 2}}))
    with pytest.raises(ConfigError, match=r"unknown key 'n_env' for ODIRL\. Did you mean 'n_envs'"):
        resolved_config("odirl", MAZE, str(bad))
    with pytest.raises(ConfigError, match="has no entry for 'OdirlHopper-target-v0'"):
        resolved_config("odirl", "OdirlHopper-target-v0")
    # And through the command line: a clear message, no traceback.
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_odirl.train",
            "--algo",
            "odirl",
            "--env",
            MAZE,
            "--conf-file",
            str(tmp_path / "odirl.yml"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0 and "unknown key 'n_env'" in out.stderr
    assert "Traceback" not in out.stderr


def test_every_shipped_config_entry_is_valid():
    """Every method's entry resolves, and every method on an env id trains the same generator."""
    from sb3_odirl.zoo.config import load_hyperparams

    for env_id in ("OdirlPointMazeHardExploration-target-v0", "OdirlHalfCheetah-target-v0", "OdirlAnt-target-v0"):
        generator = load_hyperparams("generator", env_id, evaluate=False)
        for algo in ("odirl", "airl", "gail", "ppo"):
            resolved = yaml.safe_load(resolved_config(algo, env_id).read_text())[env_id]
            assert "inherit" not in resolved
            for key in ("gamma", "n_steps", "learning_rate", "n_timesteps"):
                assert resolved[key] == generator[key], (algo, env_id, key)
    for env_id in ("OdirlHalfCheetah-target-v0", "OdirlAnt-target-v0"):  # (the maze's BC starts at log_std 0)
        bc, generator = (load_hyperparams(algo, env_id, evaluate=False) for algo in ("bc", "generator"))
        for key in ("policy_kwargs", "normalize_policy_features"):  # BC clones into the generator's policy
            assert bc.get(key) == generator.get(key), ("bc", env_id, key)
    # the paper's code's gamma where no tuning replaced it (Ant's generator is rl-zoo's Ant PPO, gamma 0.99)
    assert load_hyperparams("generator", "OdirlPointMazeHardExploration-target-v0", evaluate=False)["gamma"] == 0.995


def test_argv_gets_the_resolved_conf_file():
    args = zoo_argv(["--algo", "odirl", "--env", MAZE, "-n", "10"])
    assert args[:4] == ["--algo", "odirl", "--env", MAZE] and args[-2] == "--conf-file"
    assert "inherit" not in open(args[-1]).read()
    assert zoo_argv(["--algo", "sac", "--env", "Pendulum-v1"]) == ["--algo", "sac", "--env", "Pendulum-v1"]
    assert {"alpha", "source_ratio", "n_steps", "demo_batch_size", "seed"} <= constructor_params(
        __import__("sb3_odirl").ODIRL
    )


def test_zoo_normalize_true_saves_and_reuses_the_statistics(tmp_path):
    logs = tmp_path / "logs"
    zoo_train(
        "odirl", "-n", "256", "--seed", "1", "--log-folder", str(logs), "-params", *TINY, *TINY_ODIRL, "normalize:True"
    )
    run = logs / "odirl" / f"{MAZE}_1"
    import pickle

    with open(run / MAZE / "vecnormalize.pkl", "rb") as f:  # what VecNormalize.load reads back
        norm = pickle.load(f)
    assert norm.obs_rms.count >= 256 and np.all(norm.obs_rms.var > 0)  # the run's observations, all 256
    out = zoo_enjoy("odirl", logs)
    assert "Mean reward" in out


def test_zoo_yaml_key_selects_the_dd_estimator(tmp_path):
    logs = tmp_path / "logs"
    params = [*TINY, *TINY_ODIRL, "dd_estimator:'replay'"]
    zoo_train("odirl", "-n", "128", "--seed", "0", "--log-folder", str(logs), "-params", *params)
    from sb3_odirl import ODIRL

    model = ODIRL.load(logs / "odirl" / f"{MAZE}_1" / f"{MAZE}.zip")
    assert model.trainer.dd_estimator == "replay" and model.replay_steps > 0 and model.source_steps == 0


def test_string_expressions_are_evaluated_as_rl_zoo_does():
    from sb3_odirl.zoo.config import evaluate_expressions

    params = evaluate_expressions({"policy_kwargs": "dict(activation_fn=nn.ReLU, net_arch=[8])", "gamma": 0.9})
    assert params == {"policy_kwargs": {"activation_fn": th.nn.ReLU, "net_arch": [8]}, "gamma": 0.9}
    with pytest.raises(NameError):  # nothing but dict, nn and th is in scope
        evaluate_expressions({"policy_kwargs": "open('x')"})


def test_set_overrides_read_as_a_yaml_files_values():
    from sb3_odirl.zoo.config import evaluate_expressions, parse_overrides

    items = ["n_steps=64", "gamma=0.98", "normalize_reward_output=true", "policy_kwargs=dict(net_arch=[8, 8])"]
    overrides = parse_overrides([*items, "env_kwargs={terminate_when_unhealthy: false}"])
    assert overrides["n_steps"] == 64 and overrides["gamma"] == 0.98 and overrides["normalize_reward_output"] is True
    assert overrides["env_kwargs"] == {"terminate_when_unhealthy": False}
    assert overrides["policy_kwargs"] == "dict(net_arch=[8, 8])"  # kept as given (recorded in summaries)
    assert evaluate_expressions(overrides)["policy_kwargs"] == {"net_arch": [8, 8]}
    with pytest.raises(ValueError, match=r"KEY=VALUE.*'n_steps'"):
        parse_overrides(["n_steps"])


def test_an_entrys_env_kwargs_reach_the_zoos_envs_and_ours(tmp_path):
    import argparse

    from rl_zoo3.utils import StoreDict  # the zoo's own --env-kwargs parser

    ant = "OdirlAnt-target-v0"
    for algo in ("odirl", "ppo"):
        entry = yaml.safe_load(resolved_config(algo, ant).read_text())[ant]
        conf = tmp_path / f"{algo}.yml"
        conf.write_text(yaml.safe_dump({ant: {**entry, "env_kwargs": {"terminate_when_unhealthy": False}}}))
        args = zoo_argv(["--algo", algo, "--env", ant, "--conf-file", str(conf)])
        assert args[-2:] == ["--env-kwargs", "terminate_when_unhealthy:False"]
        parser = argparse.ArgumentParser()
        parser.add_argument("--env-kwargs", nargs="+", action=StoreDict)
        assert parser.parse_args(args[-2:]).env_kwargs == {"terminate_when_unhealthy": False}
        resolved = yaml.safe_load(open(args[args.index("--conf-file") + 1]).read())[ant]
        # Our algorithms get them too (for the source env they make); SB3's PPO does not take them.
        assert ("env_kwargs" in resolved) == (algo == "odirl")
        with pytest.raises(ConfigError, match=r"both in the .* entry .* and by --env-kwargs"):
            zoo_argv(["--algo", algo, "--env", ant, "--conf-file", str(conf), "--env-kwargs", "x:1"])


def train_zoo_ppo_with(tmp_path, **keys) -> tuple[dict, pathlib.Path, pathlib.Path]:
    """The zoo's PPO oracle on the maze, its resolved entry plus ``keys``: (the entry, its conf file, the logs)."""
    entry = yaml.safe_load(resolved_config("ppo", MAZE).read_text())[MAZE]
    conf = tmp_path / "ppo.yml"
    conf.write_text(yaml.safe_dump({MAZE: {**entry, **keys}}))
    logs = tmp_path / "logs"
    zoo_train(
        "ppo", "-n", "128", "--seed", "1", "--log-folder", str(logs), "--conf-file", str(conf), "-params", *TINY[:4]
    )
    return entry, conf, logs


def test_zoo_ppo_normalizes_its_features_as_the_generator_does(tmp_path):
    """normalize_policy_features in the shared generator entry gives the zoo's PPO oracle the same RunningNorm."""
    from imitation.policies.base import NormalizeFeaturesExtractor
    from stable_baselines3 import PPO

    entry, conf, logs = train_zoo_ppo_with(tmp_path, normalize_policy_features=True)
    model = PPO.load(logs / "ppo" / f"{MAZE}_1" / f"{MAZE}.zip")
    extractor = model.policy.features_extractor
    assert isinstance(extractor, NormalizeFeaturesExtractor)
    assert extractor.normalize.count > 0  # its running statistics saw the rollouts
    assert entry["policy_kwargs"] == "dict(net_arch=[64, 64])" and model.policy.net_arch == [64, 64]  # kept
    conf.write_text(
        yaml.safe_dump(
            {MAZE: {**entry, "normalize_policy_features": True, "policy_kwargs": "dict(features_extractor_class=None)"}}
        )
    )
    with pytest.raises(ConfigError, match="use one or the other"):
        zoo_argv(["--algo", "ppo", "--env", MAZE, "--conf-file", str(conf)])


def test_zoo_ppo_scales_its_reward_as_the_generator_does(tmp_path):
    """normalize_policy_reward in the shared generator entry: the zoo's PPO trains in a reward-only VecNormalize."""
    import pickle

    entry, conf, logs = train_zoo_ppo_with(tmp_path, normalize_policy_reward=True)
    with open(logs / "ppo" / f"{MAZE}_1" / MAZE / "vecnormalize.pkl", "rb") as f:
        norm = pickle.load(f)  # rl-zoo saves the statistics beside the model
    assert norm.norm_reward and not norm.norm_obs and norm.ret_rms.count > 100
    assert norm.gamma == entry["gamma"]  # the discount of the returns it scales by: the generator's
    conf.write_text(yaml.safe_dump({MAZE: {**entry, "normalize_policy_reward": True, "normalize": True}}))
    with pytest.raises(ConfigError, match="use one or the other"):
        zoo_argv(["--algo", "ppo", "--env", MAZE, "--conf-file", str(conf)])
