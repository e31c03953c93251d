"""The generator's per-step reward: a reward net's ``predict_processed``, without its per-call mode switches.

imitation's ``RewardVecEnvWrapper`` calls ``reward_fn(obs, acts, next_obs, dones)`` once per
vectorized env step. With ``reward_fn = net.predict_processed``, every call switches the whole net
to eval mode and back (``networks.evaluating``: two recursive ``Module.train`` walks over every
submodule), and ``NormalizedRewardNet`` does it again around its base. With one env per step
(rl-zoo's HalfCheetah PPO: 1 env x 512 steps) the reward was half of AIRL's wall time, and this
makes the whole run 1.22x faster (``python -m sb3_odirl.benchmark.speed --pairs OdirlHalfCheetah
--rounds 4 --repeats 2 --dd-rounds 0 --step-reward --set n_envs=1 n_steps=512
normalize_reward_output=true``: 11.5 against 9.4 ms per target step, ``benchmarks/speed_step_reward.json``).
What is left is torch's per-call overhead on a one-row batch; more envs per step amortize it.

:class:`StepReward` computes the same numbers (bit for bit, with the same running-norm updates and
the same training flags afterwards) by setting the flags of a list of the net's modules made once.
No dependency offers this; it applies only where it is known to be equivalent (see
:meth:`StepReward.supports`), and otherwise calls ``predict_processed`` itself.
"""

from __future__ import annotations

import numpy as np
import torch as th
from imitation.rewards.reward_nets import NormalizedRewardNet, RewardNet
from torch import nn


class StepReward:
    """``net.predict_processed(obs, acts, next_obs, dones)`` as a callable, with the mode switch done once.

    :param net: the generator's reward (``trainer.reward_train``, or imitation's
        ``NormalizedRewardNet`` around it).
    :param update_stats: ``predict_processed``'s: whether each call updates the outermost output
        normalization's running statistics (imitation does not pass it on to inner ones): True for env
        steps, False for relabelling replayed samples.
    """

    def __init__(self, net: RewardNet, update_stats: bool = True) -> None:
        self.net = net
        self.update_stats = update_stats
        self.norms: list[NormalizedRewardNet] = []  # outermost first
        core = net
        while isinstance(core, NormalizedRewardNet):
            self.norms.append(core)
            core = core.base
        self.core = core
        self.modules = list(net.modules())
        self.fast = self.supports(net)

    @staticmethod
    def supports(net: RewardNet) -> bool:
        """Whether the fast path computes exactly ``net.predict_processed``.

        True when the net is zero or more ``NormalizedRewardNet`` around a net that keeps
        ``RewardNet.predict_processed`` (its reward is its forward pass), and no module
        overrides ``Module.train`` (so a mode switch is exactly setting every ``training`` flag).
        """
        core = net
        while type(core) is NormalizedRewardNet:
            core = core.base
        plain = type(core).predict_processed is RewardNet.predict_processed
        return plain and all(type(m).train is nn.Module.train for m in net.modules())

    def _set_training(self, mode: bool) -> None:
        for module in self.modules:  # what Module.train(mode) does, without its recursion and checks
            object.__setattr__(module, "training", mode)

    def __call__(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray, done: np.ndarray) -> np.ndarray:
        """The processed rewards of a batch of transitions, shape ``(batch_size,)``."""
        if not self.fast:
            kwargs = {} if self.update_stats or not self.norms else {"update_stats": False}
            return self.net.predict_processed(state, action, next_state, done, **kwargs)
        old_mode = self.net.training
        self._set_training(False)
        try:
            with th.no_grad():
                tensors = self.core.preprocess(state, action, next_state, done)
                rew = self.core(*tensors)
                assert rew.shape == state.shape[:1]
                out = rew.detach().cpu().numpy().flatten()
                for norm in reversed(self.norms):  # innermost first, as the nested calls return
                    rew_th = th.tensor(out, device=norm.device)
                    out = norm.normalize_output_layer(rew_th).detach().cpu().numpy().flatten()
                    if self.update_stats or norm is not self.norms[0]:  # imitation passes it to the outermost
                        norm.normalize_output_layer.update_stats(rew_th)
        finally:
            self._set_training(old_mode)
        return out
