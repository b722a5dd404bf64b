"""``forceplan bench timing`` (Table II), added to the lead's CLI by :func:`add_bench_timing`."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from forceplan.planner.argtypes import positive_float, positive_int, seed
from forceplan.planner.dispatch import add_dispatch_arguments, options_from_args
from forceplan.planner.errors import ForceplanError

log = logging.getLogger(__name__)


def _cmd_bench_timing(args: argparse.Namespace) -> int:
    """Run :func:`forceplan.planner.regrasp.bench.bench_timing`; exit code 0 when it ran (see summary.md)."""
    from forceplan.planner.regrasp.bench import PAPER_TABLE_II, bench_timing

    if args.tasks < 1:
        raise ForceplanError(f"--tasks must be at least 1, got {args.tasks}")
    if args.jobs < 1:
        raise ForceplanError(f"--jobs must be at least 1, got {args.jobs}")
    if args.time_limit is not None and args.time_limit <= 0:
        raise ForceplanError(f"--time-limit must be positive, got {args.time_limit}")
    cats = tuple(args.categories.split(",")) if args.categories else tuple(PAPER_TABLE_II)
    from forceplan.planner.taskgen import CATEGORIES

    bad = [c for c in cats if c not in CATEGORIES]
    if bad:
        raise ForceplanError(f"unknown categories {bad}; one of {', '.join(CATEGORIES)}")
    objs = tuple(args.objects.split(","))
    if not objs or any(o not in ("light", "heavy") for o in objs):
        raise ForceplanError(
            f"--objects: light and/or heavy, comma-separated; got {args.objects!r}"
        )
    if args.mass is not None:
        from forceplan.planner.config import load_defaults

        top = load_defaults().limits.mass
        if args.mass > top:
            raise ForceplanError(
                f"--mass: {args.mass:g} kg is outside the plausible range (0, {top:g}] kg"
            )
    out = Path(args.out)
    recs = bench_timing(
        args.tasks,
        args.seed,
        out,
        jobs=args.jobs,
        time_limit=args.time_limit,
        categories=cats,
        objects=objs,
        dispatch=options_from_args(args),
        mass_kg=args.mass,
    )
    ok = sum(r["success"] for r in recs)
    print(
        f"bench timing: {ok}/{len(recs)} tasks planned and verified; wrote {out / 'results.json'} "
        f"and {out / 'summary.md'}"
    )
    return 0


def add_bench_timing(bench_subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``bench timing [--tasks N] [--seed S] [--jobs N] [--time-limit S] [--mass KG] --out DIR``.

    Args:
        bench_subparsers: The ``bench`` command's subparsers.

    Returns:
        The new parser (its ``func`` returns the exit code).
    """
    s = bench_subparsers.add_parser(
        "timing", help="Table II: per-layer planning time, light and heavy boards"
    )
    s.add_argument(
        "--tasks",
        type=positive_int,
        default=100,
        help="tasks per category and object (default 100, the paper's)",
    )
    s.add_argument("--seed", type=seed, default=0)
    add_dispatch_arguments(s)
    s.add_argument(
        "--time-limit",
        type=positive_float,
        default=None,
        help="planning budget per task [s] (default: configs' planning.bench_time_limit, 120)",
    )
    s.add_argument(
        "--categories",
        default=None,
        help="comma-separated categories (default: those of the paper's Table II)",
    )
    s.add_argument(
        "--objects",
        default="light,heavy",
        help="comma-separated board masses: light, heavy (default both)",
    )
    s.add_argument(
        "--mass",
        type=positive_float,
        default=None,
        metavar="KG",
        help="the board's mass [kg] for the objects of --objects (default: each object's "
        "mass in configs/defaults.yaml); the tasks are the same at any mass",
    )
    s.add_argument("--out", required=True, help="output folder (results.json, summary.md)")
    s.set_defaults(func=_cmd_bench_timing)
    return s
