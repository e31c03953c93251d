"""A benchmark run killed half-way resumes from its last evaluation point, with its state as it was."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch as th
from stable_baselines3 import PPO

from sb3_odirl import BC, ODIRL
from sb3_odirl.benchmark.checkpoint import CheckpointMismatchError, RunCheckpoint

PAPER_MAZE = "OdirlPointMaze-target-v1"
#: Tiny settings for the paper maze's YAML entries (8 envs: a round is 8 x 32 = 256 target steps).
TINY_SET = [
    "n_steps=32",
    "batch_size=64",
    "n_epochs=1",
    "demo_batch_size=64",
    "n_disc_updates_per_round=1",
    "bc_pretrain_samples=0",
    "classifier_updates_per_round=2",
    "dd_warmup_source=1",
    "dd_warmup_updates=1",
    "classifier_kwargs={hidden_sizes: [16, 16], batch_size: 16}",
    "policy_kwargs={net_arch: [16, 16]}",
]


def test_a_killed_run_resumes_from_its_last_evaluation_and_keeps_it(tmp_path):
    out, models = tmp_path / "bench", tmp_path / "models"
    argv = ["--env", PAPER_MAZE, "--seeds", "0", "--methods", "ODIRL (paper)", "-n", str(3 * 256)]
    argv += ["--evals", "3", "--episodes", "1", "--out", str(out), "--models", str(models), "--set", *TINY_SET]
    # The first run is SIGKILLed right after its first checkpoint is complete, as a kill at that
    # moment would (the process gets no chance to clean up).
    script = textwrap.dedent(
        f"""
        import os, signal
        from sb3_odirl.benchmark import checkpoint, compare
        save = checkpoint.RunCheckpoint.save
        def save_then_die(self, *args, **kwargs):
            save(self, *args, **kwargs)
            os.kill(os.getpid(), signal.SIGKILL)
        checkpoint.RunCheckpoint.save = save_then_die
        compare.main({argv!r})
        """
    )
    killed = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    assert not (out / "ODIRL_(paper)_seed0.json").exists()  # no results of a run that did not finish
    (folder,) = (models / "checkpoints").iterdir()
    before = json.loads((folder / "progress.json").read_text())
    assert before["points_done"] == 1 and len(before["history"]) == 1
    first = before["history"][0]
    assert first["target_steps"] == 256

    from sb3_odirl.benchmark.compare import main as compare_main

    compare_main(argv)  # the same command again: resumes the killed run
    run = json.loads((out / "ODIRL_(paper)_seed0.json").read_text())
    assert [h["target_steps"] for h in run["history"]] == [256, 512, 768]
    assert run["history"][0] == first  # the evaluation before the kill, as it was
    assert run["resumed"] == [{"from_target_steps": 256}]
    assert run["source_steps"] == 768 // 30  # the source accounting went on from the checkpoint
    summary = json.loads((out / "summary.json").read_text())
    assert summary["resumed"] == {"ODIRL (paper) seed 0": [256]} and summary["partial"] is False
    assert "resumed from a checkpoint at target steps 256" in run["provenance"]["note"]
    assert not folder.exists()  # the checkpoint goes once the results are written
    assert (models / "ODIRL_paper_seed0.zip").is_file()


def _tiny_odirl(demos):
    from tests.test_odirl import TINY, TINY_DD

    return ODIRL("MlpPolicy", "OdirlPointMazeHardExploration-target-v0", demos, seed=3, **TINY, **TINY_DD)


def _same_parameters(a, b) -> bool:
    """The same parameters and buffers (running-norm statistics included)."""
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(th.equal(sa[k], sb[k]) for k in sa)


def _same_optimizer_state(a, b) -> bool:
    sa, sb = a.state_dict()["state"], b.state_dict()["state"]
    return sa.keys() == sb.keys() and all(th.equal(sa[i][k], sb[i][k]) for i in sa for k in sa[i])


@pytest.mark.parametrize("algo", ["AIRL", "GAIL"])
def test_adversarial_checkpoints_restore_every_normalizer_and_optimizer(tmp_path, maze_demos, algo):
    """What a resumed locomotion run needs (issue #12): the policy's feature norm, the reward net's input
    norm, the generator reward's output norm, both optimizers' moments and the generator replay."""
    import sb3_odirl
    from tests.test_normalization import GAIL_TINY
    from tests.test_odirl import TINY

    kwargs = TINY if algo == "AIRL" else GAIL_TINY

    def build():
        cls = getattr(sb3_odirl, algo)
        return cls(
            "MlpPolicy",
            "OdirlPointMazeHardExploration-target-v0",
            maze_demos,
            seed=3,
            normalize_policy_features=True,
            normalize_reward_output=True,
            **kwargs,
        )

    model = build().learn(768)
    ckpt = RunCheckpoint(tmp_path / algo, {})
    ckpt.save(model, {"history": [], "points_done": 1, "resumed": []})
    restored = ckpt.restore(build(), ckpt.load())
    assert _same_parameters(restored.generator.policy, model.generator.policy)
    assert _same_parameters(restored.reward_net, model.reward_net)
    assert _same_parameters(restored.generator_reward_norm, model.generator_reward_norm)
    assert model.generator_reward_norm.normalize_output_layer.count > 0
    assert _same_optimizer_state(restored.generator.policy.optimizer, model.generator.policy.optimizer)
    assert _same_optimizer_state(restored.trainer._disc_opt, model.trainer._disc_opt)
    assert restored.trainer._gen_replay_buffer.size() == model.trainer._gen_replay_buffer.size() > 0


def test_odirl_checkpoint_restores_the_classifiers_buffers_and_their_sampling(tmp_path, maze_demos):
    model = _tiny_odirl(maze_demos).learn(512)
    dd = model.dynamics
    assert dd.n_source > 0 and dd.n_target > 0
    ckpt = RunCheckpoint(tmp_path / "run", {"budget": 512})
    ckpt.save(model, {"history": [], "points_done": 2, "resumed": []})
    expected = [dd.source_buffer.sample(8).observations, dd.target_buffer.sample(8).next_observations]

    restored = ckpt.restore(_tiny_odirl(maze_demos), RunCheckpoint(tmp_path / "run", {"budget": 512}).load())
    rd = restored.dynamics
    assert (rd.n_source, rd.n_target, rd.n_updates) == (dd.n_source, dd.n_target, dd.n_updates)
    assert restored.num_timesteps == model.num_timesteps and restored.source_steps == model.source_steps
    assert _same_parameters(restored.reward_net, model.reward_net)
    assert _same_parameters(restored.generator.policy, model.generator.policy)
    # The buffers' samplers continue where the checkpoint left them: the same next draws.
    th.testing.assert_close(rd.source_buffer.sample(8).observations, expected[0])
    th.testing.assert_close(rd.target_buffer.sample(8).next_observations, expected[1])
    assert restored.trainer._gen_replay_buffer.size() == model.trainer._gen_replay_buffer.size() > 0
    restored.learn(256)  # and trains on
    assert restored.num_timesteps == model.num_timesteps + 256

    with pytest.raises(CheckpointMismatchError, match="budget"):
        RunCheckpoint(tmp_path / "run", {"budget": 1024}).load()


def test_files_too_large_for_git_stay_local_and_a_clone_without_them_starts_over(tmp_path, maze_demos, monkeypatch):
    import pathlib

    from sb3_odirl.benchmark import checkpoint

    model = _tiny_odirl(maze_demos).learn(256)
    model.save_replay_buffer(tmp_path / "size.pkl")
    buffers_size = (tmp_path / "size.pkl").stat().st_size
    monkeypatch.setattr(checkpoint, "LOCAL_ONLY_BYTES", buffers_size - 1)  # the buffers are over it
    ckpt = RunCheckpoint(tmp_path / "run", {"budget": 512})
    ckpt.save(model, {"history": [], "points_done": 1, "resumed": []})
    files = json.loads(ckpt.progress_file.read_text())["files"]
    assert files["buffers"] == "buffers_point1.local.pkl" and files["rng"] == "rng_point1.pt"
    assert sorted(p.name for p in ckpt.folder.iterdir()) == sorted([*files.values(), "progress.json"])
    for name in files.values():  # local exactly when over the limit
        assert (".local." in name) == ((ckpt.folder / name).stat().st_size > buffers_size - 1), name
    repo = pathlib.Path(__file__).resolve().parents[1]

    def ignored(name: str) -> bool:
        path = "benchmarks/models/x/checkpoints/run/" + name
        return subprocess.run(["git", "check-ignore", "--no-index", "-q", path], cwd=repo).returncode == 0

    assert ignored(files["buffers"]) and not ignored(files["rng"])  # git leaves out the large file, keeps the rest
    assert ckpt.restore(_tiny_odirl(maze_demos), ckpt.load()).dynamics.n_target == model.dynamics.n_target
    (ckpt.folder / files["buffers"]).unlink()  # a clone has everything but the local file
    with pytest.warns(UserWarning, match="lacks buffers_point1.local.pkl .* starts over from step 0"):
        assert ckpt.load() is None


def test_replay_buffers_of_another_class_are_refused(tmp_path, maze_demos):
    from sb3_odirl import AIRL
    from tests.test_odirl import TINY

    airl = AIRL("MlpPolicy", "OdirlPointMazeHardExploration-target-v0", maze_demos, seed=0, **TINY)
    airl.save_replay_buffer(tmp_path / "airl_buffers.pkl")
    with pytest.raises(TypeError, match="replay buffers of a AIRL model, not a ODIRL"):
        _tiny_odirl(maze_demos).load_replay_buffer(tmp_path / "airl_buffers.pkl")


def test_ppo_and_bc_checkpoints_restore_their_training_state(tmp_path):
    from stable_baselines3.common.env_util import make_vec_env

    def ppo():
        return PPO("MlpPolicy", make_vec_env(PAPER_MAZE, n_envs=2, seed=0), n_steps=64, batch_size=64, seed=0)

    model = ppo().learn(128)
    ckpt = RunCheckpoint(tmp_path / "ppo", {})
    ckpt.save(model, {"history": [], "points_done": 1, "resumed": []})
    restored = ckpt.restore(ppo(), ckpt.load())
    assert restored.num_timesteps == 128 and _same_parameters(restored.policy, model.policy)

    def bc():
        return BC("MlpPolicy", PAPER_MAZE, batch_size=64, seed=0, policy_kwargs={"net_arch": [16]})

    model = bc().learn(640)
    ckpt = RunCheckpoint(tmp_path / "bc", {})
    ckpt.save(model, {"history": [], "points_done": 1, "resumed": []})
    restored = ckpt.restore(bc(), ckpt.load())
    assert restored.samples_seen == 640 and _same_parameters(restored.policy, model.policy)
    moments = [s["exp_avg"] for s in model.trainer.optimizer.state_dict()["state"].values()]
    restored_moments = [s["exp_avg"] for s in restored.trainer.optimizer.state_dict()["state"].values()]
    assert len(moments) > 0 and all(th.equal(a, b) for a, b in zip(moments, restored_moments, strict=True))
    obs = np.zeros((1, 4), dtype=np.float32)
    np.testing.assert_array_equal(
        restored.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


def test_a_ppo_checkpoint_restores_its_reward_normalization(tmp_path):
    # The PPO oracle with normalize_policy_reward trains in SB3's VecNormalize, whose statistics
    # SB3's save leaves out: the checkpoint keeps them, so a resumed run scales as before.
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_odirl.benchmark.methods import normalized_returns

    def ppo():
        env = normalized_returns(make_vec_env(PAPER_MAZE, n_envs=2, seed=0), {"normalize_policy_reward": True})
        return PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0)

    model = ppo().learn(128)
    ckpt = RunCheckpoint(tmp_path / "ppo", {})
    ckpt.save(model, {"history": [], "points_done": 1, "resumed": []})
    restored = ckpt.restore(ppo(), ckpt.load())
    saved, back = model.get_vec_normalize_env().ret_rms, restored.get_vec_normalize_env().ret_rms
    assert saved.count > 100 and (back.mean, back.var, back.count) == (saved.mean, saved.var, saved.count)
    assert not restored.get_vec_normalize_env().norm_obs  # observations stay raw
