"""The generator's per-step reward equals imitation's ``predict_processed`` exactly, state and modes included."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch as th
from imitation.rewards.reward_nets import NormalizedRewardNet, RewardNet
from imitation.util.networks import RunningNorm

from sb3_odirl import AIRL, DYNAIL, GAIL, ODIRL
from sb3_odirl.step_reward import StepReward
from tests.test_dynail import TINY_CLASSIFIERS
from tests.test_normalization import GAIL_TINY
from tests.test_odirl import MAZE, TINY, TINY_DD


def transitions(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    obs = rng.uniform(-2, 2, size=(n, 4)).astype(np.float32)
    acts = rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
    return obs, acts, obs + rng.normal(scale=0.05, size=obs.shape).astype(np.float32), np.zeros(n, dtype=bool)


def assert_same_as_predict_processed(net: RewardNet, training: bool, update_stats: bool = True) -> None:
    """Both ways on two copies of ``net``: the same rewards, parameters, buffers and modes, call after call."""
    fast_net, reference = copy.deepcopy(net), copy.deepcopy(net)
    fast_net.train(training)
    reference.train(training)
    step_reward = StepReward(fast_net, update_stats=update_stats)
    assert step_reward.fast
    kwargs = {} if update_stats else {"update_stats": False}
    rng = np.random.default_rng(0)
    for n in (1, 1, 3, 8, 1):
        batch = transitions(rng, n)
        np.testing.assert_array_equal(step_reward(*batch), reference.predict_processed(*batch, **kwargs))
        fast_state, reference_state = fast_net.state_dict(), reference.state_dict()
        assert fast_state.keys() == reference_state.keys()
        for key in fast_state:  # running-norm statistics included
            assert th.equal(fast_state[key], reference_state[key]), key
        assert [m.training for m in fast_net.modules()] == [m.training for m in reference.modules()]
        assert all(m.training == training for m in fast_net.modules())


@pytest.mark.parametrize("training", [True, False])
@pytest.mark.parametrize("normalized", [False, True])
def test_airl_generator_reward_is_predict_processed(maze_demos, normalized, training):
    # The reward net's input RunningNorm updates in training mode only: a mode slip would show in its buffers.
    model = AIRL(
        "MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=normalized, normalize_reward_input=True, **TINY
    )
    wired = model.trainer.venv_wrapped.reward_fn
    assert isinstance(wired, StepReward)
    assert wired.net is (model.generator_reward_norm if normalized else model.trainer.reward_train)
    assert_same_as_predict_processed(wired.net, training)


def test_gail_dynail_and_odirl_generator_rewards_are_predict_processed(maze_demos):
    models = [
        GAIL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=True, **GAIL_TINY),
        DYNAIL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY, **TINY_CLASSIFIERS),  # clip(f): a ForwardWrapper
        ODIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY, **TINY_DD),
    ]
    for model in models:
        assert_same_as_predict_processed(model.trainer.venv_wrapped.reward_fn.net, training=True)


@pytest.mark.parametrize("update_stats", [True, False])
def test_two_normalizations_nest_as_imitation_nests_them(maze_demos, update_stats):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY)
    twice = NormalizedRewardNet(NormalizedRewardNet(model.trainer.reward_train, RunningNorm), RunningNorm)
    assert_same_as_predict_processed(twice, training=True, update_stats=update_stats)


def test_relabelling_reads_the_output_normalization_without_updating_it(maze_demos):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, normalize_reward_output=True, **TINY)
    model.generator_reward_norm.normalize_output_layer.update_stats(th.tensor([1.0, 3.0, -2.0]))
    assert_same_as_predict_processed(model.generator_reward_norm, training=True, update_stats=False)


class _Doubled(NormalizedRewardNet):
    """A wrapper with its own ``predict_processed``: the fast path does not know it."""

    def predict_processed(self, *args, **kwargs) -> np.ndarray:
        return 2 * super().predict_processed(*args, **kwargs)


def test_unknown_processing_falls_back_to_predict_processed(maze_demos):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY)
    doubled = _Doubled(model.trainer.reward_train, RunningNorm)
    step_reward = StepReward(copy.deepcopy(doubled))
    assert not step_reward.fast
    batch = transitions(np.random.default_rng(1), 5)
    np.testing.assert_array_equal(step_reward(*batch), copy.deepcopy(doubled).predict_processed(*batch))
