"""Table II: per-layer planning time for light and heavy boards (``forceplan bench timing``)."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from forceplan.planner.dispatch import DispatchOptions, TaskFailure
from forceplan.planner.dispatch import run_tasks as dispatch_tasks
from forceplan.planner.errors import ForceplanError, InfeasibleTaskError
from forceplan.planner.io import write_atomic, write_json
from forceplan.planner.regrasp.outer import MotionSequencePlanner
from forceplan.planner.regrasp.verify import verify_trajectories
from forceplan.planner.sequence.problem import Layer1Problem, force_no_pair_holds
from forceplan.planner.taskgen import generate_tasks

log = logging.getLogger(__name__)

#: The paper's Table II, mean (std) [s]: category -> object -> (StabSeq, SampInt, Connect).
PAPER_TABLE_II: dict[str, dict[str, tuple[str, str, str]]] = {
    "random-drilling": {
        "heavy": ("11.2(2.5)", "50.1(4.7)", "440.0(62.3)"),
        "light": ("10.9(2.8)", "17.8(1.9)", "155.5(11.4)"),
    },
    "tick-drilling": {
        "heavy": ("11.7(0.8)", "12.8(1.0)", "114.4(17.3)"),
        "light": ("11.9(0.8)", "5.0(0.3)", "39.8(8.3)"),
    },
    "drilling-cutting": {
        "heavy": ("2.2(0.2)", "20.6(1.2)", "139.1(25.0)"),
        "light": ("1.9(0.4)", "6.6(0.7)", "71(14.1)"),
    },
}
KEYS = ("stable_sequence", "sample_intersections", "connect")


def _blank_record(category: str, task, mass: str, seed: int) -> dict:
    """A task's record before (or without) planning: nothing planned, nothing verified."""
    return {
        "category": category,
        "task": task.name,
        "planner": "min-regrasp",
        "seed": seed,
        "object": mass,
        "mass_kg": task.board.mass,
        "gripper_moves": None,
        "layer1_gripper_moves": None,
        "success": False,
        "timing_s": dict.fromkeys(KEYS, 0.0),
        "intermediate_poses": [],
        "error": None,
        "infeasible": False,
    }


def _one(category: str, i: int, task, mass: str, seed: int, time_limit: float) -> dict:
    rec = _blank_record(category, task, mass, seed)
    t0 = time.perf_counter()
    planner = MotionSequencePlanner(task, "min-regrasp", seed, time_limit)
    try:
        mp = planner.plan()
        rec["plan_s"] = time.perf_counter() - t0
        plan = mp.to_plan("min-regrasp", seed)
        errs = verify_trajectories(plan)
        rec.update(
            gripper_moves=mp.sequence.gripper_moves,
            success=not errs,
            timing_s=mp.timing_s,
            intermediate_poses=[r["intermediate_pose"] for r in mp.regrasps if r["from"] >= 1],
            verify_errors=errs[:5],
            # the robot's time regrasping [s]: the plan's total and each trajectory's
            execution_s=plan.extra.get("execution_s"),
            regrasp_execution_s=[t.duration_s for t in plan.trajectories or ()],
        )
    except InfeasibleTaskError as e:
        rec["error"] = f"{type(e).__name__}: {e}"
        rec["total_s"] = time.perf_counter() - t0
        rec["layer1_gripper_moves"] = getattr(planner, "layer1_gripper_moves", None)
        # the samples resisted some force at no configuration: is the task infeasible
        # outright? (checked over every reachable pair, after the timing)
        rec["infeasible"] = proved_infeasible(task)
        return rec
    except ForceplanError as e:
        rec["error"] = f"{type(e).__name__}: {e}"
    # layer 1's minimum over the same samples, also when the regrasps failed
    rec["layer1_gripper_moves"] = getattr(planner, "layer1_gripper_moves", None)
    rec["total_s"] = time.perf_counter() - t0
    return rec


def proved_infeasible(task) -> bool:
    """Whether some force of the task is resisted by no reachable pair that also holds the
    board against its weight alone (:func:`forceplan.planner.sequence.problem.force_no_pair_holds`)."""
    try:
        return force_no_pair_holds(Layer1Problem(task)) is not None
    except InfeasibleTaskError:  # no reachable pair at all
        return True


def bench_timing(
    tasks: int,
    seed: int,
    out_dir: Path,
    jobs: int = 1,
    time_limit: float | None = None,
    categories: tuple[str, ...] = tuple(PAPER_TABLE_II),
    objects: tuple[str, ...] = ("light", "heavy"),
    dispatch: DispatchOptions | None = None,
    mass_kg: float | None = None,
) -> list[dict]:
    """Plan with motion on ``tasks`` tasks per category and object; write results.json, summary.md.

    Args:
        tasks: Tasks per category and object.
        seed: Task-generation and planning seed.
        out_dir: Output folder.
        jobs: Parallel processes (1: in this process).
        time_limit: Budget per task [s] (default: configs' ``planning.bench_time_limit``).
        categories: Categories to run.
        objects: Board masses to run (``light``, ``heavy``).
        dispatch: Backend, processes, address, resume (overrides ``jobs``); the records
            are appended to ``out_dir/results.jsonl`` as tasks finish.
        mass_kg: The board's mass [kg] for every object of ``objects`` (None: each
            object's mass from configs); the tasks are the same as at the configs' mass.

    Returns:
        The records (keys: category, task, planner, seed, object, mass_kg,
        gripper_moves, layer1_gripper_moves, success, timing_s, intermediate_poses).
    """
    if mass_kg is not None and not (np.isfinite(mass_kg) and mass_kg > 0):
        raise ForceplanError(f"mass_kg: a positive finite number of kg, got {mass_kg!r}")
    if time_limit is None:
        from forceplan.planner.config import load_defaults

        time_limit = load_defaults().bench_time_limit
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    work = []
    for mass in objects:
        for cat in categories:
            m = mass if mass_kg is None else mass_kg
            for i, t in enumerate(generate_tasks(cat, tasks, seed, mass=m)):
                work.append((cat, i, t, mass, seed, time_limit))
    meta = {
        "command": "bench timing",
        "tasks": tasks,
        "seed": seed,
        "time_limit": time_limit,
        "categories": list(categories),
        "objects": list(objects),
    }
    if mass_kg is not None:  # (absent otherwise: runs without it resume as before)
        meta["mass_kg"] = mass_kg
    recs = run_tasks(work, jobs, dispatch, out_dir / "results.jsonl", meta)
    write_json(out_dir / "results.json", recs)
    write_atomic(out_dir / "summary.md", summary(recs))
    return recs


def run_tasks(
    work: list[tuple],
    jobs: int = 1,
    dispatch: DispatchOptions | None = None,
    results_path: Path | None = None,
    meta: dict | None = None,
) -> list[dict]:
    """Plan with motion and verify each task of ``work``, each in a process of its own.

    OMPL takes one seed per process and its stream carries over from task to task, so
    every task runs in a fresh process (:func:`forceplan.planner.dispatch.run_tasks` with
    ``fresh_process``): a task's record depends only on the task and its seed, whatever
    ``jobs`` or the backend.

    Args:
        work: One tuple per task: (category, index, task, object label, seed, time limit [s]).
        jobs: Parallel processes (overridden by ``dispatch``).
        dispatch: Backend, processes, address, resume.
        results_path: JSON-lines file the records are appended to as tasks finish.
        meta: The run's description in that file (checked on resume).

    Returns:
        One record per task, in the order of ``work``.
    """
    opts = dispatch or DispatchOptions(jobs=jobs, progress=False)
    keys = [f"{w[3]}/{w[0]}/{w[1]}" for w in work]
    res = dispatch_tasks(
        work, _one_item, keys, opts, results_path, meta, fresh_process=True, desc="bench timing"
    )
    return [
        _not_run(w, r) if isinstance(r, TaskFailure) else r for w, r in zip(work, res, strict=True)
    ]


def _one_item(w: tuple) -> dict:
    return _one(*w)


def _not_run(w: tuple, failure: TaskFailure) -> dict:
    """The record of a task that could not be run (its worker died twice)."""
    category, _, task, mass, seed, _ = w
    return {
        **_blank_record(category, task, mass, seed),
        "error": f"not run: {failure.reason}",
        "total_s": 0.0,
    }


def _label(rs: list[dict], mass: str) -> str:
    """The object's cell: its label and the board's mass [kg] (e.g. ``heavy (1 kg)``)."""
    kg = sorted({r["mass_kg"] for r in rs if r.get("mass_kg") is not None})
    return f"{mass} ({', '.join(f'{m:g}' for m in kg)} kg)" if kg else mass


#: [s] a task taking longer than this counts in the summary's *over 60 s*.
SLOW_TASK_S = 60.0


def board_times(recs: list[dict]) -> list[str]:
    """Markdown lines: per object, over every task of every category, the median planning
    time (``plan_s``: the three layers, each regrasp verified as it is planned; tasks that
    failed count with ``total_s``), the median and largest total (with the time
    parameterisation and the final verification) and how many tasks took over
    :data:`SLOW_TASK_S`."""
    lines = [
        "## Time per task, all categories",
        "",
        "| object | tasks | median planning [s] | median total [s] | max total [s] | over 60 s |",
        "|---|---|---|---|---|---|",
    ]
    for mass in ("light", "heavy"):
        rs = [r for r in recs if r["object"] == mass]
        if not rs:
            continue
        plan = [r.get("plan_s", r["total_s"]) for r in rs]
        tot = [r["total_s"] for r in rs]
        slow = sum(t > SLOW_TASK_S for t in tot)
        lines.append(
            f"| {_label(rs, mass)} | {len(rs)} | {np.median(plan):.1f} | {np.median(tot):.1f} | "
            f"{max(tot):.1f} | {slow} |"
        )
    return lines


def summary(recs: list[dict]) -> str:
    """Markdown table: mean (std) per layer beside the paper's figures, success, intermediate poses."""
    lines = [
        "# Table II: planning time per layer [s], mean (std) over successful tasks",
        "",
        "| category | object | tasks | success | feasible | success of feasible | StabSeq | "
        "SampInt | Connect | median total | regrasps with intermediate pose | paper StabSeq | "
        "paper SampInt | paper Connect |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    cats = sorted({r["category"] for r in recs})
    for cat in cats:
        for mass in ("light", "heavy"):
            rs = [r for r in recs if r["category"] == cat and r["object"] == mass]
            if not rs:
                continue
            ok = [r for r in rs if r["success"]]
            feas = [r for r in rs if not r.get("infeasible", False)]
            of_feas = f"{len(ok) / len(feas):.2f}" if feas else "-"
            cells = []
            for k in KEYS:
                v = np.array([r["timing_s"][k] for r in ok])
                cells.append(f"{v.mean():.1f} ({v.std():.1f})" if len(v) else "-")
            tot = np.median([r["total_s"] for r in rs])
            ip = [x for r in ok for x in r["intermediate_poses"]]
            frac = f"{np.mean(ip):.2f} of {len(ip)}" if ip else "-"
            paper = PAPER_TABLE_II.get(cat, {}).get(mass, ("-", "-", "-"))
            lines.append(
                f"| {cat} | {_label(rs, mass)} | {len(rs)} | {len(ok) / len(rs):.2f} | {len(feas)} | {of_feas} | "
                f"{' | '.join(cells)} | "
                f"{tot:.1f} | {frac} | {' | '.join(paper)} |"
            )
    lines += ["", *board_times(recs)]
    lines += [
        "",
        "Our times: this machine, 2 shared CPU cores; the paper: OpenRAVE on its own hardware.",
        "*feasible*: tasks not proved infeasible. A task is proved infeasible when some force is",
        "resisted by no pair of reachable arm states (all of them, not samples) that also holds",
        "the board against its weight alone at x: no plan with motion exists for it.",
        "",
        "## Gripper moves and failures",
        "",
        "*layer 1's minimum*: min-regrasp alone on the same task and samples (no regrasp-aware",
        "costs), over the same planned tasks; *ratio*: mean moves with motion over it.",
        "",
        "| category | object | mean gripper moves (planned tasks) | layer 1's minimum | ratio | "
        "failures by cause |",
        "|---|---|---|---|---|---|",
    ]
    for cat in cats:
        for mass in ("light", "heavy"):
            rs = [r for r in recs if r["category"] == cat and r["object"] == mass]
            if not rs:
                continue
            mv = [r["gripper_moves"] for r in rs if r["success"]]
            l1 = [r.get("layer1_gripper_moves") for r in rs if r["success"]]
            if mv and all(v is not None for v in l1):
                ratio = f"{np.mean(mv) / np.mean(l1):.2f}" if np.mean(l1) > 0 else "-"
                l1_cells = f"{np.mean(l1):.2f} | {ratio}"
            else:
                l1_cells = "- | -"
            causes: dict[str, int] = {}
            for r in rs:
                if r["success"]:
                    continue
                why = (r.get("error") or "failed verification").split(":")[0]
                if r.get("infeasible"):
                    why += " (proved)"
                causes[why] = causes.get(why, 0) + 1
            cell = ", ".join(f"{k} {v}" for k, v in sorted(causes.items())) or "-"
            mean_mv = f"{np.mean(mv):.2f}" if mv else "-"
            lines.append(f"| {cat} | {_label(rs, mass)} | {mean_mv} | {l1_cells} | {cell} |")
    return "\n".join(lines) + "\n"
