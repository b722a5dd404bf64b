"""``forceplan bench proposer``: learned vs uniform sampling for min-regrasp, one task."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.taskgen import generate_tasks
from forceplan.training.bench import CAP, bench_proposer

SEED = 1_000_000
KEYS = {
    "category",
    "task",
    "seed",
    "forces",
    "sampler",
    "planner",
    "success",
    "gripper_moves",
    "stability_checks",
    "samples",
    "proposals_to_first_stable",
    "unresistable_forces",
}


def test_bench_proposer_one_task(smoke_proposer: Path, tmp_path: Path):
    text = bench_proposer(
        smoke_proposer,
        1,
        SEED,
        tmp_path,
        samples=400,
        learned_samples=80,
        categories=["random-drilling"],
    )
    assert (tmp_path / "summary.md").read_text() == text
    records = json.loads((tmp_path / "results.json").read_text())
    assert [r["sampler"] for r in records] == ["uniform", "learned"]
    for r, n in zip(records, (400, 80), strict=True):
        assert (
            set(r) == KEYS and r["planner"] == "min-regrasp" and r["category"] == "random-drilling"
        )
        assert r["success"] and r["samples"] == n
        # min-regrasp checks every sample against every force
        assert r["stability_checks"] == n * r["forces"]
        assert 1 <= r["proposals_to_first_stable"] <= CAP + 1
    # the uniform run is plan_min_regrasp with the documented seed
    task = generate_tasks("random-drilling", 1, SEED)[0]
    want = plan_min_regrasp(
        Layer1Problem(task),
        np.random.default_rng([SEED, 0]),
        MinRegraspOptions(samples=400, mix=0.2),
    )
    assert records[0]["task"] == task.name and records[0]["gripper_moves"] == want.gripper_moves
    # the summary: a row per sampler, and the checks ratio of the two
    u, lr = records
    assert f"| random-drilling | uniform | 1/1 | {u['gripper_moves']:.2f} ± 0.00 |" in text
    assert f"| random-drilling | learned | 1/1 | {lr['gripper_moves']:.2f} ± 0.00 |" in text
    assert (
        f"Checks ratio uniform / learned: {u['stability_checks'] / lr['stability_checks']:.1f}x"
        in text
    )


def test_bench_proposer_records_failures(smoke_proposer: Path, tmp_path: Path):
    # two samples cannot resist ten random drills: both fail, with the planner's reason
    text = bench_proposer(
        smoke_proposer,
        1,
        SEED,
        tmp_path,
        samples=2,
        learned_samples=1,
        categories=["random-drilling"],
    )
    records = json.loads((tmp_path / "results.json").read_text())
    for r in records:
        assert set(r) == KEYS | {"error"} and not r["success"]
        assert r["gripper_moves"] is None and r["stability_checks"] is None
        assert "resisted by none" in r["error"]
    assert "| random-drilling | uniform | 0/1 | - | - |" in text
    assert "Checks ratio" not in text


def test_summary_compares_moves_on_the_tasks_both_samplers_planned():
    from forceplan.training.bench import summarize

    def rec(task, sampler, moves):
        return {
            "category": "drilling-cutting",
            "task": task,
            "sampler": sampler,
            "success": moves is not None,
            "gripper_moves": moves,
            "stability_checks": 100 if sampler == "uniform" else 20,
            "proposals_to_first_stable": 1.0,
        }

    # a: both 2 moves; b: uniform 3, learned 2; c: learned only (4 moves)
    records = [
        rec("a", "uniform", 2),
        rec("a", "learned", 2),
        rec("b", "uniform", 3),
        rec("b", "learned", 2),
        rec("c", "uniform", None),
        rec("c", "learned", 4),
    ]
    text = summarize(records, 3, 0)
    # over its planned tasks the learned mean (8/3) looks worse than uniform's (2.5) ...
    assert "| drilling-cutting | learned | 3/3 | 2.67 ± 0.94 |" in text
    # ... on the two tasks both planned it is better: 2.00 against 2.50, one task fewer moves
    assert "| drilling-cutting | 2 | 2.50 ± 0.50 | 2.00 ± 0.00 | 1 / 0 | 0 / 1 |" in text


def test_first_stable_counts_only_forces_some_pair_resists():
    from forceplan.training.bench import _first_stable, _mean_defined

    task = generate_tasks("random-drilling", 1, SEED)[0]
    problem = Layer1Problem(task)
    allp = np.argwhere(problem.reach.compatible)
    w = problem.wrenches[0]
    stable = allp[:4096][problem.table(allp[:4096]).check(w[None])[:, 0]]
    assert len(stable)  # a drill on the light board: many pairs resist it
    assert _first_stable(problem, stable[:3], w) == 1
    # resistible, but not by the proposals: the cap
    assert _first_stable(problem, np.zeros((0, 2), dtype=int), w) == CAP + 1
    # 5 kN down at the centre: no grip box holds that, no pair resists it, no count
    huge = w + np.array([0.0, 0.0, -5000.0, 0.0, 0.0, 0.0])
    assert _first_stable(problem, allp[:CAP], huge) is None
    assert _mean_defined([1, None, 3]) == 2.0 and _mean_defined([None, None]) is None
