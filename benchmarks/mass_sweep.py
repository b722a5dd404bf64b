"""In-the-air regrasps against the board's mass: where does planning with motion break down?

Usage: python benchmarks/mass_sweep.py [--masses 0.1,0.25,0.5,1.0] [--tasks 3] [--seed 0]
       [--jobs 2] [--time-limit 120] [--categories tick-drilling,drilling-cutting] [--out FILE]

Runs what ``forceplan bench timing`` runs (min-regrasp with motion, the final plan checked
by the independent verifier) on the same generated tasks, only with the board's mass [kg]
set to each value, and prints per mass and category: tasks planned and verified, median
time per task (planning plus verification, failures count at what they used) and the
regrasps that needed an intermediate pose, and the tasks proved infeasible (some force is
resisted by no reachable pair that also holds the board against its weight alone; see
``forceplan bench timing``). The configs' light board is 0.1 kg, the heavy
one 0.4 kg (1.0 kg before; see ``benchmarks/feasible_mass.py``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import _args  # noqa: E402  (benchmarks/_args.py, next to this script)

from forceplan.planner.regrasp.bench import run_tasks  # noqa: E402
from forceplan.planner.taskgen import generate_tasks  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--masses", type=_args.masses, default="0.1,0.25,0.5,1.0")
    ap.add_argument("--tasks", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--categories", default="random-drilling,tick-drilling,drilling-cutting")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    masses = a.masses
    cats = a.categories.split(",")
    work = [
        (cat, i, t, f"{m:g} kg", a.seed, a.time_limit)
        for m in masses
        for cat in cats
        for i, t in enumerate(generate_tasks(cat, a.tasks, a.seed, mass=m))
    ]
    recs = run_tasks(work, a.jobs)
    print(
        "| mass [kg] | category | planned and verified | proved infeasible | "
        "planned of the feasible | median total [s] | regrasps with intermediate pose |"
    )
    print("|---|---|---|---|---|---|---|")
    for m in masses:
        for cat in cats + ["all"]:
            rs = [
                r
                for r in recs
                if r["object"] == f"{m:g} kg" and (cat == "all" or r["category"] == cat)
            ]
            ok = sum(r["success"] for r in rs)
            inter = [p for r in rs if r["success"] for p in r["intermediate_poses"]]
            med = statistics.median(r["total_s"] for r in rs)
            bad = sum(bool(r.get("infeasible")) for r in rs)
            print(
                f"| {m:g} | {cat} | {ok}/{len(rs)} | {bad} | {ok}/{len(rs) - bad} | {med:.1f} | "
                f"{sum(inter)}/{len(inter)} |"
            )
    if a.out is not None:
        a.out.write_text(json.dumps(recs, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
