"""``forceplan batch``: plan every task file of a folder, one plan file per task.

The tasks run through :func:`forceplan.planner.dispatch.run_tasks` (this process, local
processes or Ray); each is planned from the same seed as ``forceplan plan TASK --seed S``
would, and with motion in a process of its own (OMPL is seeded once per process), so a
task's plan does not depend on where it ran. The plans are written here, by the driver.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forceplan.planner.dispatch import DispatchOptions, TaskFailure, run_tasks
from forceplan.planner.errors import ForceplanError

log = logging.getLogger(__name__)

#: Task file suffixes ``batch`` reads.
TASK_SUFFIXES = (".yaml", ".yml", ".json")


@dataclass(frozen=True)
class BatchOptions:
    """What to plan.

    Attributes:
        planner: Layer-1 planner (min-regrasp, greedy, random).
        seed: Seed of every task (the same as ``forceplan plan --seed``).
        motion: Plan with motion (layers 2-4) too; else layer 1 only.
        samples: Layer-1 samples (None: configs' default).
        time_limit: Motion-planning budget per task [s] (None: configs' default).
    """

    planner: str = "min-regrasp"
    seed: int = 0
    motion: bool = False
    samples: int | None = None
    time_limit: float | None = None


def task_files(task_dir: Path) -> list[Path]:
    """The task files of a folder, sorted by name (ForceplanError when there are none, or two
    share a stem and so a plan file)."""
    if not task_dir.is_dir():
        raise ForceplanError(f"TASK_DIR {task_dir}: not a folder")
    files = sorted(f for f in task_dir.iterdir() if f.suffix in TASK_SUFFIXES and f.is_file())
    if not files:
        raise ForceplanError(f"TASK_DIR {task_dir}: no task files ({', '.join(TASK_SUFFIXES)})")
    stems: dict[str, Path] = {}
    for f in files:
        if f.stem in stems:
            raise ForceplanError(
                f"TASK_DIR {task_dir}: {stems[f.stem].name} and {f.name} would share a plan file"
            )
        stems[f.stem] = f
    return files


def plan_one(item: tuple[str, dict[str, Any], BatchOptions]) -> dict[str, Any]:
    """Plan one task (a worker's job): ``{"record": ..., "plan": plan dict or None}``.

    A task that cannot be planned (infeasible, no motion found) is a record with
    ``success`` false and its ``error``; no plan.
    """
    import time

    from forceplan.planner.task import task_from_dict

    name, task_dict, o = item
    task = task_from_dict(task_dict, name)
    rec: dict[str, Any] = {"task": name, "planner": o.planner, "seed": o.seed, "motion": o.motion}
    t0 = time.perf_counter()
    try:
        if o.motion:
            from forceplan.planner.regrasp.outer import plan_with_motion

            mp = plan_with_motion(task, o.planner, o.seed, o.time_limit, samples=o.samples)
            plan = mp.to_plan()
        else:
            from forceplan.planner.plan import layer1_plan
            from forceplan.planner.sequence import plan_stable_sequence

            seq, problem = plan_stable_sequence(task, o.planner, o.seed, samples=o.samples)
            plan = layer1_plan(problem, seq, o.planner, o.seed)
    except ForceplanError as e:
        rec.update(
            success=False,
            gripper_moves=None,
            error=f"{type(e).__name__}: {e}",
            timing_s={"total": time.perf_counter() - t0},
        )
        return {"record": rec, "plan": None}
    content = plan.to_dict()
    rec.update(
        success=True,
        gripper_moves=plan.gripper_moves,
        configurations=len(plan.configurations),
        timing_s=dict(plan.timing_s or {}),
    )
    return {"record": rec, "plan": content}


def batch(
    task_dir: Path, out_dir: Path, options: BatchOptions, dispatch: DispatchOptions
) -> list[dict[str, Any]]:
    """Plan every task file of ``task_dir``; write ``out_dir/<stem>.plan.json`` per planned
    task, ``results.jsonl`` as tasks finish and ``results.json`` (one record per task).

    Every task file is read and checked before any work (a malformed one: ForceplanError
    naming it, nothing written).

    Returns:
        The records, in the order of the task files' names.
    """
    from forceplan.planner.io import write_json
    from forceplan.planner.task import load_task

    files = task_files(task_dir)
    work = [(f.name, load_task(f).to_dict(), options) for f in files]
    plans = [out_dir / f"{f.stem}.plan.json" for f in files]
    for f, p in zip(files, plans, strict=True):
        if p.resolve() == f.resolve():
            raise ForceplanError(f"--out {out_dir}: {p.name} is one of the tasks")

    def keep(i: int, res: dict[str, Any]) -> dict[str, Any]:
        rec = res["record"]
        if res["plan"] is not None:
            write_json(plans[i], res["plan"])
            rec["plan"] = plans[i].name
        return rec

    meta = {
        "command": "batch",
        "task_dir": str(task_dir.resolve()),
        "tasks": [f.name for f in files],
        **options.__dict__,
    }
    res = run_tasks(
        work,
        plan_one,
        [f.name for f in files],
        dispatch,
        results_path=out_dir / "results.jsonl",
        meta=meta,
        fresh_process=options.motion,
        desc="batch",
        on_result=keep,
    )
    recs = []
    for (name, _, o), r in zip(work, res, strict=True):
        if isinstance(r, TaskFailure):
            r = {
                "task": name,
                "planner": o.planner,
                "seed": o.seed,
                "motion": o.motion,
                "success": False,
                "gripper_moves": None,
                "error": f"not run: {r.reason}",
                "timing_s": {},
            }
        recs.append(r)
    write_json(out_dir / "results.json", recs)
    return recs


def _cmd_batch(args: Any) -> int:
    """``forceplan batch``: exit 0 when every task was planned, 1 when some were not."""
    from forceplan.planner.dispatch import options_from_args

    dispatch = options_from_args(args)
    out = Path(args.out)
    recs = batch(
        Path(args.task_dir),
        out,
        BatchOptions(
            planner=args.planner,
            seed=args.seed,
            motion=args.motion,
            samples=args.samples,
            time_limit=args.time_limit,
        ),
        dispatch,
    )
    ok = sum(r["success"] for r in recs)
    print(f"batch: {ok}/{len(recs)} tasks planned; wrote {out / 'results.json'}")
    for r in recs:
        if not r["success"]:
            print(f"  {r['task']}: {r.get('error')}")
    return 0 if ok == len(recs) else 1


def add_batch(subparsers: Any) -> Any:
    """Add ``batch TASK_DIR --out DIR [--planner P] [--seed S] [--motion] [--samples N]
    [--time-limit S] [--jobs N] [--backend local|ray] [--ray-address ADDR] [--resume]``."""
    from forceplan.planner.argtypes import positive_float, positive_int, seed
    from forceplan.planner.dispatch import add_dispatch_arguments

    s = subparsers.add_parser("batch", help="plan every task file of a folder")
    s.add_argument("task_dir", metavar="TASK_DIR", help="folder of task files (.yaml, .json)")
    s.add_argument("--planner", choices=("min-regrasp", "greedy", "random"), default="min-regrasp")
    s.add_argument("--seed", type=seed, default=0, help="seed of every task")
    s.add_argument("--motion", action="store_true", help="plan with motion (default: layer 1)")
    s.add_argument("--samples", type=positive_int, default=None, help="layer-1 samples")
    s.add_argument(
        "--time-limit", type=positive_float, default=None, help="motion budget per task [s]"
    )
    add_dispatch_arguments(s)
    s.add_argument("--out", required=True, help="output folder: <task>.plan.json, results.json(l)")
    s.set_defaults(func=_cmd_batch)
    return s
