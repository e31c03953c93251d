"""The bulk expert loader gives imitation's expert batches exactly, and leaves training unchanged bit for bit."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch as th
from imitation.algorithms.base import make_data_loader
from imitation.data import rollout, types

from sb3_odirl import AIRL, GAIL
from sb3_odirl import adversarial as adversarial_module
from sb3_odirl.expert_batches import BulkTransitions, fetch_expert_batches_in_bulk
from tests.test_normalization import GAIL_TINY
from tests.test_odirl import MAZE, TINY


def _assert_same_batch(ours: dict, theirs: dict) -> None:
    assert ours.keys() == theirs.keys()
    for key in ("acts", "dones"):
        assert isinstance(ours[key], th.Tensor) and ours[key].dtype == theirs[key].dtype
        assert th.equal(ours[key], theirs[key]), key
    for key in ("obs", "next_obs"):
        assert isinstance(ours[key], np.ndarray) and ours[key].dtype == theirs[key].dtype
        np.testing.assert_array_equal(ours[key], theirs[key])
    assert ours["infos"] == theirs["infos"]


@pytest.mark.parametrize("discrete", [False, True])
def test_bulk_batches_are_imitations_batches_pass_after_pass(discrete):
    rng = np.random.default_rng(0)
    n, batch_size = 203, 32  # not a multiple: drop_last drops a different tail each pass
    acts = rng.integers(0, 4, size=n) if discrete else rng.normal(size=(n, 3)).astype(np.float32)
    obs = rng.normal(size=(n, 5)).astype(np.float32)
    transitions = types.Transitions(
        obs=obs,
        acts=acts,
        infos=np.array([{"i": i} for i in range(n)]),
        next_obs=obs + 1,
        dones=rng.random(n) < 0.1,
    )

    class Trainer:  # what imitation's set_demonstrations leaves behind
        def __init__(self) -> None:
            self._demo_data_loader = make_data_loader(transitions, batch_size)
            self._endless_expert_iterator = itertools.chain.from_iterable(itertools.repeat(self._demo_data_loader))

    th.manual_seed(7)
    reference = Trainer()
    theirs = [next(reference._endless_expert_iterator) for _ in range(20)]  # three passes and more
    rng_after = th.get_rng_state()

    th.manual_seed(7)
    trainer = Trainer()
    assert fetch_expert_batches_in_bulk(trainer)
    assert isinstance(trainer._demo_data_loader.dataset, BulkTransitions)
    ours = [next(trainer._endless_expert_iterator) for _ in range(20)]
    assert th.equal(th.get_rng_state(), rng_after)  # torch's RNG drawn exactly as imitation draws it
    for a, b in zip(ours, theirs, strict=True):
        _assert_same_batch(a, b)
    assert len({tuple(b["infos"][0].values()) for b in ours}) > 1  # the passes are shuffled


def test_other_loaders_are_left_to_imitation():
    batches = [{"obs": np.zeros((2, 1))}]  # a user's own iterable of batches
    seeded = th.utils.data.DataLoader(list(range(8)), batch_size=2, shuffle=True, generator=th.Generator())

    class Trainer:
        def __init__(self, loader) -> None:
            self._demo_data_loader = loader

    for loader in (batches, seeded):
        trainer = Trainer(loader)
        assert not fetch_expert_batches_in_bulk(trainer)
        assert trainer._demo_data_loader is loader


@pytest.mark.parametrize(("cls", "kwargs"), [(AIRL, TINY), (GAIL, GAIL_TINY)])
def test_training_is_the_same_bit_for_bit_with_imitations_loader(cls, kwargs, maze_demos, monkeypatch):
    def trained(bulk: bool):
        if not bulk:
            monkeypatch.setattr(adversarial_module, "fetch_expert_batches_in_bulk", lambda trainer: False)
        model = cls("MlpPolicy", MAZE, maze_demos, seed=5, normalize_reward_output=True, **kwargs).learn(512)
        monkeypatch.undo()
        assert isinstance(model.trainer._demo_data_loader.dataset, BulkTransitions) is bulk
        return model

    ours, theirs = trained(True), trained(False)
    for a, b in ((ours.reward_net, theirs.reward_net), (ours.generator.policy, theirs.generator.policy)):
        sa, sb = a.state_dict(), b.state_dict()
        assert all(th.equal(sa[k], sb[k]) for k in sa)  # parameters and running-norm buffers
    assert ours.disc_stats == theirs.disc_stats


def test_flattened_trajectories_keep_their_transition_count(maze_demos):
    model = AIRL("MlpPolicy", MAZE, maze_demos, seed=0, **TINY)
    dataset = model.trainer._demo_data_loader.dataset
    assert isinstance(dataset, BulkTransitions)
    assert len(dataset) == len(rollout.flatten_trajectories(list(maze_demos)))
