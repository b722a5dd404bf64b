"""Weighing gripper moves by their expected execution time, against counting moves.

    python benchmarks/execution_weight.py --tasks 3 --weights 0 0.1 --jobs 2

Plans light Table II tasks with motion (one fresh process each: OMPL is seeded once per
process) for each ``RegraspOptions.execution_weight`` and prints the mean gripper moves,
the plan's execution time (timed trajectories) and the planning time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from forceplan.planner.dispatch import DispatchOptions, TaskFailure, run_tasks
from forceplan.planner.regrasp.outer import plan_with_motion
from forceplan.planner.regrasp.types import RegraspOptions
from forceplan.planner.taskgen import generate_tasks

CATEGORIES = ("random-drilling", "tick-drilling", "drilling-cutting")


def plan_one(item: tuple) -> dict:
    """(category, index, seed, weight) -> moves, execution and planning seconds."""
    cat, i, seed, w = item
    task = generate_tasks(cat, i + 1, seed)[i]
    t = time.perf_counter()
    mp = plan_with_motion(task, seed=seed, options=RegraspOptions.defaults(execution_weight=w))
    plan = mp.to_plan().to_dict()
    return {
        "moves": int(plan["gripper_moves"]),
        "execution_s": float(plan.get("execution_s", float("nan"))),
        "plan_s": time.perf_counter() - t,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", type=int, default=3, help="tasks per category")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--weights", type=float, nargs="+", default=[0.0, 0.1])
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args()
    work = [(c, i, a.seed, w) for w in a.weights for c in CATEGORIES for i in range(a.tasks)]
    keys = [f"{w}/{c}/{i}" for c, i, _, w in work]
    res = run_tasks(work, plan_one, keys, DispatchOptions(jobs=a.jobs), fresh_process=True)
    print(f"{len(CATEGORIES) * a.tasks} light tasks per weight (seed {a.seed})")
    print(f"{'weight':>8s} {'planned':>8s} {'moves':>6s} {'execution s':>12s} {'planning s':>11s}")
    for w in a.weights:
        rs = [r for (_, _, _, ww), r in zip(work, res, strict=True) if ww == w]
        ok = [r for r in rs if not isinstance(r, TaskFailure)]
        mv = np.mean([r["moves"] for r in ok])
        ex = np.mean([r["execution_s"] for r in ok])
        pl = np.mean([r["plan_s"] for r in ok])
        print(f"{w:8.2f} {len(ok):5d}/{len(rs):<2d} {mv:6.2f} {ex:12.1f} {pl:11.1f}")


if __name__ == "__main__":
    main()
