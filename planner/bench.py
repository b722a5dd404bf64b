"""Benchmarks: Table I (gripper moves), stability-check throughput, layer-1 growth, coverage."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.planner.dispatch import DispatchOptions, TaskFailure, run_tasks
from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.io import write_atomic, write_json
from forceplan.planner.model.pose_region import pose_label

log = logging.getLogger(__name__)

#: Table I of the paper: mean (std) gripper moves.
PAPER_TABLE1 = {
    "random-drilling": {"random": (17.6, 0.9), "greedy": (7.8, 1.9), "min-regrasp": (5.2, 0.9)},
    "tick-drilling": {"random": (48.7, 10.7), "greedy": (4.3, 2.4), "min-regrasp": (1.3, 1.0)},
    "drilling-cutting": {"random": (5.8, 2.1), "greedy": (3.1, 0.8), "min-regrasp": (2.0, 0.0)},
}
BENCH_CATEGORIES = (
    "random-drilling",
    "tick-drilling",
    "drilling-cutting",
    "circle-cutting",
    "disc-drilling",
)
BENCH_PLANNERS = ("random", "greedy", "min-regrasp")


def _run_task(args: tuple) -> list[dict[str, Any]]:
    category, ci, ti, task_dict, seed, samples, *rest = args
    choose = bool(rest and rest[0])
    from forceplan.planner.sequence import (
        GreedyOptions,
        MinRegraspOptions,
        plan_greedy,
        plan_min_regrasp,
        plan_random,
    )
    from forceplan.planner.sequence.problem import Layer1Problem
    from forceplan.planner.task import task_from_dict

    task = task_from_dict(task_dict, f"{category}[{ti}]")
    out = []
    chosen: dict[str, Any] = {}
    if choose:
        # layer 1 chooses the pose once per task; the three planners then plan there
        from forceplan.planner.sequence.pose_search import choose_pose

        t0 = time.perf_counter()
        try:
            choice = choose_pose(task, np.random.default_rng([seed, ci, ti, 2]))
        except InfeasibleTaskError as e:
            dt = time.perf_counter() - t0
            kind = task.forces[e.force_index].kind if e.force_index is not None else None
            return _unplanned_records(
                category, ti, seed, e.reason, dt, e.force_index, kind, pose_search_s=dt
            )
        task = choice.task
        chosen = {
            "pose": list(task.pose),
            "pose_search_s": choice.seconds,
            "poses_feasible": sum(e.gripper_moves is not None for e in choice.evaluated),
            "poses_searched": sum(e.searched for e in choice.evaluated),
        }
    for planner in BENCH_PLANNERS:
        # min-regrasp and greedy draw the same samples (same stream); random its own
        rng = np.random.default_rng([seed, ci, ti, 0 if planner == "random" else 1])
        rec: dict[str, Any] = {"category": category, "task": ti, "planner": planner, "seed": seed}
        t0 = time.perf_counter()
        try:
            problem = Layer1Problem(task)
            if planner == "random":
                s = plan_random(problem, rng)
            elif planner == "greedy":
                s = plan_greedy(problem, rng, GreedyOptions(samples=samples))
            else:
                s = plan_min_regrasp(problem, rng, MinRegraspOptions(samples=samples))
            rec.update(
                success=True,
                gripper_moves=s.gripper_moves,
                configurations=len(s.configurations),
                stability_checks=s.stability_checks,
                samples=s.samples,
                timing_s={"stable_sequence": s.timing_s["stable_sequence"]},
            )
            if s.samples_per_force is not None:
                rec["samples_per_force"] = s.samples_per_force
            if s.candidates is not None:
                rec["exhaustive"] = s.exhaustive
                rec["candidates"] = s.candidates
            if chosen:
                rec.update(chosen)
                rec["timing_s"]["stable_sequence"] += chosen["pose_search_s"]
        except InfeasibleTaskError as e:
            rec.update(
                success=False,
                gripper_moves=None,
                reason=e.reason,
                failed_force=e.force_index,
                failed_force_kind=task.forces[e.force_index].kind
                if e.force_index is not None
                else None,
                timing_s={"stable_sequence": time.perf_counter() - t0},
            )
        out.append(rec)
    return out


def _failed_records(w: tuple, failure: TaskFailure) -> list[dict[str, Any]]:
    """The records of a task that could not be run (its worker died): one per planner."""
    category, _, ti, _, seed, *_ = w
    return _unplanned_records(category, ti, seed, f"not run: {failure.reason}", 0.0)


def _unplanned_records(
    category: str,
    ti: int,
    seed: int,
    reason: str,
    seconds: float,
    failed_force: int | None = None,
    failed_force_kind: str | None = None,
    **extra: Any,
) -> list[dict[str, Any]]:
    """One failed record per planner for a task none of them planned (``seconds``: the
    layer-1 time spent on it)."""
    return [
        {
            "category": category,
            "task": ti,
            "planner": planner,
            "seed": seed,
            "success": False,
            "gripper_moves": None,
            "reason": reason,
            "failed_force": failed_force,
            "failed_force_kind": failed_force_kind,
            **extra,
            "timing_s": {"stable_sequence": seconds},
        }
        for planner in BENCH_PLANNERS
    ]


def bench_regrasps(
    tasks: int,
    seed: int,
    out_dir: Path,
    jobs: int = 1,
    samples: int | None = None,
    categories: tuple[str, ...] = BENCH_CATEGORIES,
    progress: bool = True,
    density_tasks: bool = True,
    dispatch: DispatchOptions | None = None,
    choose_pose: bool = False,
) -> list[dict[str, Any]]:
    """Table I: the three planners on the same ``tasks`` tasks per category.

    With ``choose_pose`` layer 1 first chooses each task's pose
    (:func:`forceplan.planner.sequence.pose_search.choose_pose`); the records then carry
    ``pose``, ``pose_search_s``, ``poses_feasible`` (min-regrasp found a sequence there) and
    ``poses_searched`` (the rest were ruled out by their bounds), and ``timing_s`` includes
    the search.

    Task i of a category draws from ``default_rng([seed, category, i, k])`` (k = 1 for
    min-regrasp and greedy, which thus share their samples, k = 0 for random), so
    ``jobs`` and the backend change only the wall time, never a result. Records are
    appended to ``out_dir/results.jsonl`` as tasks finish
    (:func:`forceplan.planner.dispatch.run_tasks`; ``dispatch`` chooses the backend and
    resume, and overrides ``jobs`` and ``progress``).
    """
    from forceplan.planner.taskgen import generate_tasks

    # None: min-regrasp and greedy take the whole candidate set where it is at most
    # layer1.max_exhaustive pairs (each record says whether it was); a number samples
    n_samples = samples
    opts = dispatch or DispatchOptions(jobs=jobs, progress=progress)
    work = []
    for ci, cat in enumerate(categories):
        for ti, t in enumerate(generate_tasks(cat, tasks, seed + ci)):
            work.append((cat, ci, ti, t.to_dict(), seed, n_samples, choose_pose))
    meta = {
        "command": "bench regrasps",
        "tasks": tasks,
        "seed": seed,
        "samples": n_samples,
        "categories": list(categories),
        "choose_pose": choose_pose,
    }
    results = run_tasks(
        work,
        _run_task,
        [f"{w[0]}/{w[2]}" for w in work],
        opts,
        results_path=Path(out_dir) / "results.jsonl",
        meta=meta,
        desc="bench regrasps",
    )
    records: list[dict[str, Any]] = []
    for w, res in zip(work, results, strict=True):
        records.extend(_failed_records(w, res) if isinstance(res, TaskFailure) else res)
    density = density_check(records, work, n_samples) if density_tasks and n_samples else []
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "results.json", records)
    text = summary_regrasps(records, tasks, seed, n_samples)
    if density:
        text += density_text(density, n_samples)
    if choose_pose:
        text += chosen_pose_coverage(records, out_dir, seed)
    write_atomic(out_dir / "summary.md", text)
    return records


def chosen_pose_coverage(records: list[dict[str, Any]], out_dir: Path, seed: int) -> str:
    """The coverage picture (:func:`forceplan.planner.sequence.coverage.measure_coverage`,
    box board) of the pose layer 1 chose most often, ``coverage_chosen_pose.png`` in
    ``out_dir``; returns the summary's lines about it."""
    from collections import Counter

    from forceplan.planner.config import load_defaults
    from forceplan.planner.sequence.coverage import measure_coverage
    from forceplan.planner.show import coverage_png
    from forceplan.planner.task import Task

    poses = Counter(
        tuple(r["pose"]) for r in records if r["planner"] == "min-regrasp" and r.get("pose")
    )
    if not poses:
        return ""
    pose, n = poses.most_common(1)[0]
    board = load_defaults().board("box", None)
    cov = measure_coverage(Task(board, pose, ()), np.random.default_rng(seed))
    title = (
        f"box at {pose_label(pose)} (chosen {n}x): drills "
        f"{cov.drill_fraction:.0%}, 60 N cuts {cov.cut_fraction:.0%} covered"
    )
    write_atomic(out_dir / "coverage_chosen_pose.png", coverage_png(cov, board, title))
    lines = ["", "## Chosen poses", ""]
    lines += ["| pose [x y z qx qy qz qw] | position, yaw, tilt | tasks |", "|---|---|---|"]
    lines += [
        f"| {np.round(p, 3).tolist()} | {pose_label(p)} | {k} |" for p, k in poses.most_common()
    ]
    lines += [
        "",
        f"Coverage of the most chosen pose (`coverage_chosen_pose.png`): drill points "
        f"{cov.drill_fraction:.0%}, 60 N cut directions {cov.cut_fraction:.0%}.",
        "",
    ]
    return "\n".join(lines)


def density_check(
    records: list[dict[str, Any]],
    work: list[tuple],
    samples: int,
    n_tasks: int = 10,
    factors: tuple[int, ...] = (1, 2, 4),
) -> list[dict[str, Any]]:
    """Where min-regrasp's mean is above the paper's: is it the sampling density?

    Re-plans the first ``n_tasks`` successful tasks of such a category with
    ``factors`` times the samples (same seeds) and returns the mean moves per factor.
    """
    from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp
    from forceplan.planner.sequence.problem import Layer1Problem
    from forceplan.planner.task import task_from_dict

    out = []
    for cat, paper in PAPER_TABLE1.items():
        mr = [
            r
            for r in records
            if r["category"] == cat and r["planner"] == "min-regrasp" and r["success"]
        ]
        if not mr or np.mean([r["gripper_moves"] for r in mr]) <= paper["min-regrasp"][0]:
            continue
        ids = {r["task"] for r in mr[:n_tasks]}
        jobs = [w for w in work if w[0] == cat and w[2] in ids]
        row: dict[str, Any] = {
            "category": cat,
            "tasks": len(jobs),
            "paper": paper["min-regrasp"][0],
        }
        for f in factors:
            moves = []
            for c, ci, ti, td, seed, *_ in jobs:
                problem = Layer1Problem(task_from_dict(td, f"{c}[{ti}]"))
                rng = np.random.default_rng([seed, ci, ti, 1])
                moves.append(
                    plan_min_regrasp(
                        problem, rng, MinRegraspOptions(samples=samples * f)
                    ).gripper_moves
                )
            row[f"x{f}"] = float(np.mean(moves))
        out.append(row)
    return out


def density_text(rows: list[dict[str, Any]], samples: int) -> str:
    lines = [
        "",
        "## Why min-regrasp is above the paper: sampling density (measured)",
        "",
        f"The first tasks of each such category re-planned with more samples (base {samples}):",
        "",
        "| category | tasks | "
        + " | ".join(k for k in rows[0] if k.startswith("x"))
        + " | paper |",
        "|---" * (3 + sum(k.startswith("x") for k in rows[0])) + "|",
    ]
    for r in rows:
        xs = [f"{r[k]:.2f}" for k in r if k.startswith("x")]
        lines.append(f"| {r['category']} | {r['tasks']} | " + " | ".join(xs) + f" | {r['paper']} |")
    lines += [
        "",
        "If the means barely move with 2-4x the samples, the sampled optimum is saturated: the "
        "limit is the grasp candidates (spacing, yaws) and the box model's physics at this pose, "
        "not the sampling.",
        "",
    ]
    return "\n".join(lines)


def _ms(vals: list[float]) -> str:
    if not vals:
        return "–"
    return f"{np.mean(vals):.1f} ({np.std(vals):.1f})"


def _planner_table(records: list[dict[str, Any]], cats: list[str], cell) -> list[str]:
    """Markdown rows: one per planner, one column per category, ``cell(records, category, planner)``."""
    lines = ["| planner | " + " | ".join(cats) + " |", "|---" * (len(cats) + 1) + "|"]
    for planner in BENCH_PLANNERS:
        row = [planner]
        for c in cats:
            rs = [r for r in records if r["category"] == c and r["planner"] == planner]
            row.append(cell(rs, c, planner))
        lines.append("| " + " | ".join(row) + " |")
    return lines


def summary_regrasps(
    records: list[dict[str, Any]], tasks: int, seed: int, samples: int | None
) -> str:
    """The Table I markdown summary (``samples`` None: the candidate sets were taken whole
    where small enough, see each record's ``exhaustive``)."""
    cats = list(dict.fromkeys(r["category"] for r in records))
    mr = [r for r in records if r["planner"] == "min-regrasp" and "exhaustive" in r]
    n_exh = sum(bool(r["exhaustive"]) for r in mr)
    if samples:
        pool = f"{samples} sampled configurations per task"
    else:
        pool = (
            f"every reachable, collision-free grasp pair at the pose ({n_exh} of {len(mr)} "
            "planned min-regrasp tasks exhaustive, the rest sampled)"
        )
    lines = [
        "# Table I: number of gripper moves (regrasps), mean (std)",
        "",
        f"{tasks} tasks per category, seed {seed}, {pool} "
        "(min-regrasp and greedy share the candidates; random draws its own). "
        "Paper's figures in brackets.",
        "",
    ]

    def moves(rs: list[dict[str, Any]], c: str, planner: str) -> str:
        cell = _ms([r["gripper_moves"] for r in rs if r["success"]])
        if c in PAPER_TABLE1:
            m, sd = PAPER_TABLE1[c][planner]
            cell += f" [{m} ({sd})]"
        return cell

    lines += _planner_table(records, cats, moves)
    lines += [
        "",
        "## Success (a task fails when some force is resisted by no candidate configuration)",
        "",
    ]
    lines += _planner_table(
        records, cats, lambda rs, c, p: f"{sum(r['success'] for r in rs)}/{len(rs)}"
    )
    spf = [r["samples_per_force"] for r in records if r.get("samples_per_force") is not None]
    lines += [
        "",
        f"Random planner: {np.mean(spf):.1f} samples per force that needed sampling "
        f"(std {np.std(spf):.1f}; paper: 35.8)."
        if spf
        else "",
    ]
    ps = [r for r in records if r["planner"] == "min-regrasp" and "pose_search_s" in r]
    if ps:
        secs = [r["pose_search_s"] for r in ps]
        lines += [
            "",
            f"Layer 1 chose each task's pose in the region (`--choose-pose`): pose search "
            f"median {np.median(secs):.2f} s, max {np.max(secs):.2f} s per task; "
            f"{sum(r['success'] for r in ps)}/{len(ps)} tasks have a pose resisting every force.",
        ]
    t = [
        r["timing_s"]["stable_sequence"]
        for r in records
        if r["planner"] == "min-regrasp" and r["success"]
    ]
    if t:
        lines.append(
            f"min-regrasp layer-1 time per task: median {np.median(t):.2f} s, mean {np.mean(t):.2f} s."
        )
    fails = [r for r in records if not r["success"]]
    if fails:
        kinds: dict[str, int] = {}
        for r in fails:
            kinds[str(r.get("failed_force_kind"))] = (
                kinds.get(str(r.get("failed_force_kind")), 0) + 1
            )
        lines += [
            "",
            "Failures by the kind of the first unresisted force: "
            + ", ".join(f"{k}: {v}" for k, v in sorted(kinds.items()))
            + ".",
        ]
    lines += [
        "",
        "Gripper moves count, per arm, each change of grasp or of arm posture between consecutive "
        "configurations; the first grasp is not a regrasp.",
        "",
    ]
    return "\n".join(lines)


def bench_stability(pairs: int, seed: int, out_dir: Path | None = None) -> dict[str, Any]:
    """Throughput of the batched exact check against the plain linprog formulation.

    Draws configurations from one random-drilling-sized workload (sampled grasp
    pairs at the default pose, forces of generated tasks), checks ``pairs``
    (configuration, force) pairs with both, and compares verdicts one by one.
    The fast figure includes building the table (factorisations cold).
    """
    from forceplan.planner.sequence.problem import Layer1Problem, clear_caches
    from forceplan.planner.stability.lp import is_stable_linprog
    from forceplan.planner.taskgen import generate_task

    rng = np.random.default_rng(seed)
    forces = []
    task = None
    for cat in ("random-drilling", "tick-drilling", "drilling-cutting"):
        t = generate_task(cat, rng)
        task = task if task is not None else t
        forces.extend(t.forces)
    from dataclasses import replace

    task = replace(task, forces=tuple(forces))
    problem = Layer1Problem(task)
    m = len(forces)
    n_conf = max(1, int(np.ceil(pairs / m)))
    confs = problem.sample_pairs(n_conf, rng)
    clear_caches()
    problem = Layer1Problem(task)  # IK is cached again; factorisations are cold
    t0 = time.perf_counter()
    S = problem.table(confs).check(problem.wrenches)
    fast = time.perf_counter() - t0
    idx = [(c, j) for c in range(len(confs)) for j in range(m)][:pairs]
    t0 = time.perf_counter()
    naive = [
        is_stable_linprog(problem.grips(*confs[c]), problem.wrenches[j], problem.box)
        for c, j in idx
    ]
    naive_s = time.perf_counter() - t0
    fast_s = fast * len(idx) / S.size
    same = all(bool(S[c, j]) == v for (c, j), v in zip(idx, naive, strict=True))
    res = {
        "pairs": len(idx),
        "configurations": len(confs),
        "forces": m,
        "naive_s": naive_s,
        "fast_s": fast_s,
        "ratio": naive_s / fast_s,
        "verdicts_identical": bool(same),
        "stable_fraction": float(np.mean(naive)),
    }
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        write_json(out_dir / "results.json", res)
    return res


def bench_growth(
    seed: int, base_samples: int = 375, base_forces: int = 10, steps: int = 3
) -> list[dict[str, Any]]:
    """Layer-1 time of min-regrasp as samples and forces double.

    IK is warm throughout; for each (samples, forces) the first run also fills the
    per-pair caches (collision, factorisations) and is reported as ``cold_seconds``;
    ``seconds`` is the best of two further runs on the same samples.
    """
    from dataclasses import replace

    from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp
    from forceplan.planner.sequence.problem import Layer1Problem
    from forceplan.planner.taskgen import generate_task

    rng = np.random.default_rng(seed)
    forces = []
    while len(forces) < base_forces * 2 ** (steps - 1):
        forces.extend(generate_task("tick-drilling", rng).forces)
    base = generate_task("tick-drilling", rng)
    Layer1Problem(base)  # warm the IK cache
    out = []
    for s in range(steps):
        for f in range(steps):
            n, m = base_samples * 2**s, base_forces * 2**f
            task = replace(base, forces=tuple(forces[:m]))
            problem = Layer1Problem(task)
            times = []
            for _ in range(3):  # the first run fills the per-pair caches (IK is already warm)
                seq = plan_min_regrasp(
                    problem, np.random.default_rng([seed, s, f]), MinRegraspOptions(samples=n)
                )
                times.append(seq.timing_s["stable_sequence"])
            warm = min(times[1:])
            out.append(
                {
                    "samples": n,
                    "forces": m,
                    "cold_seconds": times[0],
                    "seconds": warm,
                    "per_check_us": 1e6 * warm / (n * m),
                }
            )
    return out


def load_records(path: Path) -> list[dict[str, Any]]:
    return json.loads(path.read_text())
