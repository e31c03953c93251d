"""One-off (2026-12-17, issue #12): start the 2M HalfCheetah AIRL screen from the finished 1M run.

The 1M run has the same settings and seed, and runs are deterministic per seed (both had the same
evaluations at 200k and 400k), so the 2M run's checkpoint is seeded with the 1M run's final model and
its evaluations at the 2M schedule's points; the 2M run then continues from 1M. Run once from the
repository root (already done; the run's ``resumed`` records it).
"""

import json
import pathlib

from sb3_odirl import AIRL
from sb3_odirl.benchmark.checkpoint import RunCheckpoint

old = pathlib.Path("benchmarks/tuning/locomotion_source/HalfCheetah_zoo_ppo_64_logstd-1_logit_1000000")
old_model = pathlib.Path(
    "runs/models/tuning/locomotion_source/HalfCheetah_zoo_ppo_64_logstd-1_logit_1000000/AIRL_seed100.zip"
)
folder = pathlib.Path(
    "runs/models/tuning/locomotion_source/HalfCheetah_zoo_ppo_64_logstd-1_logit_2000000/checkpoints/OdirlHalfCheetah-source-v0_AIRL_seed100"
)
progress = json.loads((folder / "progress.json").read_text())
finished = json.loads((old / "AIRL_seed100.json").read_text())
by_steps = {h["target_steps"]: h for h in finished["history"]}
assert all(by_steps[h["target_steps"]] == h for h in progress["history"]), "the two runs differ where both evaluated"
model = AIRL.load(old_model)
assert model.num_timesteps == 999936
history = [by_steps[s] for s in (200192, 399872, 600064, 799744, 999936)]
ckpt = RunCheckpoint(folder, progress["settings"])
ckpt.save(
    model,
    {
        "history": history,
        "points_done": 1953,
        "resumed": [
            {
                "from_target_steps": 999936,
                "from": f"the final model of {old} (same settings and seed, budget 1M, "
                "whose evaluations at this run's points 200k-1M are these; its generator replay buffer empty and "
                "fresh RNG states, so not bit-identical to an uninterrupted 2M run)",
            }
        ],
        "train_s": finished["wall_s"],
    },
)
print("seeded", folder, [round(h["return_mean"]) for h in history])
