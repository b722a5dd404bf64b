"""Stock MaskablePPO on the environment, as an RL user would run it, scored on the test split.

    python benchmarks/stock_maskable_ppo.py --steps 50000 --seed 0 --tasks 50

Trains ``sb3_contrib.MaskablePPO("MultiInputPolicy", env)`` with default hyperparameters
on the train split (nothing from forceplan but ``gymnasium.make``), then plays the first
``--tasks`` test tasks of every category with the masked deterministic policy and prints,
per category, the mean moves of the agent, greedy and min-regrasp and the share of the gap
from greedy to min-regrasp the agent closes.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.utils import get_action_masks

import forceplan  # noqa: F401  (registers the environments)


def evaluate(model, env, tasks: int) -> dict[str, dict[str, float]]:
    """Mean moves of the agent and both baselines per category on test tasks 0..tasks-1."""
    out = {}
    for cat in env.unwrapped.categories:
        agent, greedy, best, fails = [], [], [], 0
        for k in range(tasks):
            obs, _ = env.reset(options={"split": "test", "category": cat, "task_index": k})
            done = False
            while not done:
                a, _ = model.predict(obs, action_masks=get_action_masks(env), deterministic=True)
                obs, _, done, _, info = env.step(int(a))
            agent.append(info["gripper_moves"] + 2 * info["avoidable_failures"])
            fails += info["avoidable_failures"]
            greedy.append(info["baseline"]["greedy"])
            best.append(info["baseline"]["min_regrasp"])
        g, b, a = np.mean(greedy), np.mean(best), np.mean(agent)
        out[cat] = {
            "agent": float(a),
            "greedy": float(g),
            "min_regrasp": float(b),
            "gap_closed": float((g - a) / (g - b)) if g > b else float("nan"),
            "avoidable_failures": fails,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", type=int, default=50, help="test tasks per category")
    ap.add_argument("--env", default="forceplan/BaxterForceSequence-v3")
    ap.add_argument("--out", default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    env = gym.make(args.env)
    t = time.perf_counter()
    model = MaskablePPO("MultiInputPolicy", env, seed=args.seed, verbose=0)
    model.learn(args.steps)
    train_s = time.perf_counter() - t
    res = evaluate(model, gym.make(args.env), args.tasks)
    tot = {
        k: float(np.mean([r[k] for r in res.values()])) for k in ("agent", "greedy", "min_regrasp")
    }
    print(
        f"{args.env}, MaskablePPO defaults, {args.steps} steps, seed {args.seed}: {train_s:.0f} s"
    )
    print(f"{'category':18s} {'agent':>6s} {'greedy':>6s} {'min':>6s} {'gap closed':>10s}")
    for c, r in res.items():
        print(
            f"{c:18s} {r['agent']:6.2f} {r['greedy']:6.2f} {r['min_regrasp']:6.2f} {r['gap_closed']:10.0%}"
        )
    overall = (tot["greedy"] - tot["agent"]) / (tot["greedy"] - tot["min_regrasp"])
    print(
        f"{'all':18s} {tot['agent']:6.2f} {tot['greedy']:6.2f} {tot['min_regrasp']:6.2f} {overall:10.0%}"
    )
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "train_s": train_s, "categories": res}, f, indent=1)


if __name__ == "__main__":
    main()
