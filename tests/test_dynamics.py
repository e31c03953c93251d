"""The DD estimator against analytic ground truth, and its contract."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_odirl.dynamics import DynamicsDifference, dd_from_logits

BOX2 = spaces.Box(-np.inf, np.inf, (2,))
ACT2 = spaces.Box(-1.0, 1.0, (2,))
SIGMA = 0.5  # std of the transition noise
B_SOURCE = np.eye(2)
B_TARGET = np.array([[0.5, 0.0], [0.0, 1.5]])


def linear_gaussian(B: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """s ~ N(0, I), a ~ U[-1, 1]^2, s' = s + B a + SIGMA * eps: same (s, a) law in both domains."""
    s = rng.normal(size=(n, 2))
    a = rng.uniform(-1, 1, size=(n, 2))
    return s, a, s + a @ B.T + SIGMA * rng.normal(size=(n, 2))


def analytic_dd(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    def log_p(B):
        return -0.5 * np.sum((s2 - s - a @ B.T) ** 2, axis=1) / SIGMA**2

    return log_p(B_TARGET) - log_p(B_SOURCE)


def trained_estimator(b_target: np.ndarray, seed: int = 0, n_updates: int = 500) -> DynamicsDifference:
    rng = np.random.default_rng(100 + seed)
    est = DynamicsDifference(BOX2, ACT2, seed=seed)  # default architecture and noise
    est.add_source(*linear_gaussian(B_SOURCE, 20_000, rng))
    est.add_target(*linear_gaussian(b_target, 20_000, rng))
    est.train(n_updates)
    return est


def held_out(b_target: np.ndarray, n: int = 2000) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(7)
    parts = zip(linear_gaussian(B_SOURCE, n, rng), linear_gaussian(b_target, n, rng), strict=True)
    return tuple(np.concatenate(p) for p in parts)


def test_dd_matches_the_analytic_log_density_ratio():
    est = trained_estimator(B_TARGET)
    s, a, s2 = held_out(B_TARGET)
    truth, estimate = analytic_dd(s, a, s2), est.dd(s, a, s2)
    assert estimate.shape == (len(s),) and estimate.dtype == np.float64
    assert np.corrcoef(truth, estimate)[0, 1] >= 0.9
    assert abs(np.mean(estimate - truth)) < 0.1 * truth.std()
    # The SA classifier cannot tell the domains apart: (s, a) has the same law in both.
    assert est.last_stats["sa_accuracy"] < 0.6
    assert est.last_stats["sas_accuracy"] > 0.6


def test_dd_is_near_zero_for_identical_domains():
    est = trained_estimator(B_SOURCE)
    s, a, s2 = held_out(B_SOURCE)
    estimate = est.dd(s, a, s2)
    assert abs(estimate.mean()) < 0.05
    assert estimate.std() < 0.2  # against an analytic std of about 0.9 for the shifted pair


def test_dd_on_discrete_spaces_matches_the_transition_tables():
    n_states, n_actions = 4, 3
    rng = np.random.default_rng(0)
    p_source = rng.dirichlet(np.ones(n_states), size=(n_states, n_actions))
    p_target = rng.dirichlet(np.ones(n_states), size=(n_states, n_actions))

    def sample(p, n):
        s = rng.integers(n_states, size=n)
        a = rng.integers(n_actions, size=n)
        s2 = (rng.random((n, 1)) > np.cumsum(p[s, a], axis=1)).sum(axis=1)  # inverse-CDF draw per row
        return s, a, s2

    est = DynamicsDifference(spaces.Discrete(n_states), spaces.Discrete(n_actions), seed=0)
    est.add_source(*sample(p_source, 6000))
    est.add_target(*sample(p_target, 6000))
    est.train(600)
    s, a, s2 = (g.ravel() for g in np.meshgrid(range(n_states), range(n_actions), range(n_states), indexing="ij"))
    truth = np.log(p_target[s, a, s2]) - np.log(p_source[s, a, s2])
    # Weight by how often each triple occurs, as the classifiers see them.
    weight = p_source[s, a, s2] + p_target[s, a, s2]
    estimate = est.dd(s, a, s2)
    mean_t = np.average(truth, weights=weight)
    mean_e = np.average(estimate, weights=weight)
    cov = np.average((truth - mean_t) * (estimate - mean_e), weights=weight)
    corr = cov / np.sqrt(
        np.average((truth - mean_t) ** 2, weights=weight) * np.average((estimate - mean_e) ** 2, weights=weight)
    )
    assert corr >= 0.9


def test_dd_from_logits_is_the_residual_heads_log_odds():
    """In the residual form, DD is the SAS head's log-odds: the SA logits cancel exactly."""
    g = th.Generator().manual_seed(0)
    sa, head = th.randn(50, 2, generator=g), th.randn(50, 2, generator=g)
    dd = dd_from_logits(sa, sa + head)
    th.testing.assert_close(dd, head[:, 1] - head[:, 0])
    # And by the paper's Eq.: [log q(t|sas) - log q(s|sas)] - [log q(t|sa) - log q(s|sa)].
    q_sas, q_sa = th.softmax(sa + head, 1), th.softmax(sa, 1)
    expected = (q_sas[:, 1].log() - q_sas[:, 0].log()) - (q_sa[:, 1].log() - q_sa[:, 0].log())
    th.testing.assert_close(dd, expected)
    # The estimator takes that shortcut: its DD equals the Eq. on both classifiers' logits.
    rng = np.random.default_rng(0)
    est = trained_estimator(B_TARGET, seed=0, n_updates=5)
    s, a, s2 = (th.as_tensor(x, dtype=th.float32) for x in linear_gaussian(B_TARGET, 64, rng))
    th.testing.assert_close(
        th.as_tensor(est.dd(s.numpy(), a.numpy(), s2.numpy()), dtype=th.float32),
        dd_from_logits(*est.classifiers(s, a, s2)).detach(),
    )


def test_sas_loss_trains_only_the_residual_head():
    """As in the paper's code, q_SA is fitted by the SA loss alone: the SAS loss leaves it untouched."""
    rng = np.random.default_rng(0)
    est = DynamicsDifference(BOX2, ACT2, seed=0)
    est.add_source(*linear_gaussian(B_SOURCE, 256, rng))
    est.add_target(*linear_gaussian(B_TARGET, 256, rng))
    s, a, s2 = (th.as_tensor(x, dtype=th.float32) for x in linear_gaussian(B_TARGET, 64, rng))
    _, sas_logits = est.classifiers(s, a, s2, detach_sa=True)
    th.nn.functional.cross_entropy(sas_logits, th.ones(64, dtype=th.long)).backward()
    assert all(p.grad is None for p in est.classifiers.sa.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in est.classifiers.sas_head.parameters())
    # The values do not depend on the detach, only the gradients.
    assert th.equal(sas_logits, est.classifiers(s, a, s2)[1])


def test_same_seed_same_estimate_and_global_rngs_untouched():
    np_state, th_state = np.random.get_state()[1].copy(), th.random.get_rng_state().clone()  # noqa: NPY002 (the legacy global RNG is the point)
    s, a, s2 = held_out(B_TARGET, n=100)
    first = trained_estimator(B_TARGET, seed=3, n_updates=20).dd(s, a, s2)
    np.testing.assert_array_equal(first, trained_estimator(B_TARGET, seed=3, n_updates=20).dd(s, a, s2))
    assert not np.array_equal(first, trained_estimator(B_TARGET, seed=4, n_updates=20).dd(s, a, s2))
    np.testing.assert_array_equal(np.random.get_state()[1], np_state)  # noqa: NPY002
    assert th.equal(th.random.get_rng_state(), th_state)


def test_save_load_round_trip_gives_the_same_dd():
    est = trained_estimator(B_TARGET, n_updates=20)
    buffer = io.BytesIO()
    est.save(buffer)
    buffer.seek(0)
    fresh = DynamicsDifference(BOX2, ACT2, seed=99)
    fresh.load(buffer)
    s, a, s2 = held_out(B_TARGET, n=100)
    np.testing.assert_array_equal(est.dd(s, a, s2), fresh.dd(s, a, s2))
    assert fresh.n_updates == est.n_updates == 20


def test_bad_input_raises_clear_errors():
    est = DynamicsDifference(BOX2, ACT2, hidden_sizes=(8,), seed=0)
    s, a, s2 = held_out(B_TARGET, n=10)
    with pytest.raises(RuntimeError, match="add_source"):
        est.train(1)
    with pytest.raises(ValueError, match=r"obs must have shape \(N, 2\).*got \(10, 3\)"):
        est.add_source(np.zeros((10, 3)), a, s2)
    with pytest.raises(ValueError, match=r"actions must have shape \(N, 2\)"):
        est.add_target(s, a[:, :1], s2)
    with pytest.raises(ValueError, match="differ in length"):
        est.add_target(s, a[:5], s2)
    est.add_source(s, a, s2)
    est.add_target(s, a, s2)
    with pytest.raises(RuntimeError, match="untrained"):
        est.dd(s, a, s2)
    with pytest.raises(ValueError, match=r"n_updates must be >= 1.*got 0"):
        est.train(0)
    assert est.n_updates == 0
    with pytest.raises(ValueError, match=r"next_obs must have shape"):
        est.dd(s, a, s2[0])
    with pytest.raises(TypeError, match="Box and Discrete"):
        DynamicsDifference(spaces.MultiBinary(3), ACT2)
    with pytest.raises(ValueError, match="input_noise"):
        DynamicsDifference(BOX2, ACT2, input_noise=-1)


@pytest.mark.parametrize("space", [ACT2, spaces.Discrete(3)])
def test_add_batch_stores_what_sequential_adds_would(space):
    from sb3_odirl.dynamics import SeededReplayBuffer

    rng = np.random.default_rng(0)
    obs_space = spaces.Discrete(5) if isinstance(space, spaces.Discrete) else BOX2

    def sample(n):
        if isinstance(space, spaces.Discrete):
            return rng.integers(5, size=n), rng.integers(3, size=n), rng.integers(5, size=n)
        return rng.normal(size=(n, 2)), rng.uniform(-1, 1, (n, 2)), rng.normal(size=(n, 2))

    batched = SeededReplayBuffer(7, obs_space, space, "cpu", rng=np.random.default_rng(0))
    one_by_one = SeededReplayBuffer(7, obs_space, space, "cpu", rng=np.random.default_rng(0))
    for n in (3, 5, 9, 1):  # wraps around, and once more than the capacity at a time
        o, a, n2 = sample(n)
        batched.add_batch(o, a, n2)
        for i in range(n):
            one_by_one.add(
                np.asarray(o[i])[None], np.asarray(n2[i])[None], np.asarray(a[i])[None], np.zeros(1), np.zeros(1), [{}]
            )
        assert (batched.pos, batched.full) == (one_by_one.pos, one_by_one.full)
        for name in ("observations", "next_observations", "actions"):
            np.testing.assert_array_equal(getattr(batched, name), getattr(one_by_one, name))


def test_buffers_state_of_full_ring_buffers_round_trips_oldest_first():
    rng = np.random.default_rng(0)
    rows = [rng.normal(size=(10, 2)), rng.uniform(-1, 1, (10, 2)), rng.normal(size=(10, 2))]
    est = DynamicsDifference(BOX2, ACT2, buffer_size=7, seed=0)
    est.add_source(*(r[:4] for r in rows))
    est.add_source(*(r[4:] for r in rows))  # 10 into 7: wrapped, the oldest row now at pos 3
    est.add_target(*(r[:5] for r in rows))  # not full
    held = est.buffers_state()
    for key, column in zip(("obs", "actions", "next_obs"), rows, strict=True):
        np.testing.assert_allclose(held["source"][key], column[3:], rtol=1e-6)  # the last 7, oldest first
        np.testing.assert_allclose(held["target"][key], column[:5], rtol=1e-6)
    fresh = DynamicsDifference(BOX2, ACT2, buffer_size=7, seed=1)
    fresh.load_buffers_state(held)
    assert (fresh.n_source, fresh.n_target) == (7, 5)
    more = [r[:2] + 100.0 for r in rows]
    for e in (est, fresh):  # the next adds replace the same (oldest) transitions in both
        e.add_source(*more)
    for key in ("obs", "actions", "next_obs"):
        np.testing.assert_array_equal(est.buffers_state()["source"][key], fresh.buffers_state()["source"][key])
    assert fresh.source_buffer.rng.bit_generator.state == est.source_buffer.rng.bit_generator.state


def test_pinned_transitions_survive_the_ring_turning_over_and_round_trip():
    rng = np.random.default_rng(0)
    rows = [rng.normal(size=(20, 2)), rng.uniform(-1, 1, (20, 2)), rng.normal(size=(20, 2))]
    est = DynamicsDifference(BOX2, ACT2, buffer_size=7, seed=0)
    est.add_source(*(r[:3] for r in rows), pin=True)  # rows 0-2 kept for good, a ring of 4 after them
    est.add_source(*(r[3:9] for r in rows))  # 6 into the ring of 4: rows 5-8 survive
    est.add_source(*(r[9:11] for r in rows))  # then 9, 10 replace 5, 6
    held = est.buffers_state()
    assert (est.n_source, held["source"]["pinned"]) == (7, 3)
    for key, column in zip(("obs", "actions", "next_obs"), rows, strict=True):
        kept = np.concatenate([column[:3], column[7:11]])  # the pinned ones, then the ring oldest first
        np.testing.assert_allclose(held["source"][key], kept, rtol=1e-6)
    drawn = est.source_buffer.sample(4000).observations.numpy()
    stored = held["source"]["obs"].astype(np.float32)  # the draws are float32 tensors
    assert {tuple(r) for r in np.unique(drawn, axis=0).round(5)} == {
        tuple(r) for r in np.unique(stored, axis=0).round(5)
    }
    fresh = DynamicsDifference(BOX2, ACT2, buffer_size=7, seed=1)
    fresh.load_buffers_state(held)
    for e in (est, fresh):  # the next adds replace the same (oldest ring) rows in both, never a pinned one
        e.add_source(*(r[11:13] for r in rows))
    for key in ("obs", "actions", "next_obs"):
        np.testing.assert_array_equal(est.buffers_state()["source"][key], fresh.buffers_state()["source"][key])
    np.testing.assert_allclose(fresh.buffers_state()["source"]["obs"][:3], rows[0][:3], rtol=1e-6)
    with pytest.raises(ValueError, match="before any other"):
        est.add_source(*(r[:1] for r in rows), pin=True)
    with pytest.raises(ValueError, match="larger buffer_size"):
        DynamicsDifference(BOX2, ACT2, buffer_size=7, seed=0).add_target(*(r[:7] for r in rows), pin=True)


@pytest.mark.parametrize("input_noise", [0.0, 0.3])
def test_training_in_gathered_chunks_equals_one_update_at_a_time(monkeypatch, input_noise):
    """train(n) gathers many updates' minibatches at once; it must be n single-update steps, bit for bit."""
    import sb3_odirl.dynamics as dynamics

    monkeypatch.setattr(dynamics, "_CHUNK", 3)  # 7 updates = chunks of 3, 3 and 1
    rng = np.random.default_rng(0)
    source, target = linear_gaussian(B_SOURCE, 500, rng), linear_gaussian(B_TARGET, 500, rng)
    runs = []
    for calls in ([7], [1] * 7):
        est = DynamicsDifference(BOX2, ACT2, hidden_sizes=(16,), batch_size=8, input_noise=input_noise, seed=3)
        est.add_source(*source)
        est.add_target(*target)
        stats = [est.train(n) for n in calls][-1]
        runs.append((stats, [p.detach().clone() for p in est.classifiers.parameters()], est.n_updates))
    (stats_a, params_a, n_a), (stats_b, params_b, n_b) = runs
    assert stats_a == stats_b and n_a == n_b == 7
    assert all(th.equal(p, q) for p, q in zip(params_a, params_b, strict=True))
    # and it really trained: the parameters moved from their initialisation
    fresh = DynamicsDifference(BOX2, ACT2, hidden_sizes=(16,), batch_size=8, seed=3)
    assert not all(th.equal(p, q) for p, q in zip(params_a, fresh.classifiers.parameters(), strict=True))
