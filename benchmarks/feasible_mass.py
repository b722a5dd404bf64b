"""Which generated tasks can be planned at all, against the board's mass?

Usage: python benchmarks/feasible_mass.py [--masses 0.1,0.3,0.5,0.7,1.0] [--tasks 10] [--seed 0]
       [--categories random-drilling,tick-drilling,drilling-cutting] [--jobs 2]

For each mass [kg] and category, generates the tasks ``forceplan bench timing`` plans and
counts those proved infeasible for planning with motion: some force is resisted by no
compatible pair of reachable arm states that also holds the board against its weight alone
at x (:func:`forceplan.planner.sequence.problem.force_no_pair_holds`, every pair checked, not samples; collisions
ignored, so the count can only err towards "feasible"). No motion is planned. It also prints,
per mass, the share of arm states whose gripper alone holds the board at x (a release there
needs no intermediate pose).

Two numbers decide what a "heavy" board is for: a heavy board needs an intermediate pose
for every regrasp (no single grip holds it at x), and a benchmark's tasks should have plans.
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import _args  # noqa: E402  (benchmarks/_args.py, next to this script)
import numpy as np  # noqa: E402

from forceplan.planner.model.geometry import pose_to_se3  # noqa: E402
from forceplan.planner.regrasp.bench import proved_infeasible  # noqa: E402
from forceplan.planner.sequence.problem import Layer1Problem  # noqa: E402
from forceplan.planner.taskgen import generate_tasks  # noqa: E402


def _infeasible(args: tuple[str, int, int, float]) -> bool:
    cat, i, seed, mass = args
    return proved_infeasible(generate_tasks(cat, i + 1, seed, mass=mass)[i])


def _single_grip_share(mass: float, seed: int) -> float:
    from forceplan.planner.regrasp.pose_tables import holdable_at_pose

    task = generate_tasks("tick-drilling", 1, seed, mass=mass)[0]
    h = holdable_at_pose(Layer1Problem(task), pose_to_se3(np.array(task.pose)))
    return float(np.concatenate([h["left"], h["right"]]).mean())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--masses", type=_args.masses, default="0.1,0.3,0.5,0.7,1.0")
    ap.add_argument("--tasks", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--categories", default="random-drilling,tick-drilling,drilling-cutting")
    a = ap.parse_args()
    masses = a.masses
    if a.tasks < 1:
        print("feasible_mass: --tasks must be >= 1", file=sys.stderr)
        return 2
    cats = a.categories.split(",")
    work = [(c, i, a.seed, m) for m in masses for c in cats for i in range(a.tasks)]
    with ProcessPoolExecutor(max_workers=max(1, a.jobs)) as ex:
        bad = list(ex.map(_infeasible, work, chunksize=1))
    print(
        "| mass [kg] | arm states holding the board alone at x | "
        + " | ".join(f"{c}: proved infeasible" for c in cats)
        + " | all |"
    )
    print("|---|---|" + "---|" * (len(cats) + 1))
    for m in masses:
        cells = []
        tot = 0
        for c in cats:
            k = sum(b for (c_, _, _, m_), b in zip(work, bad, strict=True) if c_ == c and m_ == m)
            tot += k
            cells.append(f"{k}/{a.tasks}")
        share = _single_grip_share(m, a.seed)
        print(f"| {m:g} | {share:.0%} | " + " | ".join(cells) + f" | {tot}/{a.tasks * len(cats)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
