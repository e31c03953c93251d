"""One-off diagnostic: what the generator policy's RunningNorm holds after imitation's training loop.

With ``normalize_policy_features`` (imitation's ``NormalizeFeaturesExtractor``, in every locomotion entry
of zoo_configs/generator.yml) the policy normalizes its observations with a ``RunningNorm`` that updates
whenever the policy runs in training mode. imitation's ``AdversarialTrainer`` reads the policy's
log-probabilities for the discriminator's logits in the mode PPO's update left, training, so each
discriminator minibatch (half of it the source expert's states) moves the policy's normalizer too
(``policy_norm_sees_demonstrations=True``, the default; False keeps them out).

For each committed final target model of the report seeds listed below, this compares the normalizer's
mean and std with those of the generator's own states (one stochastic 1,000-step episode per seed in the
target, seeds 500-504) and of the bundled demonstrations, and fits the share ``w`` of the expert in the
normalizer's mean (least squares of ``mean - gen = w (expert - gen)`` over the entries). Writes
policy_norm.json beside this file. Run from the repo root:
    .venv/bin/python benchmarks/tuning/policy_norm/policy_norm.py
"""

import json
import pathlib
import time

import numpy as np

import odirl_envs
from sb3_odirl.benchmark.diagnostics import expert_transitions
from sb3_odirl.benchmark.methods import load_run_model
from sb3_odirl.benchmark.provenance import provenance

#: (pair, method) -> the folder of its committed target models.
RUNS = {
    ("OdirlHalfCheetah", "AIRL"): "benchmarks/models/locomotion_target/HalfCheetah",
    ("OdirlHalfCheetah", "ODIRL (paper)"): "benchmarks/models/locomotion_target/HalfCheetah",
    ("OdirlAnt", "AIRL"): "benchmarks/models/locomotion_target/Ant",
    ("OdirlAnt", "GAIL"): "benchmarks/models/locomotion_target/Ant",
}
SEEDS = (0, 1)
EPISODE_SEEDS = range(500, 505)
#: The observation entry of the root's forward velocity (HalfCheetah-v4 and Ant-v4 without root x / x, y).
FORWARD_VELOCITY = {"OdirlHalfCheetah": 8, "OdirlAnt": 13}


def generator_states(model, env_id: str) -> np.ndarray:
    """The states of stochastic target episodes of ``model`` (raw observations)."""
    import gymnasium as gym

    env, states = gym.make(env_id), []  # the registered env: live states only (no absorbing state)
    for seed in EPISODE_SEEDS:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            states.append(obs)
            action, _ = model.predict(obs, deterministic=False)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
    env.close()
    return np.asarray(states)


started, rows = time.time(), []
for (pair, method), folder in RUNS.items():
    expert = expert_transitions(odirl_envs.load_demonstrations(pair))[0]
    for seed in SEEDS:
        model = load_run_model(folder, method, seed, "the policy-normalizer check")
        norm = model.generator.policy.features_extractor.normalize
        mean, std = norm.running_mean.numpy(), np.sqrt(norm.running_var.numpy())
        gen = generator_states(model, odirl_envs.PAIRS[pair].target_id)
        gen_mean, gen_std, exp_mean = gen.mean(0), gen.std(0), expert.mean(0)
        share = float(np.linalg.lstsq((exp_mean - gen_mean)[:, None], mean - gen_mean, rcond=None)[0][0])
        v = FORWARD_VELOCITY[pair]
        rows.append({
            "pair": pair, "method": method, "seed": seed, "normalizer_count": float(norm.count),
            "expert_share_of_mean": share,
            "forward_velocity": {
                "normalizer_mean": float(mean[v]), "normalizer_std": float(std[v]),
                "generator_mean": float(gen_mean[v]), "generator_std": float(gen_std[v]),
                "expert_mean": float(exp_mean[v]), "expert_std": float(expert[:, v].std()),
            },
            "generator_std_in_normalized_units_median": float(np.median(gen_std / np.maximum(std, 1e-8))),
        })  # fmt: skip
        print(rows[-1])
out = pathlib.Path(__file__).with_name("policy_norm.json")
out.write_text(json.dumps({"rows": rows, "provenance": provenance(started)}, indent=1))
print("wrote", out)
