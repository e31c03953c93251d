"""The discriminator's expert minibatches, drawn as imitation draws them and fetched with one indexing each.

imitation's ``AdversarialTrainer`` reads its expert batches from a torch ``DataLoader`` over the
flattened demonstrations (``shuffle=True, drop_last=True``): the loader fetches a batch item by item
(``Transitions.__getitem__`` builds a dict per transition) and ``transitions_collate_fn`` stacks them
again. With 16 discriminator updates of 512 expert samples per round, that per-item work was 14% of
an AIRL run's wall time on HalfCheetah (py-spy on ``zoo_ppo_64``, issue #12).

:func:`fetch_expert_batches_in_bulk` swaps in a loader with the same sampler (``RandomSampler``
seeded from torch's global RNG at every pass, as imitation's) whose dataset returns the collated
batch from one fancy-index per array (``__getitems__``, which torch's fetcher calls when a dataset
has it). The batches are the same transitions in the same order, with the same types, and torch's
RNG advances as it would have: training is unchanged bit for bit (tests/test_expert_batches.py).
No dependency offers this; where the loader is not the one imitation builds from ``Transitions``
(dict observations, other loaders), imitation's is kept.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from imitation.data import types
from torch.utils import data as th_data


class BulkTransitions(th_data.Dataset):
    """A ``Transitions`` dataset whose batches come collated, as ``transitions_collate_fn`` would make them.

    :param transitions: the flattened demonstrations (array observations).
    """

    def __init__(self, transitions: types.Transitions) -> None:
        if isinstance(transitions.obs, types.DictObs):
            raise TypeError("BulkTransitions needs array observations; imitation's loader handles dict ones.")
        self.transitions = transitions

    def __len__(self) -> int:
        return len(self.transitions)

    def __getitem__(self, index: int) -> dict[str, Any]:
        return self.transitions[index]

    def __getitems__(self, indices: Sequence[int]) -> dict[str, Any]:
        """The batch at ``indices``: acts and dones as tensors, obs and next_obs as arrays, infos a list."""
        idx = np.asarray(indices, dtype=np.int64)
        t = self.transitions
        return {
            "acts": th.from_numpy(np.ascontiguousarray(t.acts[idx])),
            "dones": th.from_numpy(np.ascontiguousarray(t.dones[idx])),
            "infos": [t.infos[i] for i in idx],
            "obs": t.obs[idx],
            "next_obs": t.next_obs[idx],
        }


def _already_collated(batch: dict[str, Any]) -> dict[str, Any]:
    return batch


def _is_imitations_loader(loader: Any) -> bool:
    """Whether ``loader`` is what ``imitation.algorithms.base.make_data_loader`` builds from ``Transitions``."""
    if not isinstance(loader, th_data.DataLoader) or type(loader.dataset) is not types.Transitions:
        return False
    sampler = loader.sampler
    return (
        not isinstance(loader.dataset.obs, types.DictObs)
        and type(sampler) is th_data.RandomSampler
        and sampler.generator is None
        and not sampler.replacement
        and sampler._num_samples is None
        and loader.drop_last
        and loader.num_workers == 0
        and loader.generator is None
        and loader.collate_fn is types.transitions_collate_fn
    )


def fetch_expert_batches_in_bulk(trainer: Any) -> bool:
    """Give ``trainer`` (imitation's ``AdversarialTrainer``) the bulk-fetching expert loader.

    Call it right after the trainer is built (its ``set_demonstrations`` has drawn its first pass
    already, as imitation's ``endless_iter`` does). Returns whether the loader was replaced.
    """
    loader = trainer._demo_data_loader
    if not _is_imitations_loader(loader):
        return False
    bulk = th_data.DataLoader(
        BulkTransitions(loader.dataset),
        batch_size=loader.batch_size,
        shuffle=True,
        drop_last=True,
        collate_fn=_already_collated,
    )
    trainer._demo_data_loader = bulk
    # util.endless_iter would start (and throw away) one more pass, drawing from torch's RNG.
    trainer._endless_expert_iterator = itertools.chain.from_iterable(itertools.repeat(bulk))
    return True
