r"""Surrogate IRL: explore until the learner's own trajectories look like the expert's, then imitate them.

Its reward, learned in the target from those trajectories, depends on the state alone.

This library's own method for a dynamics shift (issue #42; the measurements that chose it are in
docs/transfer-method.md). Where the expert's route is infeasible in the target (the paper's maze: a wall
across it), every method that imitates the expert's transitions -- AIRL, ODIRL in all its forms, GAIL --
is pulled onto that route and stops where the target cuts it off. Surrogate IRL never imitates the
expert's transitions. It imitates *surrogate demonstrations*: the learner's own best target
trajectories, feasible by construction, ranked by how close their states are to the expert's.

Its parts, and where each comes from:

- **the surrogate demonstrations** :math:`B` and their **critic** :math:`c(s)` are I2L's (Gangwani and
  Peng, ICLR 2020; :class:`~sb3_odirl.i2l.I2L`, :mod:`sb3_odirl.surrogate_demonstrations`): a Wasserstein
  critic between the buffer's states and the expert's, and the top-K finished episodes by
  :math:`\sum_t c(s_t)`;
- **the reward** is AIRL's shaped discriminator with a **state-only** :math:`g(s)`
  (:math:`f = g(s) + \gamma h(s') - h(s)`; Fu, Luo and Levine, ICLR 2018, whose condition for a reward
  that transfers to new dynamics is that it depends on the state alone), trained with the buffer's
  transitions on the expert's side and the policy's on the other (I2L's discriminator is on
  :math:`(s, a)`);
- **the gate** is ours: the generator's reward is

  .. math::  r_t = w \, f(s_t, a_t, s_{t+1}) + (1 - w) \, \beta \, b(s_{t+1}), \qquad
             w = \operatorname{clip}\!\Big(\frac{\mathbb{E}_{s \sim B}[c(s)]}{\mathbb{E}_{s \sim E}[c(s)]}, 0, 1\Big),

  with :math:`w = 0` until the buffer holds an episode (I2L's ``gate_by_buffer_quality``). So the
  generator explores while its own best episodes are unlike the expert's and imitates them once they
  are alike, instead of imitating whatever it happened to do first;
- **the exploration bonus** :math:`b` is random network distillation (Burda et al., ICLR 2019;
  :class:`~sb3_odirl.exploration.RandomNetworkDistillationBonus`) on the next observation, its error
  divided by its running std, at :math:`\beta = 2` (tuning seeds 100-103 of the paper's maze);
- **no behaviour-cloning start** (ours): cloning the source expert's actions commits the generator to
  the infeasible route from the first step (tuning seeds 104-109 of the paper's maze: 5 of 6 at the goal
  without it, 3 of 6 with it).

The frozen :math:`g(s)` is the reward a fresh agent re-trains on (:func:`~sb3_odirl.learned_reward_env`).
Like ODIRL it uses only the source demonstrations and target interaction; unlike ODIRL it needs no
source interaction, so it has no dynamics-difference estimate (the screens of a DD that f cannot absorb
are in docs/transfer-method.md).

Everything else (the generator, its budget, the discriminator's updates) is the comparison's: each pair's
``zoo_configs/surrogate_irl.yml`` entry inherits I2L's, which inherits AIRL's.
"""

from __future__ import annotations

from typing import Any

from sb3_odirl.i2l import I2L

#: The exploration bonus's weight beta (tuning seeds 100-103 of the paper's maze; docs/transfer-method.md).
EXPLORATION_BETA = 2.0


class SurrogateIRL(I2L):
    """Surrogate IRL, SB3-style: ``SurrogateIRL("MlpPolicy", "OdirlPointMaze-target-v1").learn(200_000)``.

    :class:`~sb3_odirl.i2l.I2L` with the options that make it this library's transfer method (the module
    docstring gives the objective): a state-only ``g(s)``, the buffer-quality gate and the RND exploration
    bonus, and no behaviour-cloning start. Each can still be set otherwise, for ablations; then it is a
    form of I2L, and the benchmark labels those forms ``"I2L (...)"``.

    :param policy: the generator's policy (SB3's, e.g. ``"MlpPolicy"``).
    :param env: the target env (an id, an env or a VecEnv).
    :param demonstrations: the expert's demonstrations (default: the pair's bundled source demonstrations);
        only the critic sees them.
    :param exploration_bonus: the RND bonus's ``beta`` or a dict of its arguments (default ``beta`` 2).
    :param gate_by_buffer_quality: pay the learned reward at ``w`` and the bonus at ``(1 - w) beta`` (default True).
    :param state_only: the discriminator's ``g`` on ``s`` alone (default True).
    :param bc_pretrain_samples: demonstration samples of a behaviour-cloning start (default 0: none).
    :param kwargs: see :class:`~sb3_odirl.i2l.I2L` (the buffer, the critic) and
        :class:`~sb3_odirl.baselines.AIRL` (the generator, the discriminator, ``seed``, ``verbose``, ...).
    """

    algo_name = "SurrogateIRL"

    def __init__(
        self,
        policy: Any = "MlpPolicy",
        env: Any = "OdirlPointMaze-target-v1",
        demonstrations: Any = None,
        *,
        exploration_bonus: dict[str, Any] | float | None = EXPLORATION_BETA,
        gate_by_buffer_quality: bool = True,
        state_only: bool = True,
        bc_pretrain_samples: int = 0,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            policy,
            env,
            demonstrations,
            exploration_bonus=exploration_bonus,
            gate_by_buffer_quality=gate_by_buffer_quality,
            state_only=state_only,
            bc_pretrain_samples=bc_pretrain_samples,
            **kwargs,
        )
