"""The adversarial game's balance over training, round by round: why a run imitates or not.

``python -m sb3_odirl.benchmark.game --env OdirlPointMaze-source-v1 --seed 100 --rounds 100
--out benchmarks/tuning/paper_maze/game_defaults.json [--set KEY=VALUE ...]`` trains AIRL
(or ``--algo gail|odirl``) with the YAML settings one round at a time and records after each
round, on the expert's demonstrations and the generator's last round of samples:

- the discriminator's accuracy on each class, with AIRL's logit ``f - log pi`` (expert
  samples count as right when the logit is > 0, generator samples when it is < 0);
- the mean shaped reward ``f`` and the mean ``-log pi`` on each class (the two terms of
  the logit: which one decides it);
- the policy's action std and the share of its action means outside the action bounds
  (saturation);
- on the paper's maze, the unshaped learned reward ``g(s)`` at landmarks: the start, the
  opening each route passes, the parking spot above the target's wall, the goal; and the
  mean ground-truth return of the round's generator episodes.

Tuning seeds only (100 and up). The result is one JSON with the provenance.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time
from typing import Any

import numpy as np
import torch as th

from sb3_odirl.benchmark.diagnostics import expert_transitions
from sb3_odirl.benchmark.provenance import provenance

#: Landmarks of the paper's maze where the learned g(s) is read (position, zero velocity).
MAZE_LANDMARKS = {
    "start": (0.0, 0.6),
    "above_wall_parking": (0.0, 0.35),
    "source_opening": (0.3, 0.3),
    "target_opening": (0.55, 0.3),
    "below_wall": (0.3, 0.15),
    "goal": (0.0, 0.0),
}


def round_stats(model: Any, expert: tuple[np.ndarray, ...], rng: np.random.Generator, n: int = 2048) -> dict:
    """The game's state now (see the module docstring), on ``n`` expert and ``n`` generator samples."""
    buffer = model.trainer._gen_replay_buffer.sample(n)
    idx = rng.choice(len(expert[0]), size=min(n, len(expert[0])), replace=False)
    samples = {"expert": tuple(x[idx] for x in expert), "gen": (buffer.obs, buffer.acts, buffer.next_obs)}
    policy = model.generator.policy
    out: dict[str, Any] = {}
    for name, (obs, acts, next_obs) in samples.items():
        f = model.reward(obs, acts, next_obs, shaped=True)
        with th.no_grad():
            obs_th = th.as_tensor(obs, dtype=th.float32, device=policy.device)
            _, log_prob, _ = policy.evaluate_actions(obs_th, th.as_tensor(acts, dtype=th.float32))
        neg_log_pi = -log_prob.cpu().numpy()
        logit = f + neg_log_pi
        out[f"f_{name}"] = float(f.mean())
        out[f"neg_log_pi_{name}"] = float(neg_log_pi.mean())
        out[f"disc_acc_{name}"] = float((logit > 0).mean() if name == "expert" else (logit < 0).mean())
    with th.no_grad():
        dist = policy.get_distribution(th.as_tensor(samples["gen"][0], dtype=th.float32))
        mean = dist.distribution.mean.cpu().numpy()
        out["policy_std"] = float(dist.distribution.stddev.mean())
    out["policy_mean_outside_bounds"] = float((np.abs(mean) > 1.0).any(axis=1).mean())
    return out


def maze_landmark_rewards(model: Any) -> dict[str, float]:
    """Learned g(s) at the paper's maze's landmarks (zero velocity; the reward net in eval mode)."""
    obs = np.array([[x, y, 0.0, 0.0] for x, y in MAZE_LANDMARKS.values()])
    acts = np.zeros((len(obs), 2), dtype=np.float32)
    g = model.reward(obs, acts, obs, shaped=False)
    return {name: round(float(v), 3) for name, v in zip(MAZE_LANDMARKS, g, strict=True)}


def main(argv: list[str] | None = None) -> None:
    """Command line; see the module docstring."""
    from sb3_odirl import AIRL, GAIL, ODIRL
    from sb3_odirl.zoo.config import evaluate_expressions, model_kwargs, parse_overrides

    parser = argparse.ArgumentParser(prog="python -m sb3_odirl.benchmark.game", description=__doc__)
    parser.add_argument("--env", default="OdirlPointMaze-source-v1")
    parser.add_argument("--algo", default="airl", choices=["airl", "gail", "odirl"])
    parser.add_argument("--seed", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=100)
    parser.add_argument("--every", type=int, default=5, help="record every this many rounds")
    parser.add_argument("--demonstrations", default="source", choices=["source", "target"])
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    if args.seed < 100:
        parser.error("diagnostics are for tuning: use a tuning seed (100 and up)")
    import odirl_envs

    th.set_num_threads(1)
    started = time.time()
    _, policy, kwargs = model_kwargs(args.algo, args.env)
    overrides = parse_overrides(args.set)  # recorded as given
    kwargs.update(evaluate_expressions(overrides))
    demos = odirl_envs.load_demonstrations(args.env, args.demonstrations)
    cls = {"airl": AIRL, "gail": GAIL, "odirl": ODIRL}[args.algo]
    model = cls(policy, args.env, demonstrations=demos, seed=args.seed, **kwargs)
    expert = expert_transitions(demos)
    rng = np.random.default_rng(args.seed)
    maze = odirl_envs.pair_of(args.env).name == "OdirlPointMaze"
    history = []
    for r in range(1, args.rounds + 1):
        model.learn(model.trainer.gen_train_timesteps)
        if r % args.every and r != 1:
            continue
        entry = {"round": r, "target_steps": model.num_timesteps, **round_stats(model, expert, rng)}
        episodes = model.generator.ep_info_buffer
        entry["gen_return"] = float(np.mean([e["r"] for e in episodes])) if episodes else None
        if maze:
            entry["g"] = maze_landmark_rewards(model)
        history.append(entry)
        print(json.dumps(entry), flush=True)
    demo_obs = expert[0]
    goal_share = None
    if maze:
        from odirl_envs.paper_maze import GOAL, SUCCESS_RADIUS

        goal_share = float((np.linalg.norm(demo_obs[:, :2] - np.array(GOAL), axis=1) <= SUCCESS_RADIUS).mean())
    result = {
        "env_id": args.env,
        "algo": args.algo,
        "seed": args.seed,
        "demonstrations": args.demonstrations,
        "overrides": overrides,
        "demo_states_within_success_radius": goal_share,
        "history": history,
        "provenance": provenance(started),
    }
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
