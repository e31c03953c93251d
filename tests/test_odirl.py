"""ODIRL against imitation's AIRL, the DD term's exact effect on the logits, source accounting, API."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch as th
from imitation.algorithms.adversarial.airl import AIRL as ImitationAIRL
from imitation.data import rollout
from imitation.data.wrappers import RolloutInfoWrapper
from imitation.util import networks
from stable_baselines3 import TD3
from stable_baselines3.common.env_util import make_vec_env

import odirl_envs
from sb3_odirl import AIRL, GAIL, ODIRL, dd_logit_offsets
from sb3_odirl.odirl import CORRECTIONS, USES_GENERATOR_DD

MAZE = "OdirlPointMazeHardExploration-target-v0"
#: A tiny generator and discriminator: a round is 256 target steps.
TINY = dict(
    n_steps=256,
    batch_size=64,
    n_epochs=2,
    demo_batch_size=128,
    n_disc_updates_per_round=2,
    policy_kwargs=dict(net_arch=[16, 16]),
    reward_net_kwargs=dict(reward_hid_sizes=(16,), potential_hid_sizes=(16,)),
)
TINY_DD = dict(
    classifier_updates_per_round=5,
    dd_warmup_source=1,
    dd_warmup_updates=1,
    classifier_kwargs=dict(hidden_sizes=(16, 16), batch_size=32),
)


def record_disc_losses(model) -> list[float]:
    """Wrap the trainer's train_disc to keep every discriminator loss."""
    losses: list[float] = []
    train_disc = model.trainer.train_disc

    def recording(**kwargs):
        stats = train_disc(**kwargs)
        losses.append(stats["disc_loss"])
        return stats

    model.trainer.train_disc = recording
    return losses


def logit_changes(trainer):
    """For each discriminator minibatch of one fresh batch: the trainer's logits minus imitation AIRL's.

    Yields ``(change, expert samples, generator samples, n expert rows, logits args)``, where the
    samples are this minibatch's rows of the batch (imitation slices it in order); the labels are
    checked to be expert rows first, and the number of minibatches to be what imitation makes.
    """
    gen = trainer._gen_replay_buffer.sample(trainer.demo_batch_size)
    gen = {"obs": gen.obs, "acts": gen.acts, "next_obs": gen.next_obs, "dones": gen.dones}
    expert = {k: np.asarray(v) for k, v in trainer._next_expert_batch().items() if k in gen}
    n = trainer.demo_minibatch_size
    # Lazily, as imitation's train_disc does: each minibatch's offsets are set just before it is yielded.
    for i, batch in enumerate(trainer._make_disc_train_batches(gen_samples=gen, expert_samples=expert)):
        assert batch["labels_expert_is_one"][:n].all() and not batch["labels_expert_is_one"][n:].any()
        args = (batch["state"], batch["action"], batch["next_state"], batch["done"], batch["log_policy_act_prob"])
        with th.no_grad(), networks.evaluating(trainer._reward_net):  # RunningNorm must not move between calls
            logits = trainer.logits_expert_is_high(*args)
            airl = ImitationAIRL.logits_expert_is_high(trainer, *args)
        rows = slice(i * n, (i + 1) * n)
        yield (
            (logits - airl).numpy(),
            {k: v[rows] for k, v in expert.items()},
            {k: v[rows] for k, v in gen.items()},
            n,
            args,
        )
    assert i + 1 == trainer.demo_batch_size // n


def known_dd(obs, acts, next_obs):
    """A known DD of all three of (s, a, s'), large enough that the variants' clip matters."""
    return 20.0 * np.asarray(obs)[:, 1] + 7.0 * np.asarray(acts)[:, 0] - 5.0 * np.asarray(next_obs)[:, 0]


def test_alpha_zero_is_exactly_imitation_airl(maze_demos):
    airl = AIRL("MlpPolicy", MAZE, maze_demos, seed=3, **TINY)
    assert type(airl.trainer) is ImitationAIRL
    airl_losses = record_disc_losses(airl)
    airl.learn(3 * 256)
    odirl = ODIRL("MlpPolicy", MAZE, maze_demos, seed=3, alpha=0.0, **TINY, **TINY_DD)
    odirl_losses = record_disc_losses(odirl)
    odirl.learn(3 * 256)
    assert len(airl_losses) == 6
    assert odirl_losses == airl_losses  # bit for bit: ODIRL's own streams leave AIRL's untouched
    assert odirl.source_steps == 3 * 256 // 30 and odirl.dynamics.n_updates == 15  # and the ODIRL parts did run
    obs = maze_demos[0].obs[:20]
    np.testing.assert_array_equal(airl.predict(obs, deterministic=True)[0], odirl.predict(obs, deterministic=True)[0])


def test_same_seed_same_odirl_run_with_dd_active(maze_demos):
    def run():
        model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=5, alpha=10.0, **TINY, **TINY_DD)
        losses = record_disc_losses(model)
        model.learn(3 * 256)
        assert model.trainer.dd_active
        d = model.dynamics
        return losses, d.source_buffer.observations[: d.n_source, 0].copy()

    (losses_a, source_a), (losses_b, source_b) = run(), run()
    np.testing.assert_array_equal(source_a, source_b)  # the source rollouts are seeded
    assert losses_a == losses_b


def test_generator_dd_is_skipped_only_where_it_cannot_matter():
    """ODIRL skips DD on generator samples outside USES_GENERATOR_DD: their offsets must not depend on it."""
    dd_e = th.tensor([-3.0, 1.0])
    for correction in CORRECTIONS:
        _, g1 = dd_logit_offsets(dd_e, th.tensor([2.0, -5.0]), 1.0, correction)
        _, g2 = dd_logit_offsets(dd_e, th.zeros(2), 1.0, correction)
        assert (not th.equal(g1, g2)) == (correction in USES_GENERATOR_DD)


def test_dd_logit_offsets_by_correction():
    dd_e, dd_g = th.tensor([-30.0, -1.0, 0.5, 25.0]), th.tensor([2.0, -12.0, 0.0, 4.0])
    e, g = dd_logit_offsets(dd_e, dd_g, alpha=2.0, correction="paper", dd_clip=10)
    th.testing.assert_close(e, 2.0 * dd_e)  # the paper's: not clipped
    th.testing.assert_close(g, th.zeros(4))
    e, g = dd_logit_offsets(dd_e, dd_g, alpha=2.0, correction="consistent", dd_clip=10)
    th.testing.assert_close(e, th.tensor([20.0, 2.0, -1.0, -20.0]))
    th.testing.assert_close(g, th.tensor([-4.0, 20.0, 0.0, -8.0]))
    e, g = dd_logit_offsets(dd_e, dd_g, alpha=2.0, correction="expert_neg", dd_clip=10)
    th.testing.assert_close(e, th.tensor([20.0, 2.0, -1.0, -20.0]))
    th.testing.assert_close(g, th.zeros(4))
    with pytest.raises(ValueError, match="correction must be one of"):
        dd_logit_offsets(dd_e, dd_g, 1.0, "both")


@pytest.mark.parametrize("minibatch", [None, 32])
@pytest.mark.parametrize("correction", ["paper", "consistent", "expert_neg"])
def test_fixed_dd_changes_the_discriminator_logits_exactly_as_the_correction_says(correction, minibatch, maze_demos):
    alpha, clip = 3.0, 10.0
    model = ODIRL(
        "MlpPolicy", MAZE, maze_demos, seed=0, alpha=alpha, correction=correction, dd_clip=clip, **TINY, **TINY_DD
    )
    model.learn(256)  # fills the generator buffer and the DD buffers
    trainer = model.trainer
    if minibatch is not None:  # imitation's minibatches: each gets its own rows' offsets
        trainer.demo_minibatch_size = minibatch

    model.dynamics.dd = known_dd
    assert trainer.dd_active
    for change, expert, gen, n, batch_args in logit_changes(trainer):
        args = batch_args  # the last minibatch's, for the check below
        dd_e = known_dd(expert["obs"], expert["acts"], expert["next_obs"])
        dd_g = known_dd(gen["obs"], gen["acts"], gen["next_obs"])
        if correction == "paper":
            expected_e, expected_g = alpha * dd_e, np.zeros(n)
        elif correction == "consistent":
            expected_e, expected_g = -alpha * np.clip(dd_e, -clip, clip), -alpha * np.clip(dd_g, -clip, clip)
        else:
            expected_e, expected_g = -alpha * np.clip(dd_e, -clip, clip), np.zeros(n)
        np.testing.assert_allclose(change[:n], expected_e, rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(change[n:], expected_g, rtol=1e-5, atol=1e-4)
    # Outside a discriminator step the logits are AIRL's.
    with th.no_grad(), networks.evaluating(trainer.reward_train):
        th.testing.assert_close(
            trainer.logits_expert_is_high(*args), ImitationAIRL.logits_expert_is_high(trainer, *args)
        )


def test_expert_support_is_the_share_of_expert_points_inside_both_buffers(maze_demos):
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY, **TINY_DD)
    rng = np.random.default_rng(0)
    obs, acts, next_obs = rng.normal(size=(400, 4)), rng.uniform(-1, 1, (400, 2)), rng.normal(size=(400, 4))
    model.dynamics.add_source(obs, acts, next_obs)
    model.dynamics.add_target(obs, acts, next_obs)
    trainer = model.trainer
    far = obs + 100.0 * obs.std(0)  # a hundred of the target buffer's stds away in every entry

    def support(expert_obs):
        trainer._dd_log_obs = (expert_obs, acts, next_obs)
        return trainer.expert_support(max_points=400)

    assert support(obs) == 1.0
    assert support(far) == 0.0
    assert support(np.concatenate([obs[:200], far[200:]])) == 0.5


def test_dd_stays_off_during_warm_up(maze_demos):
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, alpha=5.0, **TINY, **{**TINY_DD, "dd_warmup_source": 10_000})
    model.learn(512)
    assert model.dynamics.n_updates > 0 and not model.trainer.dd_active
    e, g = model.trainer._offsets(model.trainer._next_expert_batch(), {"obs": np.zeros((4, 4))})
    assert not e.any() and not g.any()


def test_dd_is_read_only_from_trained_classifiers_whatever_the_warm_up(maze_demos):
    no_warm_up = {**TINY_DD, "dd_warmup_source": 0, "dd_warmup_updates": 0}
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, alpha=5.0, source_ratio=600, **TINY, **no_warm_up)
    model.learn(256)  # shorter than source_ratio: no source transition, so nothing to train the classifiers on
    assert model.source_steps == 0 and model.dynamics.n_updates == 0 and not model.trainer.dd_active
    model.learn(512)  # the first source step comes at 600 target steps: the third round trains, the second not
    assert model.source_steps == 1 and model.dynamics.n_updates == TINY_DD["classifier_updates_per_round"]
    assert model.trainer.dd_active


def test_classifier_update_interval_trains_one_step_per_interval_of_target_steps(maze_demos, tmp_path):
    interval = dict(TINY_DD, classifier_update_interval=600)  # rounds of 256 target steps
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, alpha=5.0, **TINY, **interval)
    dd_active = []
    train_classifiers = model.trainer.train_classifiers
    model.trainer.train_classifiers = lambda: (train_classifiers(), dd_active.append(model.trainer.dd_active))[0]
    updates = []
    for _ in range(5):
        model.learn(256)
        updates.append(model.dynamics.n_updates)
    assert updates == [0, 0, 1, 1, 2]  # 1280 // 600 after five rounds; classifier_updates_per_round=5 ignored
    assert dd_active == [False, False, True, True, True]  # DD only from trained classifiers (dd_warmup_updates=1)
    model.save(tmp_path / "m.zip")
    loaded = ODIRL.load(tmp_path / "m.zip", env=MAZE)
    assert loaded.trainer.classifier_update_interval == 600 and loaded.dynamics.n_updates == 2
    with pytest.raises(ValueError, match="dd_warmup_updates >= 1"):
        ODIRL("MlpPolicy", MAZE, maze_demos, **TINY, **{**interval, "dd_warmup_updates": 0})
    with pytest.raises(ValueError, match="classifier_update_interval must be >= 1"):
        ODIRL("MlpPolicy", MAZE, maze_demos, **TINY, **{**interval, "classifier_update_interval": 0})


def test_source_steps_follow_the_ratio_and_respect_the_budget(maze_demos):
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, source_ratio=7, **TINY, **TINY_DD)
    for rounds in (1, 2, 3):
        model.learn(256)
        assert model.num_timesteps == 256 * rounds
        assert model.source_steps == (256 * rounds) // 7
        assert model.dynamics.n_source == model.source_steps
        assert model.dynamics.n_target == model.num_timesteps
    capped = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, source_ratio=2, source_budget=300, **TINY, **TINY_DD)
    capped.learn(3 * 256)
    assert capped.source_steps == 300 and capped.dynamics.n_source == 300  # 128, 256, then capped at 300
    assert capped.num_timesteps == 768  # training went on


@pytest.mark.parametrize("algo_env", [("PPO", MAZE), ("PPO", "CartPole-v1"), ("SAC", MAZE)])
def test_source_actions_are_what_predict_would_sample(algo_env):
    """The source rollouts' action helper draws and clips (or unsquashes) exactly as SB3's predict."""
    import stable_baselines3

    from sb3_odirl.callbacks import sampled_actions

    algo, env_id = algo_env
    model = getattr(stable_baselines3, algo)("MlpPolicy", make_vec_env(env_id, n_envs=2, seed=0), seed=0)
    obs = model.get_env().reset()
    th.manual_seed(5)
    expected = [model.predict(obs, deterministic=False)[0] for _ in range(20)]
    th.manual_seed(5)
    model.policy.set_training_mode(False)
    got = [sampled_actions(model.policy, obs) for _ in range(20)]
    np.testing.assert_array_equal(np.stack(got), np.stack(expected))
    assert model.get_env().action_space.contains(got[0][0])


@pytest.mark.parametrize("cls", [AIRL, ODIRL])
def test_logit_policy_reward_is_f_minus_log_pi(cls, maze_demos, tmp_path):
    """policy_reward='logit' / 'softplus': the generator's rewards are f - log pi of the sampled actions,
    or its softplus -log(1 - D) (the paper's code), step by step."""
    models = {}
    for policy_reward in ("f", "logit", "softplus"):
        extra = TINY_DD if cls is ODIRL else {}
        models[policy_reward] = cls("MlpPolicy", MAZE, maze_demos, seed=0, policy_reward=policy_reward, **TINY, **extra)
        models[policy_reward].learn(256)  # one round: the same policy and actions (the maze's horizon is 300)
    f, logit, softplus = (models[k].generator.rollout_buffer for k in ("f", "logit", "softplus"))
    np.testing.assert_array_equal(logit.actions, f.actions)
    np.testing.assert_array_equal(softplus.actions, f.actions)
    np.testing.assert_allclose(logit.rewards, f.rewards - f.log_probs, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(softplus.rewards, np.logaddexp(0.0, f.rewards - f.log_probs), rtol=1e-5, atol=1e-6)
    assert np.abs(f.log_probs).mean() > 0.1  # the term is not negligible here
    assert (softplus.rewards > 0).all() and np.abs(softplus.rewards - logit.rewards).max() > 0.01
    for policy_reward in ("logit", "softplus"):
        models[policy_reward].save(tmp_path / f"{policy_reward}.zip")
        loaded = cls.load(tmp_path / f"{policy_reward}.zip")
        assert loaded.policy_reward == policy_reward
        (callback,) = [
            c for c in loaded.trainer.gen_callback.callbacks if type(c).__name__ == "PolicyLogitRewardCallback"
        ]
        assert callback.softplus == (policy_reward == "softplus")


def test_gail_logit_policy_reward_is_the_unsaturated_logit(maze_demos, tmp_path):
    """GAIL(policy_reward='logit'): the generator's rewards are the logit whose softplus imitation's GAIL uses."""
    from sb3_odirl.baselines import LogitRewardGAILTrainer
    from tests.test_normalization import GAIL_TINY

    models = {}
    for policy_reward in ("softplus", "logit"):  # each built and trained before the next (one global RNG)
        models[policy_reward] = GAIL("MlpPolicy", MAZE, maze_demos, seed=0, policy_reward=policy_reward, **GAIL_TINY)
        models[policy_reward].learn(256)  # one round: the same initial discriminator, policy and actions
    softplus, logit = (models[k].generator.rollout_buffer for k in ("softplus", "logit"))
    np.testing.assert_array_equal(logit.actions, softplus.actions)
    np.testing.assert_allclose(np.logaddexp(0.0, logit.rewards), softplus.rewards, rtol=1e-5, atol=1e-6)
    assert (logit.rewards < 0).any() and (softplus.rewards > 0).all()  # the logit is not softplus'd again
    models["logit"].save(tmp_path / "gail.zip")
    loaded = GAIL.load(tmp_path / "gail.zip")
    assert loaded.policy_reward == "logit" and isinstance(loaded.trainer, LogitRewardGAILTrainer)
    obs = models["logit"].demonstrations[0].obs
    acts = models["logit"].demonstrations[0].acts
    np.testing.assert_allclose(loaded.reward(obs[:-1], acts, obs[1:]), models["logit"].reward(obs[:-1], acts, obs[1:]))
    with pytest.raises(ValueError, match="softplus"):
        GAIL("MlpPolicy", MAZE, maze_demos, policy_reward="f", **GAIL_TINY)


def test_logit_policy_reward_refuses_what_it_cannot_do(maze_demos):
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecNormalize

    with pytest.raises(ValueError, match="one of"):
        AIRL("MlpPolicy", MAZE, maze_demos, policy_reward="log_d")
    with pytest.raises(ValueError, match="on-policy generator"):
        AIRL("MlpPolicy", MAZE, maze_demos, policy_reward="logit", generator_class=SAC, demo_batch_size=64)
    with pytest.raises(ValueError, match="'softplus' with normalize_reward_output"):
        AIRL("MlpPolicy", MAZE, maze_demos, policy_reward="softplus", normalize_reward_output=True, **TINY)
    with pytest.raises(ValueError, match="norm_reward"):
        AIRL("MlpPolicy", VecNormalize(make_vec_env(MAZE, n_envs=1)), maze_demos, policy_reward="logit", **TINY)


def test_learn_completes_partial_rounds_as_sb3_does(maze_demos):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY)
    model.learn(100)  # less than one round of 256: one whole round, as PPO.learn collects one whole rollout
    assert model.num_timesteps == 256
    model.learn(300)  # 1.2 rounds: two more
    assert model.num_timesteps == 768


def test_pair_defaults_source_env_ratio_and_demonstrations(maze_demos):
    model = ODIRL("MlpPolicy", MAZE, maze_demos, **TINY, **TINY_DD)
    assert model.source_ratio == 30  # the paper's r for PointMaze
    assert model.source_env.get_attr("spec")[0].id == "OdirlPointMazeHardExploration-source-v0"


def test_continuing_a_loaded_model_without_its_buffers_warns_that_dd_is_off(tmp_path, maze_demos):
    import warnings

    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, alpha=5.0, **TINY, **TINY_DD).learn(256)
    assert model.trainer.dd_active
    model.save(tmp_path / "m.zip")
    model.save_replay_buffer(tmp_path / "buffers.pkl")
    bare = ODIRL.load(tmp_path / "m.zip")
    assert not bare.trainer.dd_active  # the classifiers are trained, but B_source is empty
    with pytest.warns(UserWarning, match=r"B_source and B_target are empty.*load_replay_buffer\(path\) after"):
        bare.learn(256)
    resumed = ODIRL.load(tmp_path / "m.zip")
    resumed.load_replay_buffer(tmp_path / "buffers.pkl")
    assert resumed.trainer.dd_active
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*B_source and B_target are empty")
        resumed.learn(256)


def test_save_load_round_trip_in_a_fresh_process(tmp_path, maze_demos):
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=1, alpha=1.0, correction="consistent", **TINY, **TINY_DD)
    model.learn(512)
    path = tmp_path / "odirl.zip"
    model.save(path)
    obs = maze_demos[0].obs[:30]
    acts, next_obs = maze_demos[0].acts[:30], maze_demos[0].obs[1:31]
    np.save(tmp_path / "batch.npy", np.concatenate([obs, acts, next_obs], axis=1))
    code = textwrap.dedent(f"""
        import numpy as np
        from sb3_odirl import ODIRL
        model = ODIRL.load({str(path)!r})
        b = np.load({str(tmp_path / "batch.npy")!r})
        obs, acts, nxt = b[:, :4], b[:, 4:6], b[:, 6:]
        np.save({str(tmp_path / "out.npy")!r}, np.concatenate([model.predict(obs, deterministic=True)[0],
                model.reward(obs, acts, nxt)[:, None], model.reward(obs, acts, nxt, shaped=False)[:, None],
                model.dynamics.dd(obs, acts, nxt)[:, None]], axis=1))
        print(model.num_timesteps, model.source_steps, model.trainer.correction, model.trainer.alpha)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["512", str(512 // 30), "consistent", "1.0"]
    fresh = np.load(tmp_path / "out.npy")
    np.testing.assert_allclose(fresh[:, :2], model.predict(obs, deterministic=True)[0], rtol=1e-6)
    np.testing.assert_allclose(fresh[:, 2], model.reward(obs, acts, next_obs), rtol=1e-6)
    np.testing.assert_allclose(fresh[:, 3], model.reward(obs, acts, next_obs, shaped=False), rtol=1e-6)
    np.testing.assert_allclose(fresh[:, 4], model.dynamics.dd(obs, acts, next_obs), rtol=1e-6)
    # A loaded model trains on (without its buffers, and says what that means for DD).
    again = ODIRL.load(path)
    with pytest.warns(UserWarning, match="B_source and B_target are empty"):
        again.learn(256)
    assert again.num_timesteps == 768
    with pytest.raises(TypeError, match="holds a ODIRL model"):
        AIRL.load(path)


def random_demos(env_id: str, min_timesteps: int = 200):
    venv = make_vec_env(env_id, n_envs=1, seed=0, wrapper_class=RolloutInfoWrapper)
    until = rollout.make_sample_until(min_timesteps=min_timesteps, min_episodes=1)
    trajs = rollout.rollout(None, venv, until, rng=np.random.default_rng(0))
    venv.close()
    return trajs


@pytest.mark.parametrize("target", ["OdirlHalfCheetah-target-v0", "OdirlAnt-target-v0", MAZE])
@pytest.mark.parametrize("cls", [ODIRL, AIRL, GAIL])
def test_smoke_learn_on_every_pair(cls, target):
    source = target.replace("-target-", "-source-")
    demos = random_demos(source)
    extra = TINY_DD if cls is ODIRL else {}
    settings = {**TINY, "n_steps": 128, "demo_batch_size": 64}
    if cls is GAIL:  # an unshaped reward net: one MLP
        settings["reward_net_kwargs"] = dict(hid_sizes=(16,))
    model = cls("MlpPolicy", target, demos, seed=0, **settings, **extra)
    model.learn(256)
    assert model.num_timesteps == 256
    if cls is ODIRL:  # every target step into B_target, one source step per source_ratio of them
        ratio = odirl_envs.pair_of(target).source_ratio
        assert model.dynamics.n_target == 256 and model.source_steps == model.dynamics.n_source == int(256 // ratio)
    action, _ = model.predict(demos[0].obs[:3])
    assert action.shape == (3, *model.env.action_space.shape)


def test_source_buffer_holds_source_transitions_and_target_buffer_target_ones():
    """B_source is stepped in the source and B_target in the target: each replays in its own domain only."""
    pair = odirl_envs.PAIRS["OdirlHalfCheetah"]  # every transition with a[0] or a[3] != 0 differs between them
    settings = {**TINY, "n_steps": 128, "demo_batch_size": 64}
    model = ODIRL(
        "MlpPolicy", pair.target_id, random_demos(pair.source_id), seed=0, source_ratio=4, **settings, **TINY_DD
    )
    model.learn(256)
    d = model.dynamics
    assert d.n_target == model.trainer.target_callback.n_target_steps == 256
    assert d.n_source == model.source_steps == 256 // 4
    for buffer, n, own, other in (
        (d.source_buffer, d.n_source, pair.source_id, pair.target_id),
        (d.target_buffer, d.n_target, pair.target_id, pair.source_id),
    ):
        obs, acts, next_obs = buffer.observations[:n, 0], buffer.actions[:n, 0], buffer.next_observations[:n, 0]
        np.testing.assert_allclose(odirl_envs.replay_transitions(own, obs, acts), next_obs, atol=1e-6)
        miss = np.abs(odirl_envs.replay_transitions(other, obs, acts) - next_obs).max(axis=1)
        assert (miss > 1e-3).mean() > 0.9


def test_dd_never_enters_the_generators_reward(maze_demos):
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, alpha=100.0, **TINY, **TINY_DD)
    model.learn(256)
    trainer = model.trainer
    assert trainer.dd_active
    reward_fn = trainer.venv_wrapped.reward_fn
    assert reward_fn.net is trainer.reward_train  # AIRL's f: the logit offsets are not part of it
    t = rollout.flatten_trajectories(maze_demos)
    batch = (t.obs[:64], t.acts[:64], t.next_obs[:64], t.dones[:64])
    before = reward_fn(*batch)
    model.dynamics.dd = lambda obs, acts, next_obs: np.full(len(obs), 1e3)
    np.testing.assert_array_equal(reward_fn(*batch), before)
    assert next(logit_changes(trainer))[0][:64].min() == pytest.approx(100.0 * 1e3)  # while the logits move


@pytest.mark.filterwarnings("ignore::sb3_odirl.validation.DegenerateSettingWarning")  # Pendulum is both domains
def test_a_target_outside_the_pairs_needs_its_source_and_ratio_named():
    demos = random_demos("Pendulum-v1")
    target = make_vec_env("Pendulum-v1", n_envs=1, seed=0, wrapper_class=RolloutInfoWrapper)
    small = {**TINY, "demo_batch_size": 64}
    with pytest.raises(ValueError, match="is not a registered pair's target; pass `source_env=`"):
        ODIRL("MlpPolicy", target, demos, **small)
    with pytest.raises(ValueError, match="Pass `source_ratio=`"):
        ODIRL("MlpPolicy", target, demos, source_env="Pendulum-v1", **small)
    model = ODIRL("MlpPolicy", target, demos, source_env="Pendulum-v1", source_ratio=8, **small, **TINY_DD)
    assert model.learn(256).source_steps == 256 // 8
    with pytest.raises(TypeError, match="No replay is known for PendulumEnv"):
        ODIRL("MlpPolicy", target, demos, source_env="Pendulum-v1", source_ratio=8, dd_estimator="replay", **small)


def test_bad_input_fails_before_training(maze_demos):
    cheetah_demos = random_demos("OdirlHalfCheetah-source-v0")
    with pytest.raises(ValueError, match="observation_spaces differ"):
        ODIRL("MlpPolicy", MAZE, maze_demos, source_env="OdirlHalfCheetah-source-v0", **TINY)
    with pytest.raises(ValueError, match=r"Demonstration observations have shape \(17,\), the env's are \(4,\)"):
        ODIRL("MlpPolicy", MAZE, cheetah_demos, **TINY)
    with pytest.raises(ValueError, match="hold 1200 transitions, fewer than demo_batch_size=2048"):
        AIRL("MlpPolicy", MAZE, maze_demos, demo_batch_size=2048)
    with pytest.raises(ValueError, match="demonstrations are empty"):
        AIRL("MlpPolicy", MAZE, [], **TINY)
    with pytest.raises(ValueError, match="alpha must be >= 0"):
        ODIRL("MlpPolicy", MAZE, maze_demos, alpha=-1.0)
    with pytest.raises(ValueError, match="source_ratio must be >= 1"):
        ODIRL("MlpPolicy", MAZE, maze_demos, source_ratio=0.5)
    with pytest.raises(ValueError, match="correction must be one of"):
        ODIRL("MlpPolicy", MAZE, maze_demos, correction="flipped")
    with pytest.raises(TypeError, match=r"needs a stochastic generator policy.*TD3Policy"):
        ODIRL("MlpPolicy", MAZE, maze_demos, generator_class=TD3, **TINY_DD)
    with pytest.raises(
        ValueError, match=r"Unknown env id 'OdirlHopper-target-v0'.*OdirlPointMazeHardExploration-source-v0"
    ):
        ODIRL("MlpPolicy", "OdirlHopper-target-v0", maze_demos)
    with pytest.raises(ValueError, match="total_timesteps must be >= 1"):
        AIRL("MlpPolicy", MAZE, maze_demos, **TINY).learn(0)
    with pytest.raises(FileNotFoundError, match="No demonstrations at"):
        AIRL("MlpPolicy", MAZE, "/nonexistent/demos", **TINY)


def test_sb3_callbacks_see_every_target_step_and_report_ground_truth(maze_demos, tmp_path):
    import gymnasium as gym
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.monitor import Monitor

    eval_env = Monitor(gym.make(MAZE))
    callback = EvalCallback(eval_env, eval_freq=128, n_eval_episodes=1, log_path=str(tmp_path), verbose=0)
    checkpoints = CheckpointCallback(save_freq=256, save_path=str(tmp_path / "ckpt"))
    model = ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY, **TINY_DD)
    model.learn(512, callback=[callback, checkpoints], progress_bar=True)
    results = np.load(tmp_path / "evaluations.npz")
    assert results["timesteps"].tolist() == [128, 256, 384, 512]
    assert np.all(results["results"] < 0)  # the ground-truth reward: minus the distance to the goal
    # Exactly the returns the raw env's Monitor recorded for the evaluation episodes.
    np.testing.assert_allclose(results["results"][:, 0], eval_env.get_episode_rewards()[-4:], rtol=1e-6)
    assert callback.n_calls == 512 and callback.model is model
    # The checkpoints are whole ODIRL models, not the generator alone.
    assert ODIRL.load(tmp_path / "ckpt" / "rl_model_512_steps.zip").num_timesteps == 512


def test_vec_normalize_raw_for_the_discriminator_normalized_for_the_policy(maze_demos):
    from stable_baselines3.common.vec_env import VecNormalize

    norm = VecNormalize(make_vec_env(MAZE, n_envs=2, seed=0), norm_reward=True)
    model = ODIRL("MlpPolicy", norm, maze_demos, seed=0, **TINY, **TINY_DD)
    model.learn(2 * 512)
    assert model.get_vec_normalize_env() is norm and model.generator.get_env() is norm
    assert norm.obs_rms.count > 1000  # the statistics in use are the user's object's
    # imitation's generator samples (what the discriminator sees, below VecNormalize) are raw;
    # the DD target buffer holds the same raw transitions.
    trainer, n = model.trainer, 512
    gen = trainer._gen_replay_buffer._buffer  # the last round's transitions
    gen_obs, gen_next = gen._arrays["obs"][:n], gen._arrays["next_obs"][:n]
    buf = model.dynamics.target_buffer
    dd_obs, dd_next = buf.observations[buf.pos - n : buf.pos, 0], buf.next_observations[buf.pos - n : buf.pos, 0]

    def rows(a):
        return a[np.lexsort(a.T[::-1])]

    np.testing.assert_array_equal(rows(dd_obs), rows(gen_obs))
    np.testing.assert_allclose(rows(dd_next), rows(gen_next), atol=1e-5)  # terminal s' un-normalized
    assert np.abs(gen_obs[:, :2]).max() <= 3.0  # positions in the maze, as in the demonstrations
    # The discriminator's log pi is the policy's on the observations it acts on (normalized).
    obs_th, acts_th = th.as_tensor(gen_obs[:8]), th.as_tensor(gen._arrays["acts"][:8])
    with th.no_grad():
        got = trainer._get_log_policy_act_prob(obs_th, acts_th)
        _, expected, _ = model.policy.evaluate_actions(th.as_tensor(norm.normalize_obs(gen_obs[:8])), acts_th)
    th.testing.assert_close(got, expected)


@pytest.mark.parametrize("cls", [AIRL, GAIL])
def test_disc_stats_are_the_last_rounds_means_of_what_imitation_computed(cls, maze_demos):
    kwargs = {k: v for k, v in TINY.items() if cls is AIRL or k != "reward_net_kwargs"}
    model = cls("MlpPolicy", MAZE, maze_demos, seed=0, **kwargs)
    seen = []
    train_disc = model.trainer.train_disc

    def recorded(*args, **kw):
        seen.append(train_disc(*args, **kw))
        return seen[-1]

    model.trainer.train_disc = recorded
    assert model.disc_stats == {}
    model.learn(2 * model.trainer.gen_train_timesteps)
    last_round = seen[-TINY["n_disc_updates_per_round"] :]
    for key in ("disc_loss", "disc_acc_expert", "disc_acc_gen"):
        assert model.disc_stats[key] == pytest.approx(np.mean([st[key] for st in last_round]))
    assert 0 <= model.disc_stats["disc_acc_gen"] <= 1 and 0 <= model.disc_stats["disc_acc_expert"] <= 1
    assert ("neg_log_pi_gen" in model.disc_stats) == (cls is AIRL)  # GAIL's logit has no log pi


@pytest.mark.parametrize("cls", [AIRL, ODIRL])
def test_disc_stats_split_the_logit_into_f_and_log_pi_on_each_class(cls, maze_demos):
    """The logit's terms on the last discriminator batch; a narrow policy finds the expert's actions improbable."""
    extra = TINY_DD if cls is ODIRL else {}
    kwargs = {**TINY, "policy_kwargs": dict(net_arch=[16, 16], log_std_init=-2.0)}
    model = cls("MlpPolicy", MAZE, maze_demos, seed=0, **kwargs, **extra)
    batches = []
    make_batches = model.trainer._make_disc_train_batches

    def seen(**kw):
        for batch in make_batches(**kw):
            batches.append(batch)
            yield batch

    model.trainer._make_disc_train_batches = seen  # outside the facade's own recording: both see each batch
    model.learn(2 * model.trainer.gen_train_timesteps)
    last = batches[-1]
    expert = last["labels_expert_is_one"].bool()
    net = model.trainer._reward_net.eval()
    with th.no_grad():
        f = net(last["state"], last["action"], last["next_state"], last["done"])
    stats = model.disc_stats
    assert stats["f_expert"] == pytest.approx(f[expert].mean().item(), rel=1e-5)
    assert stats["f_gen"] == pytest.approx(f[~expert].mean().item(), rel=1e-5)
    assert stats["neg_log_pi_expert"] == pytest.approx(-last["log_policy_act_prob"][expert].mean().item(), rel=1e-5)
    # The generator's own actions: -log pi is about the Gaussian's entropy at its std (e^-2, so negative).
    std = model.generator.policy.log_std.detach().exp()
    entropy = float(th.log(std * np.sqrt(2 * np.pi * np.e)).sum())
    assert stats["neg_log_pi_gen"] == pytest.approx(entropy, abs=0.5) and entropy < 0
    # The scripted expert's actions lie many of those stds from the untrained policy's means.
    assert stats["neg_log_pi_expert"] > stats["neg_log_pi_gen"] + 5
