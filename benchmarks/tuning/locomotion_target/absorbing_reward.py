"""One-off diagnostic (issue #12): what the learned reward of an absorbing-state Ant run pays for ending.

For the final models of the seed-101 absorbing-state screens (source and target), runs 6 stochastic
episodes (seeds 500-505) in the env as trained (``absorbing_termination=True``) and reads AIRL's
learned ``f(s, a, s')`` on the generator's own live transitions, on the transitions into and inside
the absorbing state (the zero observation), and on the first 5 bundled demonstration episodes. A
termination costs the policy only as much as ``f`` in the absorbing state lies below ``f`` of the steps
it replaces. Writes absorbing_reward.json beside this file. Run from the repo root:
    .venv/bin/python benchmarks/tuning/locomotion_target/absorbing_reward.py
"""

import json
import pathlib
import time

import gymnasium as gym
import numpy as np

import odirl_envs
from sb3_odirl.benchmark.methods import load_run_model
from sb3_odirl.benchmark.provenance import provenance

RUNS = {
    "OdirlAnt-source-v0": "benchmarks/models/tuning/locomotion_source/Ant_zoo_ppo_ant_absorbing_1000000",
    "OdirlAnt-target-v0": "benchmarks/models/tuning/locomotion_target/Ant_absorbing",
}
SEED = 101


def mean_or_none(values: np.ndarray) -> float | None:
    """The mean of a possibly empty array, ``None`` when empty."""
    return float(values.mean()) if len(values) else None


started, rows = time.time(), []
demos = list(odirl_envs.load_demonstrations("OdirlAnt"))[:5]
demo_batch = [np.concatenate(part) for part in zip(*[(d.obs[:-1], d.acts, d.obs[1:]) for d in demos], strict=True)]
for env_id, folder in RUNS.items():
    model = load_run_model(folder, "AIRL", SEED, "the absorbing-reward check")
    env, steps = gym.make(env_id, absorbing_termination=True), []
    for episode in range(6):
        obs, _ = env.reset(seed=500 + episode)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=False)
            next_obs, _, terminated, truncated, _ = env.step(action)
            kind = "inside" if not obs.any() else ("into" if not next_obs.any() else "live")
            steps.append((obs, action, next_obs, kind))
            obs, done = next_obs, terminated or truncated
    obs_b, act_b, next_b, kinds = (np.array(column) for column in zip(*steps, strict=True))
    f = model.reward(obs_b, act_b, next_b)
    row = {"env_id": env_id, "seed": SEED, "steps": {k: int((kinds == k).sum()) for k in ("live", "into", "inside")}}
    row["f_mean"] = {k: mean_or_none(f[kinds == k]) for k in ("live", "into", "inside")}
    row["f_mean"]["expert"] = float(model.reward(*demo_batch).mean())
    rows.append(row)
    print(row)
out = pathlib.Path(__file__).with_name("absorbing_reward.json")
out.write_text(json.dumps({"runs": rows, "provenance": provenance(started)}, indent=1))
