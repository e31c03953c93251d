"""Experts and demonstrations: resumable training, bundling, loading, and errors on damaged data."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import yaml
from conftest import PAIR_NAMES

import odirl_envs
from odirl_envs import bundled
from sb3_odirl.experts import demonstrations
from sb3_odirl.experts.cli import main
from sb3_odirl.experts.training import latest_checkpoint, train_expert, training_facts

TINY_SAC = {
    "policy": "MlpPolicy",
    "learning_starts": 100,
    "batch_size": 32,
    "buffer_size": 2000,
    "policy_kwargs": "dict(net_arch=[16, 16])",
}


@pytest.fixture
def tiny_config(tmp_path):
    path = tmp_path / "sac.yml"
    path.write_text(yaml.safe_dump({"OdirlPointMazeHardExploration-source-v0": {"n_timesteps": 600, **TINY_SAC}}))
    return path


def tiny_expert(folder, seed: int, config) -> object:
    """A 600-step SAC 'expert' on the PointMaze source, with one evaluation and one checkpoint."""
    return train_expert(
        "OdirlPointMazeHardExploration",
        seed=seed,
        log_folder=folder,
        eval_freq=600,
        n_eval_episodes=1,
        save_freq=600,
        verbose=0,
        config=config,
    )


@pytest.fixture
def tmp_data_root(tmp_path, monkeypatch):
    """Point the bundled-data loaders at an empty folder."""
    root = tmp_path / "data"
    monkeypatch.setattr(bundled, "DATA_ROOT", root)
    return root


def test_train_resume_and_bundle_end_to_end(tmp_path, tiny_config, tmp_data_root):
    logs = tmp_path / "runs"
    kwargs = dict(log_folder=logs, eval_freq=300, n_eval_episodes=1, save_freq=300, verbose=0, config=tiny_config)
    folder = train_expert("OdirlPointMazeHardExploration", seed=1, **kwargs)
    assert latest_checkpoint(folder)[1] == 600
    # Every model checkpoint is kept, only the newest replay buffer.
    assert sorted(p.name for p in (folder / "checkpoints").glob("*.pkl")) == ["rl_model_replay_buffer_600_steps.pkl"]
    assert (folder / "checkpoints" / "rl_model_300_steps.zip").is_file()
    evaluations = np.load(folder / "evaluations.npz")["timesteps"].tolist()
    assert evaluations == [300, 600]
    # Resume to a larger budget: it continues from 600 steps with the replay buffer, not from 0.
    train_expert("OdirlPointMazeHardExploration", seed=1, total_timesteps=900, **kwargs)
    assert latest_checkpoint(folder)[1] == 900
    assert np.load(folder / "evaluations.npz")["timesteps"].tolist() == [300, 600, 900]
    log = [json.loads(line) for line in (folder / "train_log.jsonl").read_text().splitlines()]
    assert [(e["from_steps"], e["to_steps"]) for e in log] == [(0, 600), (600, 900)]
    # Already done: a no-op.
    train_expert("OdirlPointMazeHardExploration", seed=1, total_timesteps=900, **kwargs)
    assert len((folder / "train_log.jsonl").read_text().splitlines()) == 2

    facts = training_facts(folder, folder / "best_model.zip")
    assert facts["trained_steps"] == 900 and facts["selected_at_steps"] in (300, 600, 900)
    stats = demonstrations.bundle(
        "OdirlPointMazeHardExploration", folder / "best_model.zip", n_episodes=2, expert_info=facts
    )
    trajectories = odirl_envs.load_demonstrations("OdirlPointMazeHardExploration")
    assert len(trajectories) == 2 and all(len(t.acts) == 300 for t in trajectories)
    assert stats["demonstrations"]["transitions"] == 600
    assert stats["source"]["episodes"] == stats["target"]["episodes"] == 2
    assert 0 <= stats["source"]["success_rate"] <= stats["source"]["reached_rate"] <= 1
    assert stats["expert"]["sha256"] == demonstrations.sha256(
        tmp_data_root / "OdirlPointMazeHardExploration" / "expert.zip"
    )
    assert stats["provenance"]["packages"]["imitation"] == "1.0.1"
    # The returns in the stats are the demonstrations' own.
    returns = [float(np.sum(t.rews)) for t in trajectories]
    assert stats["source"]["return_mean"] == pytest.approx(np.mean(returns))
    # Raw observations: the first one is the (noised) start cell, not a normalized value.
    assert np.all(np.abs(trajectories[0].obs[0, :2] - np.array([-1.5, 1.0])) <= 0.1 + 1e-9)
    expert = odirl_envs.load_expert("OdirlPointMazeHardExploration")
    action, _ = expert.predict(trajectories[0].obs[0], deterministic=True)
    np.testing.assert_allclose(action, trajectories[0].acts[0], atol=1e-6)


def test_evaluate_command_prints_the_bundled_figures(tmp_path, tiny_config, tmp_data_root, capsys):
    folder = tiny_expert(tmp_path, 2, tiny_config)
    demonstrations.bundle("OdirlPointMazeHardExploration", folder / "final_model.zip", n_episodes=1)
    main(["evaluate", "OdirlPointMazeHardExploration", "--fresh", "1"])
    out = capsys.readouterr().out
    assert "Bundled (from stats.json)" in out and "Fresh evaluation" in out
    assert out.count("| OdirlPointMazeHardExploration | 1 |") == 2


def test_missing_or_corrupt_bundles_name_the_file_and_the_fix(tmp_path, tiny_config, tmp_data_root):
    with pytest.raises(bundled.BundledDataError, match=r"demonstrations.*python -m sb3_odirl.experts bundle OdirlAnt"):
        odirl_envs.load_demonstrations("OdirlAnt-target-v0")
    with pytest.raises(bundled.BundledDataError, match=r"expert\.zip.*bundle OdirlAnt"):
        odirl_envs.load_expert("OdirlAnt")
    folder = tiny_expert(tmp_path, 3, tiny_config)
    demonstrations.bundle("OdirlPointMazeHardExploration", folder / "final_model.zip", n_episodes=2)
    data = tmp_data_root / "OdirlPointMazeHardExploration"
    backup = tmp_path / "backup"
    shutil.copytree(data, backup)

    arrow = next((data / "demonstrations").glob("*.arrow"))
    arrow.write_bytes(arrow.read_bytes()[:100])  # truncated
    with pytest.raises(bundled.BundledDataError, match=r"Corrupt demonstrations.*bundle OdirlPointMazeHardExploration"):
        odirl_envs.load_demonstrations("OdirlPointMazeHardExploration")

    shutil.rmtree(data)
    shutil.copytree(backup, data)
    stats = json.loads((data / "stats.json").read_text())
    stats["demonstrations"]["episodes"] = 3
    (data / "stats.json").write_text(json.dumps(stats))
    with pytest.raises(bundled.BundledDataError, match=r"hold 2 episodes / 600 transitions but stats\.json says 3"):
        odirl_envs.load_demonstrations("OdirlPointMazeHardExploration")

    (data / "stats.json").write_text("{not json")
    with pytest.raises(bundled.BundledDataError, match="Unreadable stats file"):
        odirl_envs.load_stats("OdirlPointMazeHardExploration")

    (data / "expert.zip").write_bytes(b"not a zip")
    with pytest.raises(bundled.BundledDataError, match=r"Corrupt expert.*expert\.zip"):
        odirl_envs.load_expert("OdirlPointMazeHardExploration")
    with pytest.raises(odirl_envs.UnknownPairError):
        odirl_envs.load_demonstrations("OdirlHopper")


# ---------------------------------------------------------------- the bundled data itself

#: Quality floors of the bundled experts in their source domain (issue "Experts and demonstrations").
FLOORS = {
    "OdirlPointMaze": ("success_rate", 0.95),
    "OdirlPointMazeHardExploration": ("success_rate", 0.95),
    "OdirlHalfCheetah": ("return_mean", 4000.0),
    "OdirlAnt": ("return_mean", 2500.0),
}
MIN_EPISODES = {"OdirlPointMaze": 50, "OdirlPointMazeHardExploration": 20, "OdirlHalfCheetah": 10, "OdirlAnt": 10}


def _bundled(name: str) -> dict:
    """The pair's bundle stats; every pair's bundle is committed, so a missing one is a failure."""
    path = bundled.data_dir(name) / bundled.STATS_FILE
    assert path.is_file(), f"{name} has no bundle at {path}: python -m sb3_odirl.experts bundle {name}"
    return odirl_envs.load_stats(name)


@pytest.mark.parametrize("name", PAIR_NAMES)
def test_bundled_demonstrations_match_their_stats_and_spaces(name, make_env):
    stats = _bundled(name)
    trajectories = odirl_envs.load_demonstrations(name)
    env = make_env(odirl_envs.PAIRS[name].source_id)
    assert len(trajectories) == stats["source"]["episodes"] >= MIN_EPISODES[name]
    for t in trajectories:
        assert t.obs.shape[1:] == env.observation_space.shape and len(t.obs) == len(t.acts) + 1
        assert t.acts.shape[1:] == env.action_space.shape
        assert np.all(env.action_space.low <= t.acts) and np.all(t.acts <= env.action_space.high)
    key, floor = FLOORS[name]
    assert stats["source"][key] >= floor
    # The expert-in-target reference is clearly worse than the source: the pair tests something.
    assert stats["target"]["return_mean"] < stats["source"]["return_mean"] - 2 * stats["source"]["return_std"]
    if stats["expert"]["algo"] != "scripted":  # a scripted expert has no file
        assert stats["expert"]["sha256"] == demonstrations.sha256(bundled.data_dir(name) / bundled.EXPERT_FILE)


@pytest.mark.parametrize("name", PAIR_NAMES)
def test_bundled_expert_reproduces_its_source_return(name):
    stats = _bundled(name)
    episodes = demonstrations.run_expert(odirl_envs.load_expert(name), odirl_envs.PAIRS[name].source_id, 3, seed=12345)
    fresh = episodes.stats()["return_mean"]
    assert abs(fresh - stats["source"]["return_mean"]) <= max(stats["source"]["return_std"], 1e-6) * 2


def test_the_recorded_random_baseline_is_what_the_seeded_random_policy_gets():
    import gymnasium as gym

    from sb3_odirl.experts.demonstrations import UniformRandomPolicy, run_expert

    pair = odirl_envs.PAIRS["OdirlPointMaze"]
    stats = odirl_envs.load_stats(pair.name)["random"]
    seed = stats["source"]["seed"]
    space = gym.make(pair.source_id).action_space
    again = run_expert(UniformRandomPolicy(space, seed), pair.source_id, stats["source"]["episodes"], seed, False)
    # The same episodes; the mean may differ in its last bit between machines (here -167.18137546533774 against
    # the recorded -167.18137546533777), which says nothing about the policy or the env.
    assert again.stats()["return_mean"] == pytest.approx(stats["source"]["return_mean"], rel=1e-12, abs=0)
    for name in odirl_envs.PAIRS:  # every pair has one: the 0 of its normalized scores
        random = odirl_envs.load_stats(name)["random"]
        assert random["source"]["return_mean"] < odirl_envs.load_stats(name)["source"]["return_mean"]


HARD_MAZE = "OdirlPointMazeHardExploration"


def test_expert_demonstrations_top_up_the_bundle_with_new_cached_expert_episodes(tmp_path, monkeypatch):
    monkeypatch.delenv("SB3_ODIRL_CACHE", raising=False)
    bundle = list(odirl_envs.load_demonstrations(HARD_MAZE))
    n = len(bundle)
    demos = demonstrations.expert_demonstrations(HARD_MAZE, n + 3, cache_dir=tmp_path)
    assert len(demos) == n + 3
    for ours, theirs in zip(demos[:n], bundle, strict=True):  # the bundle first, as it is
        np.testing.assert_array_equal(ours.obs, theirs.obs)
    new = demos[n:]
    starts = {tuple(t.obs[0]) for t in bundle}
    assert all(tuple(t.obs[0]) not in starts for t in new)  # new episodes, none a bundled one again
    assert len({tuple(t.obs[0]) for t in new}) == 3
    # They are the bundled expert's: its deterministic actions on their own states.
    expert = odirl_envs.load_expert(HARD_MAZE)
    np.testing.assert_allclose(expert.predict(new[0].obs[:-1], deterministic=True)[0], new[0].acts, atol=1e-5)
    (entry,) = (tmp_path / "demonstrations").iterdir()
    assert entry.name.endswith("-3episodes")

    def no_rollouts(*args, **kwargs):
        raise AssertionError("the cached episodes should have been read back")

    monkeypatch.setattr(demonstrations, "run_expert", no_rollouts)
    again = demonstrations.expert_demonstrations(HARD_MAZE, n + 2, cache_dir=tmp_path)  # fewer: a prefix of the cache
    assert len(again) == n + 2
    for ours, theirs in zip(again[n:], new[:2], strict=True):
        np.testing.assert_array_equal(ours.obs, theirs.obs)
        np.testing.assert_array_equal(ours.acts, theirs.acts)
    fewer = demonstrations.expert_demonstrations(HARD_MAZE, 4, cache_dir=tmp_path)
    assert [len(t.acts) for t in fewer] == [len(t.acts) for t in bundle[:4]]
    np.testing.assert_array_equal(fewer[3].obs, bundle[3].obs)


def test_expert_demonstrations_refuse_what_they_cannot_make(tmp_path):
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="positive integer"):
            demonstrations.expert_demonstrations(HARD_MAZE, bad, cache_dir=tmp_path)
    n = len(odirl_envs.load_demonstrations("OdirlPointMaze"))
    with pytest.raises(ValueError, match=f"scripted expert, not a SAC one.*at most {n}"):
        demonstrations.expert_demonstrations("OdirlPointMaze", n + 1, cache_dir=tmp_path)


def test_facades_learn_from_the_episodes_asked_for_and_keep_them_through_save(tmp_path, monkeypatch):
    from sb3_odirl import AIRL
    from tests.test_odirl import TINY

    monkeypatch.setenv("SB3_ODIRL_CACHE", str(tmp_path / "cache"))
    env_id = "OdirlPointMazeHardExploration-target-v0"
    n = len(odirl_envs.load_demonstrations(HARD_MAZE))
    model = AIRL("MlpPolicy", env_id, demonstration_episodes=n + 1, seed=0, **TINY)
    assert len(model.demonstrations) == n + 1
    model.save(tmp_path / "airl.zip")
    loaded = AIRL.load(tmp_path / "airl.zip")
    assert len(loaded.demonstrations) == n + 1
    np.testing.assert_array_equal(loaded.demonstrations[-1].obs, model.demonstrations[-1].obs)
    assert len(AIRL("MlpPolicy", env_id, demonstration_episodes=2, seed=0, **TINY).demonstrations) == 2
    with pytest.raises(ValueError, match="leave demonstration_episodes=None"):
        AIRL("MlpPolicy", env_id, list(model.demonstrations), demonstration_episodes=2, **TINY)
    with pytest.raises(ValueError, match="demonstration_episodes"):
        AIRL("MlpPolicy", env_id, demonstration_episodes=0, **TINY)
