"""What the projected releases bring: the same tasks planned with and without them.

Usage: python benchmarks/release_projections.py [--tasks 6] [--seed 0] [--object heavy]
       [--category random-drilling] [--time-limit 120] [--jobs 2] [--projections 6]

Plans the first ``--tasks`` generated tasks of one category with motion (min-regrasp, as
``forceplan bench timing`` does, each plan verified), once with
``RegraspOptions.defaults(release_projections=N)`` and once with 0 (no projected releases; the code
is the same otherwise), and prints per task whether it planned and in how long, then the
totals of both runs. The budget is wall-clock, so run it on an idle machine.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys

from forceplan.planner.regrasp import bench, outer
from forceplan.planner.regrasp.types import RegraspOptions
from forceplan.planner.taskgen import generate_tasks


def run(n_proj: int, category: str, tasks: int, seed: int, obj: str, tl: float, jobs: int):
    """Records of :func:`forceplan.planner.regrasp.bench.run_tasks` with ``n_proj`` projections."""
    bench.plan_with_motion = functools.partial(
        outer.plan_with_motion, options=RegraspOptions.defaults(release_projections=n_proj)
    )
    work = [
        (category, i, t, obj, seed, tl)
        for i, t in enumerate(generate_tasks(category, tasks, seed, mass=obj))
    ]
    return bench.run_tasks(work, jobs)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--object", default="heavy", choices=("light", "heavy"))
    ap.add_argument("--category", default="random-drilling")
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument(
        "--projections", type=int, default=RegraspOptions.defaults().release_projections
    )
    a = ap.parse_args(argv)
    rows = {}
    for n in (a.projections, 0):
        rows[n] = run(n, a.category, a.tasks, a.seed, a.object, a.time_limit, a.jobs)
    print(f"| task | {a.projections} projections | none |")
    print("|---|---|---|")
    for with_, without in zip(rows[a.projections], rows[0], strict=True):
        cells = [
            f"{'planned' if r['success'] else 'failed'} {r.get('total_s', 0.0):.1f} s"
            for r in (with_, without)
        ]
        print(f"| {with_['task']} | {cells[0]} | {cells[1]} |")
    for n, recs in rows.items():
        ok = sum(r["success"] for r in recs)
        med = statistics.median(r.get("total_s", 0.0) for r in recs)
        print(f"release_projections={n}: {ok}/{len(recs)} planned, median total {med:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
