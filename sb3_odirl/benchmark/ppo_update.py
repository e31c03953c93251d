"""What the generator's PPO update does with its gradient: value loss against policy loss (issue #12).

SB3's PPO clips the norm of the *summed* gradient of ``policy_loss + vf_coef * value_loss``
(and the entropy term) to ``max_grad_norm``, over the policy and the value net together. When
the rewards are large (a learned reward of -10 per step gives returns of -500 at gamma 0.98),
the value loss's gradient dwarfs the policy loss's (whose advantages are normalized, so its
scale does not grow with the reward's), and after the clip the policy's own share of the step
sits near Adam's ``eps``. :func:`gradient_split` measures that on one fresh rollout of a
trained model; ``python -m sb3_odirl.benchmark.ppo_update MODEL.zip`` prints it.

Hand-written: SB3 logs the losses, not their gradients' norms. The losses are PPO's own
(``stable_baselines3/ppo/ppo.py``, ``train``), recomputed on the same minibatches.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm


def _generator_of(model: Any) -> tuple[OnPolicyAlgorithm, Any, list[Any]]:
    """The PPO that trains, the env it steps, and the callbacks that shape its stored rewards."""
    if isinstance(model, OnPolicyAlgorithm):
        return model, model.get_env(), []
    gen = model.generator  # an adversarial facade: the learned reward's env and its reward callbacks
    callbacks = [c for c in (model.trainer.gen_callback, getattr(model, "policy_return_norm", None)) if c]
    return gen, model.trainer.venv_train, callbacks


def gradient_split(model: Any) -> dict[str, float]:
    """Norms of the policy loss's and of ``vf_coef`` x the value loss's gradient on one new rollout.

    :param model: a PPO, or an adversarial facade (AIRL, GAIL, ODIRL, DYNAIL) with a PPO generator;
        its generator collects one rollout (``n_steps x n_envs``) in its own training env, with the
        rewards it is trained on; nothing is trained.
    :return: the rollout's mean reward, return and value, the medians over PPO's minibatches of the
        two gradient norms, ``max_grad_norm``, the factor the clip scales the step by, and the share of
        the policy's parameters whose clipped gradient is below the optimizer's ``eps``.
    """
    gen, env, callbacks = _generator_of(model)
    gen.set_env(env)
    _, callback = gen._setup_learn(gen.n_steps * gen.n_envs, CallbackList(callbacks), reset_num_timesteps=False)
    callback.on_training_start(locals(), globals())
    gen.collect_rollouts(gen.env, callback, gen.rollout_buffer, gen.n_steps)
    buffer, policy = gen.rollout_buffer, gen.policy
    policy.set_training_mode(False)  # as a diagnostic: no normalizer counts these batches
    params = [p for p in policy.parameters() if p.requires_grad]
    value_params = {
        id(p) for n, p in policy.named_parameters() if n.startswith(("mlp_extractor.value_net", "value_net"))
    }
    clip_range = gen.clip_range(gen._current_progress_remaining)
    policy_norms, value_norms, scales, below = [], [], [], []
    eps = policy.optimizer.defaults.get("eps", 0.0)
    for data in buffer.get(gen.batch_size):
        values, log_prob, _ = policy.evaluate_actions(data.observations, data.actions)
        advantages = data.advantages
        if gen.normalize_advantage and len(advantages) > 1:
            advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        ratio = th.exp(log_prob - data.old_log_prob)
        policy_loss = -th.min(advantages * ratio, advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)).mean()
        value_loss = gen.vf_coef * th.nn.functional.mse_loss(data.returns, values.flatten())
        grads = []
        for loss in (policy_loss, value_loss):
            policy.zero_grad()
            loss.backward(retain_graph=True)
            grads.append([th.zeros_like(p) if p.grad is None else p.grad.clone() for p in params])
        norm = [float(th.sqrt(sum((g**2).sum() for g in gs))) for gs in grads]
        total = float(th.sqrt(sum(((a + b) ** 2).sum() for a, b in zip(*grads, strict=True))))
        scale = min(1.0, gen.max_grad_norm / (total + 1e-6))
        policy_norms.append(norm[0])
        value_norms.append(norm[1])
        scales.append(scale)
        clipped = [
            (a + b).abs().flatten() * scale for p, a, b in zip(params, *grads, strict=True) if id(p) not in value_params
        ]
        below.append(float((th.cat(clipped) < eps).float().mean()))
    policy.zero_grad()
    return {
        "reward_mean": float(buffer.rewards.mean()),
        "return_mean": float(buffer.returns.mean()),
        "value_mean": float(buffer.values.mean()),
        "policy_grad_norm": float(np.median(policy_norms)),
        "value_grad_norm": float(np.median(value_norms)),
        "max_grad_norm": float(gen.max_grad_norm),
        "clip_scale": float(np.median(scales)),
        "policy_share_below_eps": float(np.median(below)),
    }


def load_any(path: str) -> Any:
    """A model saved by one of the facades (AIRL, GAIL, ODIRL, DYNAIL: the class its zip names) or by SB3's PPO."""
    import zipfile

    import cloudpickle
    from stable_baselines3 import PPO

    import sb3_odirl

    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        meta = cloudpickle.loads(z.read("meta.pkl")) if "meta.pkl" in names else None
    if meta is None:
        return PPO.load(path, env=None)
    return getattr(sb3_odirl, meta["class"]).load(path)


def main(argv: list[str] | None = None) -> None:
    """``python -m sb3_odirl.benchmark.ppo_update MODEL.zip``: :func:`gradient_split` of a saved model, as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", help="a saved model (.zip) of AIRL, GAIL, ODIRL, DYNAIL, or PPO's with --env")
    parser.add_argument("--env", help="for a PPO model: the env id it trained in (SB3 saves none)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the rollout's action sampling")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    th.manual_seed(args.seed)
    model = load_any(args.model)
    if isinstance(model, OnPolicyAlgorithm):
        if args.env is None:
            raise SystemExit(f"{args.model} is an SB3 model, which saves no env: pass --env ENV_ID.")
        from stable_baselines3.common.env_util import make_vec_env

        model.set_env(make_vec_env(args.env, n_envs=model.n_envs, seed=args.seed))
    print(json.dumps(gradient_split(model), indent=1))


if __name__ == "__main__":
    main()
