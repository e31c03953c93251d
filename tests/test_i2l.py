"""I2L: the critic's sign, the top-K buffer and its re-scoring, what the discriminator sees, persistence, the CLIs."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch as th
import yaml
from gymnasium import spaces
from imitation.data.types import Trajectory
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_odirl import I2L
from sb3_odirl.surrogate_demonstrations import (
    PriorityTrajectoryBuffer,
    SurrogateDemonstrations,
    WassersteinStateCritic,
)
from tests.test_odirl import MAZE, TINY

PAPER_MAZE = "OdirlPointMaze-target-v1"
#: A critic that trains fast enough for a test (the paper's 5e-5 is for thousands of updates).
TINY_CRITIC = dict(critic_warmup_updates=20, critic_kwargs=dict(hidden_sizes=(16, 16), batch_size=64))
#: Subprocesses with one torch thread, as the suite's own processes (tiny nets lose to thread contention).
ONE_THREAD = {**os.environ, "OMP_NUM_THREADS": "1"}
#: torch's cdist without its matrix-product shortcut, which is off by 1e-3 on equal rows.
EXACT = "donot_use_mm_for_euclid_dist"
BOX4 = spaces.Box(-np.inf, np.inf, (4,), np.float32)


def constant_trajectory(value: float, length: int = 3) -> Trajectory:
    """A trajectory whose every observation is ``value`` (1-D): its sum-of-obs score is ``value * (length + 1)``."""
    return Trajectory(np.full((length + 1, 1), value), np.zeros((length, 1)), None, True)


def total(trajectory: Trajectory) -> float:
    return float(np.sum(trajectory.obs))


def held_values(buffer: PriorityTrajectoryBuffer) -> list[float]:
    return [float(t.obs[0, 0]) for t in buffer.trajectories]


# ---------------------------------------------------------------------- the critic


def test_critic_objective_scores_the_expert_set_higher_whichever_set_is_the_experts():
    rng = np.random.default_rng(0)
    high = rng.normal(1.0, 0.2, (500, 4)).astype(np.float32)
    low = rng.normal(-1.0, 0.2, (500, 4)).astype(np.float32)
    # The same initialisation (seed) each time: a critic that ranked by chance would be wrong once.
    for expert, buffer in ((high, low), (low, high)):
        critic = WassersteinStateCritic(BOX4, expert, learning_rate=1e-3, batch_size=64, seed=0)
        stats = critic.train(buffer, 200)
        assert critic.scores(expert).mean() > critic.scores(buffer).mean() + 0.1
        assert stats["wasserstein"] > 0  # E_expert[c] - E_buffer[c], the dual's estimate
        assert critic.n_updates == 200
        for p in critic.net.parameters():  # the Lipschitz bound: every weight within the clip
            assert p.abs().max() <= critic.weight_clip + 1e-7
        # The penalty holds the buffer's outputs at 0 where the objective alone drives them far below it.
        unpenalized = WassersteinStateCritic(
            BOX4, expert, learning_rate=1e-3, batch_size=64, seed=0, nonnegativity_weight=0.0
        )
        unpenalized.train(buffer, 200)
        assert unpenalized.scores(buffer).mean() < -1.0 < -0.02 < critic.scores(buffer).mean()


def test_trajectory_score_is_the_sum_of_the_critic_over_its_observations():
    obs = np.random.default_rng(1).normal(size=(7, 4)).astype(np.float32)
    critic = WassersteinStateCritic(BOX4, obs, seed=3)
    trajectory = Trajectory(obs, np.zeros((6, 2)), None, True)
    assert critic.trajectory_score(trajectory) == pytest.approx(float(critic.scores(obs).sum()), rel=1e-6)


# ---------------------------------------------------------------------- the priority buffer


def test_buffer_keeps_exactly_the_top_k_by_score():
    buffer = PriorityTrajectoryBuffer(3)
    assert buffer.offer([constant_trajectory(v) for v in (1.0, 5.0, 3.0)], total) == 3
    assert buffer.offer([constant_trajectory(v) for v in (4.0, 2.0, 0.5)], total) == 1  # only the 4 beats a held one
    assert held_values(buffer) == [5.0, 4.0, 3.0] and buffer.scores == [20.0, 16.0, 12.0]
    assert len(buffer) == 3 and buffer.n_transitions == 9
    np.testing.assert_array_equal(np.unique(buffer.transitions().obs), [3.0, 4.0, 5.0])
    sample = buffer.sample(50, np.random.default_rng(0))
    assert set(np.unique(sample["obs"])) <= {3.0, 4.0, 5.0} and sample["acts"].shape == (50, 1)


def test_rescoring_with_a_changed_critic_changes_which_trajectories_stay():
    stale, rescored = PriorityTrajectoryBuffer(3), PriorityTrajectoryBuffer(3)
    for buffer in (stale, rescored):
        buffer.offer([constant_trajectory(v) for v in (5.0, 4.0, 3.0, 1.0)], total)

    def changed(t):  # the critic has moved: small values now score high
        return -total(t)

    rescored.rescore(changed)
    assert rescored.scores == [-12.0, -16.0, -20.0] and held_values(rescored) == [3.0, 4.0, 5.0]
    newcomer = constant_trajectory(4.5)  # scores -18 under the changed critic
    assert rescored.offer([newcomer], changed) == 1 and held_values(rescored) == [3.0, 4.0, 4.5]  # 5 is evicted
    # Without the re-scoring the held scores are stale (20, 16, 12) and the newcomer loses to all of them.
    assert stale.offer([newcomer], changed) == 0 and held_values(stale) == [5.0, 4.0, 3.0]


def test_schedule_rescores_the_buffer_every_interval_with_the_current_critic():
    rng = np.random.default_rng(2)
    expert = rng.normal(1.0, 0.2, (200, 4)).astype(np.float32)
    critic = WassersteinStateCritic(BOX4, expert, learning_rate=1e-3, seed=0)
    surrogate = SurrogateDemonstrations(
        critic, PriorityTrajectoryBuffer(2), updates_per_iteration=5, warmup_updates=7, rescore_interval=2, seed=0
    )

    def episode():
        return Trajectory(rng.normal(0.0, 1.0, (11, 4)).astype(np.float32), np.zeros((10, 2)), None, True)

    def current():
        return [critic.trajectory_score(t) for t in surrogate.buffer.trajectories]

    first = surrogate.update([episode() for _ in range(3)])
    assert critic.n_updates == 7 and first["kept"] == 2 and "rescored" not in first  # the warm-up, then 5 a round
    assert not np.allclose(surrogate.buffer.scores, current())  # scored before the critic trained: stale
    second = surrogate.update([])
    assert critic.n_updates == 12 and second["rescored"] == 1.0
    np.testing.assert_allclose(surrogate.buffer.scores, current(), rtol=1e-6)
    assert surrogate.buffer.scores == sorted(surrogate.buffer.scores, reverse=True)
    # A warm-up of no updates: the first iteration trains nothing, the second trains as every later one.
    fresh = SurrogateDemonstrations(critic, surrogate.buffer, updates_per_iteration=5, warmup_updates=0)
    fresh.update([])
    fresh.update([])
    assert critic.n_updates == 12 + 5


# ---------------------------------------------------------------------- I2L


def test_discriminator_sees_buffer_against_policy_samples_never_the_experts(maze_demos):
    model = I2L("MlpPolicy", MAZE, maze_demos, seed=0, buffer_size=2, **TINY, **TINY_CRITIC)
    trainer = model.trainer
    assert trainer._demo_data_loader is None  # imitation's trainer holds no demonstrations at all
    seen = []
    make_batches = trainer._make_disc_train_batches

    def recording(**kwargs):
        buffer = trainer.surrogate.buffer.transitions()
        for batch in make_batches(**kwargs):
            seen.append((batch, buffer.obs.copy(), buffer.acts.copy()))
            yield batch

    trainer._make_disc_train_batches = recording
    model.learn(256)  # 300-step episodes: none has ended, so the buffer is empty and the discriminator waits
    assert seen == [] and len(model.buffer) == 0 and trainer._disc_step == 0
    model.learn(3 * 256)  # episodes end at 300 and 600 steps
    # rounds 2-4 each train the discriminator: the first episode ended in round 2
    assert len(model.buffer) == 2 and len(seen) == 3 * TINY["n_disc_updates_per_round"]
    demo_sa = np.concatenate([np.concatenate([t.obs[:-1], t.acts], 1) for t in maze_demos])
    demo_sa = th.as_tensor(demo_sa, dtype=th.float32)
    for batch, buffer_obs, buffer_acts in seen:
        expert = batch["labels_expert_is_one"].bool()
        assert expert.sum() == (~expert).sum() == TINY["demo_batch_size"]
        rows = th.cat([batch["state"][expert], batch["action"][expert]], 1).float()
        held = th.as_tensor(np.concatenate([buffer_obs, buffer_acts], 1), dtype=th.float32)
        # every expert-side row is a buffer transition
        assert th.cdist(rows, held, compute_mode=EXACT).min(1).values.max() < 1e-5
        # and none is the expert's (the episodes start where the demonstrations start, so (s, a), not s)
        assert th.cdist(rows, demo_sa, compute_mode=EXACT).min(1).values.min() > 1e-4
    for t in model.buffer.trajectories:  # the learner's own finished episodes, whole
        assert len(t.obs) == 301 and len(t.acts) == 300
    assert model.critic.n_updates == 20 + 2 * 20  # warm-up in the first round with a trajectory, then 20 a round


def test_save_load_in_a_fresh_process_gives_the_same_predictions_rewards_and_buffer(maze_demos, tmp_path):
    model = I2L("MlpPolicy", MAZE, maze_demos, seed=1, buffer_size=2, **TINY, **TINY_CRITIC)
    model.learn(3 * 256)
    path = tmp_path / "i2l.zip"
    model.save(path)
    d = maze_demos[0]
    obs, acts, next_obs = d.obs[:-1][:50], d.acts[:50], d.obs[1:][:50]
    np.savez(tmp_path / "batch.npz", obs=obs, acts=acts, next_obs=next_obs)
    script = textwrap.dedent(
        f"""
        import json, numpy as np
        from sb3_odirl import I2L
        b = np.load({str(tmp_path / "batch.npz")!r})
        m = I2L.load({str(path)!r})
        print(json.dumps({{
            "actions": m.predict(b["obs"], deterministic=True)[0].tolist(),
            "reward": m.reward(b["obs"], b["acts"], b["next_obs"]).tolist(),
            "g": m.reward(b["obs"], b["acts"], b["next_obs"], shaped=False).tolist(),
            "scores": m.buffer.scores,
            "critic": m.critic.scores(b["obs"]).tolist(),
            "num_timesteps": m.num_timesteps,
            "kwargs": [m.trainer.surrogate.buffer.capacity, m.critic.hidden_sizes],
        }}))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=ONE_THREAD)
    assert out.returncode == 0, out.stderr[-3000:]
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    np.testing.assert_array_equal(loaded["actions"], model.predict(obs, deterministic=True)[0])
    np.testing.assert_allclose(loaded["reward"], model.reward(obs, acts, next_obs), rtol=1e-6)
    np.testing.assert_allclose(loaded["g"], model.reward(obs, acts, next_obs, shaped=False), rtol=1e-6)
    np.testing.assert_allclose(loaded["scores"], model.buffer.scores, rtol=1e-6)
    np.testing.assert_allclose(loaded["critic"], model.critic.scores(obs), rtol=1e-6)
    assert loaded["num_timesteps"] == 768 and loaded["kwargs"] == [2, [16, 16]]


def test_bad_settings_name_the_problem(maze_demos):
    with pytest.raises(ValueError, match="buffer_size must be >= 1"):
        I2L("MlpPolicy", MAZE, maze_demos, buffer_size=0, **TINY)
    with pytest.raises(TypeError, match="buffer_size must be an int"):
        I2L("MlpPolicy", MAZE, maze_demos, buffer_size=2.5, **TINY)
    with pytest.raises(ValueError, match="rescore_interval"):
        I2L("MlpPolicy", MAZE, maze_demos, rescore_interval=0, **TINY)
    with pytest.raises(ValueError, match="critic_updates_per_round"):
        I2L("MlpPolicy", MAZE, maze_demos, critic_updates_per_round=-1, **TINY)
    with pytest.raises(ValueError, match="learning_rate must be > 0"):
        I2L("MlpPolicy", MAZE, maze_demos, critic_kwargs=dict(learning_rate=-1e-4), **TINY)
    with pytest.raises(ValueError, match="weight_clip"):
        I2L("MlpPolicy", MAZE, maze_demos, critic_kwargs=dict(weight_clip=0.0), **TINY)
    with pytest.raises(TypeError, match=r"critic_kwargs.*weight_clipping"):
        I2L("MlpPolicy", MAZE, maze_demos, critic_kwargs=dict(weight_clipping=0.05), **TINY)
    with pytest.raises(ValueError, match="capacity must be >= 1"):
        PriorityTrajectoryBuffer(0)
    with pytest.raises(ValueError, match="shape"):
        WassersteinStateCritic(BOX4, np.zeros((10, 3)))
    with pytest.raises(ValueError, match="no trajectory yet"):
        PriorityTrajectoryBuffer(1).transitions()


# ---------------------------------------------------------------------- through the zoo and the benchmark


def test_every_pairs_target_has_an_entry_with_the_comparisons_generator_and_budget():
    import odirl_envs
    from sb3_odirl.zoo.integration import resolved_config

    for pair in odirl_envs.PAIRS.values():
        env_id = pair.target_id
        i2l, airl = (yaml.safe_load(resolved_config(a, env_id).read_text())[env_id] for a in ("i2l", "airl"))
        assert i2l == airl, env_id  # inherit: airl, and no setting of its own (I2L's are the class's defaults)


def zoo_train_on_the_paper_maze(algo: str, params: list[str], logs) -> pathlib.Path:
    """``python -m sb3_odirl.train`` of ``algo`` for 768 steps, seed 3, with rl-zoo's ``-params``; the saved model."""
    argv = ["--algo", algo, "--env", PAPER_MAZE, "-n", "768", "--seed", "3", "--log-folder", str(logs)]
    out = subprocess.run(
        [sys.executable, "-m", "sb3_odirl.train", *argv, "-params", *params],
        capture_output=True,
        text=True,
        timeout=300,
        env=ONE_THREAD,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return pathlib.Path(logs) / algo / f"{PAPER_MAZE}_1" / f"{PAPER_MAZE}.zip"


def test_tiny_learn_on_the_paper_maze_through_the_zoo_and_the_benchmark_label(tmp_path):
    from sb3_odirl.benchmark.compare import main as compare_main

    tiny = ["n_steps:64", "n_envs:2", "batch_size:64", "n_epochs:1", "demo_batch_size:128"]
    tiny += ["bc_pretrain_samples:256", "critic_warmup_updates:5", "buffer_size:1"]
    model = I2L.load(zoo_train_on_the_paper_maze("i2l", tiny, tmp_path / "logs"))
    assert model.num_timesteps == 768 and model.bc_pretrained
    assert len(model.buffer) == 1 and model.trainer._disc_step > 0  # 2 envs x 384 steps: episodes of 300 ended

    bench = ["--env", PAPER_MAZE, "--seeds", "0", "--methods", "I2L", "-n", "768", "--evals", "1", "--episodes", "1"]
    bench += ["--out", str(tmp_path / "bench"), "--models", str(tmp_path / "models"), "--set"]
    compare_main([*bench, *(kv.replace(":", "=") for kv in tiny)])
    run = json.loads((tmp_path / "bench" / "I2L_seed0.json").read_text())
    assert run["label"] == "I2L" and run["final"]["target_steps"] == 768 and "reached_rate" in run["final"]
    saved = I2L.load(tmp_path / "models" / "I2L_seed0.zip")
    assert saved.buffer.n_transitions == 300
    # Each evaluation records what the buffer holds: its one episode's return under the env's reward.
    held = run["final"]["surrogate"]
    assert held["buffer_returns"] == [round(float(np.sum(saved.buffer.trajectories[0].rews)), 2)]
    assert held["buffer_returns"][0] < 0 and 0.0 <= held["quality"] <= 1.0 and held["imitation_weight"] == 1.0


# ---------------------------------------------------------------------- the buffer-quality gate (ours, #42)


def states_trajectory(states: np.ndarray) -> Trajectory:
    return Trajectory(states, np.zeros((len(states) - 1, 1)), None, True)


def test_buffer_quality_is_0_empty_1_on_the_experts_own_states_and_low_on_states_the_critic_pushed_down():
    rng = np.random.default_rng(1)
    expert = rng.normal(1.0, 0.2, (400, 4)).astype(np.float32)
    other = rng.normal(-1.0, 0.2, (400, 4)).astype(np.float32)
    critic = WassersteinStateCritic(BOX4, expert, learning_rate=1e-3, batch_size=64, seed=0)
    surrogate = SurrogateDemonstrations(critic, PriorityTrajectoryBuffer(4), warmup_updates=200, seed=0)
    assert surrogate.quality() == 0.0  # nothing held: nothing to imitate
    surrogate.update([states_trajectory(other[:200]), states_trajectory(other[200:])])
    assert surrogate.quality() < 0.5
    # The expert's own states, held whole: the two means are equal, whatever the critic.
    surrogate.buffer = PriorityTrajectoryBuffer(4)
    surrogate.buffer.offer([states_trajectory(expert)], critic.trajectory_score)
    assert surrogate.quality() == pytest.approx(1.0, abs=1e-6)


def test_priority_over_the_last_states_keeps_the_episode_that_ends_where_the_expert_does():
    expert = np.ones((50, 1), np.float32)  # the expert ends at 1.0 (a goal)
    critic = WassersteinStateCritic(spaces.Box(-np.inf, np.inf, (1,), np.float32), expert, seed=0)
    critic.scores = lambda states: np.asarray(states, np.float64)[:, 0]  # a fixed critic: c(s) = s
    parks_near = states_trajectory(np.full((11, 1), 0.8, np.float32))  # near the goal all along: sum 8.8
    arrives_late = states_trajectory(np.r_[np.zeros((8, 1)), np.ones((3, 1))].astype(np.float32))  # sum 3
    whole = SurrogateDemonstrations(critic, PriorityTrajectoryBuffer(1), seed=0)
    whole.buffer.offer([parks_near, arrives_late], whole.priority)
    assert whole.buffer.trajectories == [parks_near] and whole.buffer.scores == [pytest.approx(8.8)]
    last = SurrogateDemonstrations(
        critic, PriorityTrajectoryBuffer(1), priority_last_states=3, expert_final_states=expert[:3], seed=0
    )
    last.buffer.offer([parks_near, arrives_late], last.priority)
    assert last.buffer.trajectories == [arrives_late] and last.buffer.scores == [pytest.approx(3.0)]
    # Its quality compares the last states with the expert's last ones: 1 here, 4/11 over every state.
    assert last.quality() == pytest.approx(1.0)
    whole.buffer = last.buffer
    assert whole.quality() == pytest.approx(3 / 11)
    with pytest.raises(ValueError, match="expert_final_states"):
        SurrogateDemonstrations(critic, PriorityTrajectoryBuffer(1), priority_last_states=3)


def test_i2l_hands_the_demonstrations_last_states_to_the_buffer(maze_demos):
    model = I2L("MlpPolicy", MAZE, maze_demos, seed=2, priority_last_states=30, gate_by_buffer_quality=True, **TINY)
    finals = np.concatenate([d.obs[-30:] for d in maze_demos])
    np.testing.assert_allclose(model.surrogate.expert_final_states, finals, rtol=1e-6)  # as float32 states
    model.learn(3 * 256)  # episodes of 300 have ended: the buffer holds some, the gate reads their last states
    held = model.buffer.trajectories
    assert held and model.trainer.imitation_weight == pytest.approx(model.surrogate.quality())
    expected = model.critic.scores(np.concatenate([t.obs[-30:] for t in held])).mean()
    assert model.surrogate.quality() == pytest.approx(min(1.0, expected / model.critic.scores(finals).mean()))


def _first_rollout_rewards(model) -> np.ndarray:
    model.learn(model.trainer.gen_train_timesteps)
    return np.asarray(model.generator.rollout_buffer.rewards).ravel().copy()


def test_the_gate_pays_w_times_the_learned_reward_and_the_bonus_at_1_minus_w(maze_demos):
    kwargs = dict(seed=4, buffer_size=2, **TINY, **TINY_CRITIC)
    plain = _first_rollout_rewards(I2L("MlpPolicy", MAZE, maze_demos, **kwargs))
    gated = I2L("MlpPolicy", MAZE, maze_demos, gate_by_buffer_quality=True, **kwargs)
    assert gated.trainer.imitation_weight == 0.0  # before any buffer: nothing to imitate
    gated.trainer.set_imitation_weight(0.5)
    # Same seed and an untrained reward net in the first rollout: exactly half the reward.
    np.testing.assert_allclose(_first_rollout_rewards(gated), 0.5 * plain, rtol=1e-5, atol=1e-6)
    # After the round, w is the buffer's quality.
    assert gated.trainer.imitation_weight == pytest.approx(gated.surrogate.quality())
    with_bonus = I2L(
        "MlpPolicy", MAZE, maze_demos, gate_by_buffer_quality=True, exploration_bonus={"beta": 3.0}, **kwargs
    )
    assert with_bonus.exploration_bonus.beta == 3.0  # w = 0: the whole bonus
    with_bonus.trainer.set_imitation_weight(0.25)
    assert with_bonus.exploration_bonus.beta == pytest.approx(0.75 * 3.0)
    # The learned reward at a quarter, plus a bonus that is positive at every step.
    assert np.all(_first_rollout_rewards(with_bonus) - 0.25 * plain > 0)


def test_the_gate_ramp_makes_w_at_least_the_steps_over_the_ramp_and_ends_the_bonus(maze_demos):
    kwargs = dict(seed=4, buffer_size=2, gate_by_buffer_quality=True, exploration_bonus=2.0, **TINY, **TINY_CRITIC)
    half = I2L("MlpPolicy", MAZE, maze_demos, gate_ramp_steps=512, **kwargs)
    half.learn(256)  # one round of 256 steps: the buffer is still empty (episodes of 300), its quality 0
    assert half.surrogate.quality() == 0.0 and half.trainer.imitation_weight == pytest.approx(0.5)
    assert half.exploration_bonus.beta == pytest.approx(1.0)
    half.learn(512)  # past the ramp: the learned reward alone
    assert half.trainer.imitation_weight == 1.0 and half.exploration_bonus.beta == 0.0
    # A quality above the ramp wins: a ramp far longer than the run leaves w = quality.
    long = I2L("MlpPolicy", MAZE, maze_demos, gate_ramp_steps=10**9, **kwargs)
    long.learn(3 * 256)
    assert long.surrogate.quality() > 0 and long.trainer.imitation_weight == pytest.approx(long.surrogate.quality())
    with pytest.raises(ValueError, match="gate_by_buffer_quality=True"):
        I2L("MlpPolicy", MAZE, maze_demos, gate_ramp_steps=100, **TINY)
    with pytest.raises(ValueError, match="gate_ramp_steps must be >= 1"):
        I2L("MlpPolicy", MAZE, maze_demos, gate_ramp_steps=0, gate_by_buffer_quality=True, **TINY)


def test_the_gate_refuses_a_policy_reward_it_cannot_scale(maze_demos):
    with pytest.raises(ValueError, match="policy_reward='f'"):
        I2L("MlpPolicy", MAZE, maze_demos, gate_by_buffer_quality=True, policy_reward="logit", **TINY)
    with pytest.raises(TypeError, match="gate_by_buffer_quality must be True or False"):
        I2L("MlpPolicy", MAZE, maze_demos, gate_by_buffer_quality=1, **TINY)


# ---------------------------------------------------------------------- cloning the buffer (ours, #42)


def _buffer_of_one_action(model, action) -> np.ndarray:
    """Hold one 40-step trajectory of the maze's start states whose every action is ``action``; its states."""
    rng = np.random.default_rng(0)
    start = np.array([0.0, 0.6])
    obs = np.concatenate([rng.uniform(-0.05, 0.05, (41, 2)) + start, np.zeros((41, 2))], axis=1)
    trajectory = Trajectory(obs.astype(np.float32), np.tile(action, (40, 1)).astype(np.float32), None, True)
    model.surrogate.buffer = PriorityTrajectoryBuffer(model.surrogate.buffer.capacity)
    model.surrogate.buffer.offer([trajectory], lambda t: 1.0)
    return obs[:-1].astype(np.float32)


def test_cloning_the_buffer_pulls_the_policy_onto_its_actions_by_w_times_the_samples(maze_demos, tmp_path):
    target = np.array([0.7, -0.7], dtype=np.float32)
    model = I2L("MlpPolicy", MAZE, maze_demos, seed=0, buffer_bc_samples=4096, bc_kwargs={"batch_size": 64}, **TINY)
    trainer = model.trainer
    assert len(model.surrogate.buffer) == 0 and trainer.clone_buffer() == 0  # nothing held: nothing cloned
    states = _buffer_of_one_action(model, target)

    def error() -> float:
        actions, _ = model.predict(states, deterministic=True)
        return float(np.abs(actions - target).mean())

    before = error()
    assert trainer.clone_buffer() == 4096  # 64 minibatches of 64
    assert error() < 0.1 < before  # the policy's mean now takes the buffer's action

    gated = I2L(
        "MlpPolicy", MAZE, maze_demos, seed=0, buffer_bc_samples=4096, gate_by_buffer_quality=True,
        bc_kwargs={"batch_size": 64}, **TINY,
    )  # fmt: skip
    _buffer_of_one_action(gated, target)
    gated.trainer.set_imitation_weight(0.25)
    assert gated.trainer.clone_buffer() == 1024  # w times the samples
    gated.trainer.set_imitation_weight(0.3)
    assert gated.trainer.clone_buffer() == 1216  # whole minibatches within w times the samples (1,228.8)
    gated.trainer.set_imitation_weight(0.01)
    assert gated.trainer.clone_buffer() == 0  # less than a minibatch: nothing (a near-worthless buffer)
    gated.trainer.set_imitation_weight(0.0)
    assert gated.trainer.clone_buffer() == 0  # w = 0: nothing to imitate yet

    # Each round clones after the buffer's update, and the cloning's optimizer is saved with the model.
    model.learn(model.trainer.gen_train_timesteps)
    assert model.trainer.last_surrogate_stats["buffer_bc_samples"] == 4096  # the buffer holds at least ours
    model.save(tmp_path / "i2l.zip")
    loaded = I2L.load(tmp_path / "i2l.zip")
    assert loaded.trainer.buffer_bc_samples == 4096
    saved, restored = trainer.buffer_cloner.optimizer.state_dict(), loaded.trainer.buffer_cloner.optimizer.state_dict()
    for key, moments in saved["state"].items():
        th.testing.assert_close(restored["state"][key]["exp_avg"], moments["exp_avg"])


def test_cloning_the_buffer_is_refused_where_it_cannot_clone(maze_demos):
    with pytest.raises(ValueError, match="buffer_bc_samples"):
        I2L("MlpPolicy", MAZE, maze_demos, buffer_bc_samples=-1, **TINY)
    with pytest.raises(ValueError, match="VecNormalize is not supported"):
        venv = VecNormalize(make_vec_env(MAZE, n_envs=2, seed=0), norm_reward=False)
        I2L("MlpPolicy", venv, maze_demos, buffer_bc_samples=256, **TINY)
