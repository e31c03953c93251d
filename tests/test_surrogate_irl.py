"""Surrogate IRL (issue #42): its defaults are the measured method, its reward is state-only and gated, it persists."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import yaml

from sb3_odirl import I2L, SurrogateIRL
from sb3_odirl.exploration import RandomNetworkDistillationBonus
from tests.test_i2l import ONE_THREAD, PAPER_MAZE, TINY_CRITIC, _first_rollout_rewards, zoo_train_on_the_paper_maze
from tests.test_odirl import MAZE, TINY

#: The I2L options that the benchmark's label "I2L (quality-gated exploration, state-only g, no BC start)" ran with
#: before the class existed: the class's defaults must build the same model.
I2L_FORM = dict(exploration_bonus={"beta": 2.0}, gate_by_buffer_quality=True, state_only=True, bc_pretrain_samples=0)


def test_the_defaults_are_the_measured_i2l_form_step_for_step(maze_demos):
    kwargs = dict(seed=5, buffer_size=2, **TINY, **TINY_CRITIC)
    # One after the other: each seeds the process's global streams when it is built, and learn draws from them.
    ours = SurrogateIRL("MlpPolicy", MAZE, maze_demos, **kwargs)
    assert isinstance(ours.exploration_bonus, RandomNetworkDistillationBonus) and ours.exploration_bonus.beta == 2.0
    assert ours.trainer.gate_by_buffer_quality and ours.trainer.imitation_weight == 0.0 and not ours.bc_pretrained
    ours.learn(2 * 256)
    i2l = I2L("MlpPolicy", MAZE, maze_demos, **I2L_FORM, **kwargs)
    i2l.learn(2 * 256)
    np.testing.assert_array_equal(ours.generator.rollout_buffer.rewards, i2l.generator.rollout_buffer.rewards)
    for a, b in zip(ours.generator.policy.parameters(), i2l.generator.policy.parameters(), strict=True):
        np.testing.assert_array_equal(a.detach().numpy(), b.detach().numpy())
    assert ours.trainer.imitation_weight == pytest.approx(i2l.trainer.imitation_weight)
    assert ours.buffer.scores == pytest.approx(i2l.buffer.scores)


def test_before_the_buffer_holds_an_episode_it_pays_the_bonus_alone(maze_demos):
    # w = 0: the learned reward is scaled to nothing and the bonus is paid at the full beta.
    kwargs = dict(seed=6, buffer_size=2, **TINY, **TINY_CRITIC)
    rewards = _first_rollout_rewards(SurrogateIRL("MlpPolicy", MAZE, maze_demos, **kwargs))
    without_bonus = _first_rollout_rewards(
        SurrogateIRL("MlpPolicy", MAZE, maze_demos, exploration_bonus=None, **kwargs)
    )
    np.testing.assert_allclose(without_bonus, 0.0, atol=1e-7)
    assert np.all(rewards > 0)  # a positive bonus at every step (the RND error over its running std)


def test_its_learned_reward_depends_on_the_state_alone(maze_demos):
    model = SurrogateIRL("MlpPolicy", MAZE, maze_demos, seed=7, buffer_size=2, **TINY, **TINY_CRITIC)
    model.learn(3 * 256)  # 300-step episodes: the buffer holds episodes and the discriminator has trained
    assert len(model.buffer) > 0 and model.trainer._disc_step > 0
    d = maze_demos[0]
    obs, next_obs = d.obs[:-1][:40], d.obs[1:][:40]
    g = [model.reward(obs, acts, next_obs, shaped=False) for acts in (d.acts[:40], -d.acts[:40])]
    np.testing.assert_array_equal(g[0], g[1])
    assert np.ptp(g[0]) > 0  # and it is not a constant


def test_save_load_in_a_fresh_process_keeps_the_class_and_its_options(maze_demos, tmp_path):
    model = SurrogateIRL("MlpPolicy", MAZE, maze_demos, seed=8, buffer_size=2, **TINY, **TINY_CRITIC)
    model.learn(3 * 256)
    path = tmp_path / "surrogate_irl.zip"
    model.save(path)
    obs = maze_demos[0].obs[:30]
    np.save(tmp_path / "obs.npy", obs)
    script = textwrap.dedent(
        f"""
        import json, numpy as np
        from sb3_odirl import SurrogateIRL
        m = SurrogateIRL.load({str(path)!r})
        o = np.load({str(tmp_path / "obs.npy")!r})
        print(json.dumps({{
            "actions": m.predict(o, deterministic=True)[0].tolist(),
            "w": m.trainer.imitation_weight, "beta": m.exploration_bonus.beta,
            "options": [m.trainer.gate_by_buffer_quality, m.bc_pretrained, m.buffer.scores],
        }}))
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, env=ONE_THREAD)
    assert out.returncode == 0, out.stderr[-3000:]
    loaded = json.loads(out.stdout.strip().splitlines()[-1])
    np.testing.assert_array_equal(loaded["actions"], model.predict(obs, deterministic=True)[0])
    w = model.trainer.imitation_weight
    assert loaded["w"] == pytest.approx(w) and loaded["beta"] == pytest.approx((1 - w) * 2.0)
    assert loaded["options"][:2] == [True, False] and loaded["options"][2] == pytest.approx(model.buffer.scores)
    with pytest.raises(TypeError, match=r"load it with sb3_odirl\.SurrogateIRL\.load"):  # not an I2L file
        I2L.load(path)


def test_a_policy_reward_the_gate_cannot_scale_is_refused_with_the_fix(maze_demos):
    with pytest.raises(ValueError, match="policy_reward='f'"):
        SurrogateIRL("MlpPolicy", MAZE, maze_demos, policy_reward="logit", **TINY)


def test_every_pairs_entry_inherits_i2l_and_changes_only_what_the_method_needs():
    import odirl_envs
    from sb3_odirl.zoo.integration import resolved_config

    own = {"OdirlPointMaze": {"bc_pretrain_samples": 0}, "OdirlPointMazeHardExploration": {"bc_pretrain_samples": 0}}
    own["OdirlHalfCheetah"] = {"policy_reward": "f", "normalize_reward_output": True}
    for name, pair in odirl_envs.PAIRS.items():
        env_id = pair.target_id
        ours, i2l = (yaml.safe_load(resolved_config(a, env_id).read_text())[env_id] for a in ("surrogate_irl", "i2l"))
        changed = {k: v for k, v in ours.items() if i2l.get(k, "unset") != v}
        assert changed == own.get(name, {}), env_id
    # The paper's maze: AIRL's entry starts from 500k BC samples, which this method must not.
    assert yaml.safe_load(resolved_config("airl", PAPER_MAZE).read_text())[PAPER_MAZE]["bc_pretrain_samples"] > 0


def test_the_zoo_and_the_benchmark_label_train_it(tmp_path):
    from sb3_odirl.benchmark.compare import main as compare_main
    from sb3_odirl.benchmark.methods import METHODS

    label = "I2L (quality-gated exploration, state-only g, no BC start)"
    assert METHODS[label] == ("surrogate_irl", {})
    tiny = ["n_steps:64", "n_envs:2", "batch_size:64", "n_epochs:1", "demo_batch_size:128", "critic_warmup_updates:5"]
    model = SurrogateIRL.load(zoo_train_on_the_paper_maze("surrogate_irl", tiny, tmp_path / "logs"))
    assert model.num_timesteps == 768 and not model.bc_pretrained and model.trainer.gate_by_buffer_quality

    bench = ["--env", PAPER_MAZE, "--seeds", "0", "--methods", label, "-n", "768", "--evals", "1", "--episodes", "1"]
    bench += ["--out", str(tmp_path / "bench"), "--models", str(tmp_path / "models"), "--set"]
    compare_main([*bench, *(kv.replace(":", "=") for kv in tiny)])
    run = json.loads(next((tmp_path / "bench").glob("*_seed0.json")).read_text())
    assert run["label"] == label and run["final"]["target_steps"] == 768
    assert 0.0 <= run["final"]["surrogate"]["imitation_weight"] <= 1.0
