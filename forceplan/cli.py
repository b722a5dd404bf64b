"""The `forceplan` command line: a thin layer over the packages."""

from __future__ import annotations

import os

# Our matrices are small: BLAS threads only oversubscribe the cores (and --jobs workers).
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import TYPE_CHECKING  # noqa: E402

from forceplan.planner.argtypes import (  # noqa: E402
    check_output_dir,
    check_output_file,
    int_range,
    positive_float,
    positive_int,
    seed,
)
from forceplan.planner.config import configs_dir  # noqa: E402
from forceplan.planner.dispatch import add_dispatch_arguments, options_from_args  # noqa: E402
from forceplan.planner.errors import ForceplanError  # noqa: E402

if TYPE_CHECKING:
    from forceplan.planner.plan_types import Plan
    from forceplan.planner.regrasp.outer import MotionPlan

#: ``tasks --count`` bound: written one by one, but a typo should not fill a disk.
MAX_TASKS = 1_000_000

DEFAULT_TASK = configs_dir() / "tasks" / "drilling-cutting.yaml"


def _motion_plan_as_plan(mp: MotionPlan) -> Plan:
    """The :class:`Plan` of a planned motion, checked as a plan file would be."""
    from forceplan.planner.plan_types import Plan

    return Plan.from_dict(mp.to_plan().to_dict(), "<planned motion>")


def _cmd_plan(args: argparse.Namespace) -> int:
    import time

    from forceplan.planner.argtypes import check_output_file, picture_path
    from forceplan.planner.io import write_atomic, write_json
    from forceplan.planner.plan import layer1_plan
    from forceplan.planner.sequence import plan_stable_sequence
    from forceplan.planner.show import plan_figure_png
    from forceplan.planner.task import load_task

    out = check_output_file(args.out, [args.task])
    png = check_output_file(picture_path(out), [args.task], flag="--out (its picture)")
    task = load_task(args.task)
    if args.object:
        from dataclasses import replace

        from forceplan.planner.config import load_defaults

        d = load_defaults()
        task = replace(task, board=replace(task.board, mass=d.masses[args.object]))
    chosen = None
    if args.choose_pose or task.pose_auto:
        from forceplan.planner.sequence.pose_search import plan_at_chosen_pose

        chosen = plan_at_chosen_pose(task, args.planner, args.seed, samples=args.samples)
        task = chosen[2].task  # the motion, too, is planned at the chosen pose
    if args.no_motion:
        seq, problem = (
            chosen[:2]
            if chosen
            else plan_stable_sequence(task, args.planner, args.seed, samples=args.samples)
        )
        plan = layer1_plan(problem, seq, args.planner, args.seed)
    else:
        try:
            from forceplan.planner.regrasp.outer import plan_with_motion
        except ImportError as e:  # pragma: no cover
            raise ForceplanError(
                f"motion planning is not available ({e}); use --no-motion"
            ) from None
        t0 = time.perf_counter()
        mp = plan_with_motion(
            task, args.planner, args.seed, time_limit=args.time_limit, samples=args.samples
        )
        plan = _motion_plan_as_plan(mp)
        logging.getLogger(__name__).info("planned with motion in %.1f s", time.perf_counter() - t0)
    content = plan.to_dict()
    write_json(out, content)
    write_atomic(png, plan_figure_png(content))
    t = plan.timing_s or {}
    print(
        f"{args.planner}: {len(plan.configurations)} configurations, {plan.gripper_moves} "
        f"gripper moves for {len(task.forces)} forces; layer 1 {t['stable_sequence']:.2f} s"
        + (
            ""
            if args.no_motion
            else f", intersections {t['sample_intersections']:.2f} s, connect {t['connect']:.2f} s"
        )
    )
    print(f"wrote {out} and {png}")
    return 0


def _cmd_verify(args: argparse.Namespace) -> int:
    from forceplan.planner.plan import load_plan
    from forceplan.planner.verify import verify_plan

    plan = load_plan(args.plan)
    task = None
    if args.task is not None:
        from forceplan.planner.task import load_task

        task = load_task(args.task)
    errors = verify_plan(plan, args.plan, task=task)
    if errors:
        for e in errors:
            print(f"{args.plan}: {e}", file=sys.stderr)
        print(f"{args.plan}: FAILED ({len(errors)} problems)", file=sys.stderr)
        return 1
    n = len(plan.configurations)
    print(
        f"{args.plan}: OK ({n} configurations, {plan.gripper_moves} gripper moves"
        + (f", {len(plan.trajectories)} trajectories" if plan.trajectories else "")
        + ")"
    )
    return 0


def _cmd_tasks(args: argparse.Namespace) -> int:
    import yaml

    from forceplan.planner.argtypes import check_output_dir
    from forceplan.planner.io import write_atomic
    from forceplan.planner.taskgen import CATEGORIES, iter_tasks

    if args.category not in CATEGORIES:
        raise ForceplanError(f"unknown category {args.category!r}; one of {', '.join(CATEGORIES)}")
    out = check_output_dir(args.out)
    from tqdm import tqdm

    n = 0
    bar = tqdm(total=args.count, desc="tasks", unit="task", disable=args.count < 50)
    with bar:
        # written as generated: memory stays flat however large --count is
        for t in iter_tasks(args.category, args.count, args.seed, mass=args.object):
            write_atomic(out / f"{t.name}.yaml", yaml.safe_dump(t.to_dict(), sort_keys=False))
            n += 1
            bar.update()
    print(f"wrote {n} {args.category} tasks to {out}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from forceplan.planner.argtypes import check_output_file
    from forceplan.planner.io import write_atomic
    from forceplan.planner.plan import load_plan
    from forceplan.planner.show import plan_figure_png

    out = check_output_file(args.out, [args.plan])
    strip = check_output_file(
        out.with_name(out.stem + "_regrasps.png"), [args.plan], flag="--out (the regrasp strip)"
    )
    plan = load_plan(args.plan)
    content = plan.to_dict()
    write_atomic(out, plan_figure_png(content))
    print(f"wrote {out}")
    if plan.trajectories:
        from forceplan.envs.scene.strip import regrasp_strip_png

        write_atomic(strip, regrasp_strip_png(content))
        print(f"wrote {strip} (the regrasp sequence, Fig. 9)")
    return 0


def _cmd_bench_regrasps(args: argparse.Namespace) -> int:
    from forceplan.planner.bench import BENCH_CATEGORIES, bench_regrasps

    cats = tuple(args.categories.split(",")) if args.categories else BENCH_CATEGORIES
    from forceplan.planner.taskgen import CATEGORIES

    bad = [c for c in cats if c not in CATEGORIES]
    if bad or not cats:
        raise ForceplanError(
            f"--categories: unknown {bad[0][:40]!r}; a comma-separated subset of "
            f"{', '.join(CATEGORIES)}"
            if bad
            else "--categories: empty"
        )
    bench_regrasps(
        args.tasks,
        args.seed,
        Path(args.out),
        samples=args.samples,
        categories=cats,
        density_tasks=not args.no_density_check,
        dispatch=options_from_args(args),
        choose_pose=args.choose_pose,
    )
    print((Path(args.out) / "summary.md").read_text())
    return 0


def _cmd_bench_stability(args: argparse.Namespace) -> int:
    from forceplan.planner.bench import bench_stability

    res = bench_stability(args.pairs, args.seed, Path(args.out))
    print(json.dumps(res, indent=2))
    return 0 if res["verdicts_identical"] else 1


def _cmd_bench_growth(args: argparse.Namespace) -> int:
    from forceplan.planner.bench import bench_growth
    from forceplan.planner.io import write_json

    rows = bench_growth(args.seed)
    write_json(Path(args.out) / "results.json", rows)
    print("samples  forces  cold s  warm s  warm us per (sample x force)")
    for r in rows:
        print(
            f"{r['samples']:7d} {r['forces']:7d} {r['cold_seconds']:7.3f} {r['seconds']:7.3f} "
            f"{r['per_check_us']:9.2f}"
        )
    return 0


def _cmd_bench_coverage(args: argparse.Namespace) -> int:
    import numpy as np

    from forceplan.planner.config import load_defaults
    from forceplan.planner.io import write_atomic, write_json
    from forceplan.planner.model.pose_region import pose_label
    from forceplan.planner.sequence.coverage import measure_coverage
    from forceplan.planner.show import coverage_png
    from forceplan.planner.task import Task

    d = load_defaults()
    out = Path(args.out)
    res = {}
    for shape in ("box", "disc"):
        board = d.board(shape, None)
        t = Task(board, d.pose, ())
        cov = measure_coverage(t, np.random.default_rng(args.seed), samples=args.samples)
        res[shape] = {
            "pose": list(d.pose),
            "drill_covered": cov.drill_fraction,
            "cut_covered": cov.cut_fraction,
            "points": len(cov.points),
            "configurations": cov.configurations,
            "exhaustive": cov.exhaustive,
        }
        write_atomic(
            out / f"coverage_{shape}.png",
            coverage_png(
                cov,
                board,
                f"{shape} at {pose_label(d.pose)}: drills {cov.drill_fraction:.0%}, "
                f"60 N cuts {cov.cut_fraction:.0%} covered",
            ),
        )
        print(
            f"{shape}: drill points covered {cov.drill_fraction:.1%}, 60 N cut directions covered "
            f"{cov.cut_fraction:.1%} ({len(cov.points)} points, {cov.configurations} configurations)"
        )
    write_json(out / "results.json", res)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="forceplan", description=__doc__)
    p.add_argument("-v", "--verbose", action="store_true", help="log progress")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("plan", help="plan a task")
    s.add_argument(
        "task",
        nargs="?",
        default=str(DEFAULT_TASK),
        help="task file (default: configs/tasks/drilling-cutting.yaml)",
    )
    s.add_argument("--planner", choices=("min-regrasp", "greedy", "random"), default="min-regrasp")
    s.add_argument("--seed", type=seed, default=0)
    s.add_argument(
        "--object", choices=("light", "heavy"), default=None, help="override the board's mass"
    )
    s.add_argument(
        "--samples", type=positive_int, default=None, help="layer-1 samples (default from configs/)"
    )
    s.add_argument(
        "--no-motion", action="store_true", help="stop after the stable sequence (layer 1)"
    )
    s.add_argument(
        "--choose-pose",
        action="store_true",
        help="layer 1 chooses the board's pose in the task's pose_region (as `pose: auto`)",
    )
    s.add_argument(
        "--time-limit",
        type=positive_float,
        default=None,
        help="planning budget [s] (default: configs/defaults.yaml planning.time_limit, 300)",
    )
    s.add_argument(
        "--out", default="out/plan.json", help="plan file (its picture goes beside it as .png)"
    )
    s.set_defaults(func=_cmd_plan)

    s = sub.add_parser("verify", help="re-check every claim of a plan")
    s.add_argument("plan")
    s.add_argument(
        "--task",
        default=None,
        help="task file the plan must answer (default: the plan's own copy of its task)",
    )
    s.set_defaults(func=_cmd_verify)

    s = sub.add_parser("tasks", help="generate task files")
    s.add_argument("category")
    s.add_argument("--count", type=int_range(1, MAX_TASKS), default=10)
    s.add_argument("--seed", type=seed, default=0)
    s.add_argument("--object", choices=("light", "heavy"), default=None)
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_tasks)

    s = sub.add_parser(
        "show", help="draw a plan (and its regrasp sequence when it has trajectories)"
    )
    s.add_argument("plan")
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_show)

    b = sub.add_parser("bench", help="benchmarks").add_subparsers(dest="bench", required=True)
    s = b.add_parser("regrasps", help="Table I")
    s.add_argument("--tasks", type=positive_int, default=100)
    s.add_argument("--seed", type=seed, default=0)
    add_dispatch_arguments(s)
    s.add_argument("--samples", type=positive_int, default=None)
    s.add_argument("--categories", default=None, help="comma-separated subset")
    s.add_argument(
        "--no-density-check",
        action="store_true",
        help="skip re-planning with 2x/4x samples where min-regrasp is above the paper",
    )
    s.add_argument(
        "--choose-pose", action="store_true", help="layer 1 chooses each task's board pose"
    )
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_bench_regrasps)
    s = b.add_parser("stability", help="fast check vs plain linprog")
    s.add_argument("--pairs", type=positive_int, default=4000)
    s.add_argument("--seed", type=seed, default=0)
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_bench_stability)
    s = b.add_parser("growth", help="layer-1 time as samples and forces double")
    s.add_argument("--seed", type=seed, default=0)
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_bench_growth)
    s = b.add_parser("coverage", help="which board points the default pose covers")
    s.add_argument("--seed", type=seed, default=0)
    s.add_argument(
        "--samples",
        type=positive_int,
        default=None,
        help="sample this many configurations (default: every candidate pair at the pose)",
    )
    s.add_argument("--out", required=True)
    s.set_defaults(func=_cmd_bench_coverage)

    from forceplan.planner.batch import add_batch

    add_batch(sub)

    # the other packages' commands, when installed
    try:
        from forceplan.planner.regrasp.export_cli import register as export_register
    except ImportError:
        pass
    else:
        export_register(sub)
    try:
        from forceplan.planner.regrasp.cli import add_bench_timing
    except ImportError:
        pass
    else:
        add_bench_timing(b)
    try:
        from forceplan.envs.scene.cli import add_bench_agreement
        from forceplan.envs.scene.cli import register as scene_register

        scene_register(sub)
        add_bench_agreement(b)
    except ImportError:
        pass
    try:
        from forceplan.training.cli import add_bench_proposer_arguments, bench_proposer
        from forceplan.training.cli import register as training_register
    except ImportError:
        pass
    else:
        training_register(sub)
        s = b.add_parser(
            "proposer", help="min-regrasp seeded by the learned proposer vs uniform sampling"
        )
        add_bench_proposer_arguments(s)
        s.set_defaults(func=bench_proposer)
    return p


#: Per command: the arguments it reads (files) and its ``--out`` kind, checked before any work.
_PATHS: dict[str, tuple[tuple[str, ...], str | None]] = {
    "plan": (("task",), None),  # the plan and its picture are checked in _cmd_plan
    "verify": ((), None),
    "show": (("plan",), None),  # checked in _cmd_show with its strip
    "tasks": ((), None),  # checked in _cmd_tasks
    "bench": ((), "dir"),
    "batch": ((), "dir"),
    "render": (("plan",), "dir"),
    "animate": (("plan",), "file"),
    "simulate": (("plan",), "file"),
    "export": (("plan",), "file"),
    "train": (("config", "resume"), "dir"),
    "evaluate": (("policy",), "dir"),
}


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main process so that it unwinds like Ctrl-C (no partial file)."""


_MAIN_PID = os.getpid()


def _on_sigterm(signum, frame) -> None:  # pragma: no cover - exercised in a subprocess
    import signal

    if os.getpid() != _MAIN_PID:  # a worker process: die as SIGTERM would
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    raise _Terminated()


def _check_paths(args: argparse.Namespace) -> None:
    inputs, kind = _PATHS.get(args.command, ((), None))
    out = getattr(args, "out", None)
    if out is None or kind is None:
        return
    if kind == "dir":
        check_output_dir(out)
    else:
        check_output_file(out, [getattr(args, i, None) for i in inputs])


def _short(msg: str, limit: int = 1500) -> str:
    """A message cut to ``limit`` characters (a message never floods the terminal)."""
    return msg if len(msg) <= limit else msg[: limit - 20] + " ... (cut)"


def main(argv: list[str] | None = None) -> int:
    import signal

    global _MAIN_PID
    _MAIN_PID = os.getpid()
    signal.signal(signal.SIGTERM, _on_sigterm)
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        _check_paths(args)
        rc = args.func(args)
    except ForceplanError as e:
        print(f"forceplan {args.command}: error: {_short(str(e))}", file=sys.stderr)
        return 2
    except _Terminated:
        print("forceplan: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("forceplan: interrupted", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError) as e:
        print(
            f"forceplan {args.command}: error: out of resources ({type(e).__name__})",
            file=sys.stderr,
        )
        return 2
    except Exception as e:  # the last guard: one line; the traceback only with -v
        if args.verbose:
            raise
        print(
            f"forceplan {args.command}: internal error: {type(e).__name__}: {_short(str(e))} "
            "(rerun with -v for the traceback)",
            file=sys.stderr,
        )
        return 70
    return int(rc or 0)
