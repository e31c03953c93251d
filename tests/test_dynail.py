"""DYNAIL against imitation's AIRL: its term's exact effect on both classes' logits, its clips, its data."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_odirl import AIRL, DYNAIL
from sb3_odirl.dynail import ClippedRewardNet, dynail_logit_offsets
from tests.test_odirl import MAZE, TINY, known_dd, logit_changes, record_disc_losses

TINY_CLASSIFIERS = dict(classifier_kwargs=dict(hidden_sizes=(16, 16), batch_size=32))


def test_dynail_logit_offsets_clip_dd_on_both_classes():
    dd_e, dd_g = th.tensor([-30.0, -1.0, 0.5, 25.0]), th.tensor([2.0, -12.0, 0.0, 4.0])
    e, g = dynail_logit_offsets(dd_e, dd_g, eta=3.0, dd_clip=5.0)
    th.testing.assert_close(e, th.tensor([-15.0, -3.0, 1.5, 15.0]))
    th.testing.assert_close(g, th.tensor([6.0, -15.0, 0.0, 12.0]))


def test_default_classifiers_are_dynails_and_see_the_demonstrations_once(maze_demos):
    model = DYNAIL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY)  # no classifier_kwargs: DYNAIL's own
    d = model.dynamics
    n_demo = sum(len(t.acts) for t in maze_demos)
    assert (d.hidden_sizes, d.input_noise, d.learning_rate) == ((256, 256), 1.0, 1e-3)
    assert (d.batch_size, d.buffer_size, d.n_source) == (TINY["demo_batch_size"], n_demo, n_demo)
    assert model.trainer.eta == 256.0 and model.trainer.dd_clip == 5.0 and model.trainer.reward_clip == 20.0


def test_fixed_dd_changes_both_classes_logits_by_eta_times_clipped_dd(maze_demos):
    eta, clip = 2.0, 5.0
    model = DYNAIL("MlpPolicy", MAZE, maze_demos, seed=0, eta=eta, dd_clip=clip, **TINY, **TINY_CLASSIFIERS)
    model.learn(256)
    trainer = model.trainer
    assert trainer.dd_active and model.dynamics.n_updates == TINY["n_disc_updates_per_round"]

    trainer.demo_minibatch_size = TINY["demo_batch_size"] // 4  # each minibatch gets its own rows' offsets
    model.dynamics.dd = known_dd
    for change, expert, gen, n, _ in logit_changes(trainer):
        dd_e, dd_g = (known_dd(x["obs"], x["acts"], x["next_obs"]) for x in (expert, gen))
        np.testing.assert_allclose(change[:n], eta * np.clip(dd_e, -clip, clip), atol=1e-4)
        np.testing.assert_allclose(change[n:], eta * np.clip(dd_g, -clip, clip), atol=1e-4)


def test_eta_zero_is_exactly_imitation_airl_and_takes_no_source_steps(maze_demos):
    airl = AIRL("MlpPolicy", MAZE, maze_demos, seed=3, **TINY)
    airl_losses = record_disc_losses(airl)
    airl.learn(3 * 256)
    dynail = DYNAIL("MlpPolicy", MAZE, maze_demos, seed=3, eta=0.0, **TINY, **TINY_CLASSIFIERS)
    dynail_losses = record_disc_losses(dynail)
    dynail.learn(3 * 256)
    assert dynail_losses == airl_losses  # bit for bit (the reward clip at 20 does not bind here)
    assert dynail.source_steps == 0 and dynail.dynamics.n_updates == 3 * TINY["n_disc_updates_per_round"]
    n_demo = sum(len(t.acts) for t in maze_demos)
    assert dynail.dynamics.n_source == n_demo  # B_source: the demonstrations, once
    assert dynail.dynamics.n_target == min(3 * 256, n_demo)  # B_target: the generator's transitions


def test_generator_reward_is_f_clipped_and_the_discriminator_trains_f(maze_demos):
    model = DYNAIL("MlpPolicy", MAZE, maze_demos, seed=0, reward_clip=0.5, **TINY, **TINY_CLASSIFIERS)
    trainer = model.trainer
    assert isinstance(trainer.reward_train, ClippedRewardNet) and trainer.reward_train.base is trainer._reward_net
    with th.no_grad():
        for p in trainer._reward_net.base.mlp.parameters():
            p.add_(th.randn_like(p) * 5)  # a reward far outside [-0.5, 0.5]
    d = maze_demos[0]
    args = (d.obs[:-1], d.acts, d.obs[1:], np.zeros(len(d.acts), dtype=bool))
    raw = trainer._reward_net.predict(*args)
    clipped = trainer.venv_wrapped.reward_fn(*args)  # what the generator is paid
    assert np.abs(raw).max() > 0.5
    np.testing.assert_allclose(clipped, np.clip(raw, -0.5, 0.5), rtol=1e-5, atol=1e-6)


def test_save_load_keeps_classifiers_and_settings(maze_demos, tmp_path):
    model = DYNAIL("MlpPolicy", MAZE, maze_demos, seed=1, eta=8.0, **TINY, **TINY_CLASSIFIERS)
    model.learn(256)
    model.save(tmp_path / "dynail.zip")
    loaded = DYNAIL.load(tmp_path / "dynail.zip")
    assert type(loaded.trainer).__name__ == "DYNAILTrainer" and loaded.trainer.eta == 8.0
    d = maze_demos[0]
    np.testing.assert_array_equal(
        model.dynamics.dd(d.obs[:-1], d.acts, d.obs[1:]), loaded.dynamics.dd(d.obs[:-1], d.acts, d.obs[1:])
    )
    assert loaded.num_timesteps == 256


def test_bad_settings_name_the_problem(maze_demos):
    with pytest.raises(ValueError, match="eta"):
        DYNAIL("MlpPolicy", MAZE, maze_demos, eta=-1.0, **TINY)
    with pytest.raises(ValueError, match="reward_clip"):
        DYNAIL("MlpPolicy", MAZE, maze_demos, reward_clip=0.0, **TINY)
