"""``forceplan bench``: Table I on one task per category, and the stability throughput check."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from forceplan.planner.bench import (
    BENCH_PLANNERS,
    PAPER_TABLE1,
    bench_regrasps,
    bench_stability,
    load_records,
)

SAMPLES = 300


@pytest.fixture(scope="module")
def table1(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("bench")
    cats = ("random-drilling", "drilling-cutting")
    records = bench_regrasps(1, 1, out, samples=SAMPLES, categories=cats, progress=False)
    return out, cats, records


def test_bench_regrasps_records(table1):
    out, cats, records = table1
    assert load_records(out / "results.json") == json.loads(json.dumps(records))
    assert [(r["category"], r["planner"]) for r in records] == [
        (c, p) for c in cats for p in BENCH_PLANNERS
    ]
    for r in records:
        assert {
            "category",
            "task",
            "planner",
            "seed",
            "success",
            "gripper_moves",
            "timing_s",
        } <= set(r)
        assert r["task"] == 0 and r["seed"] == 1
        if r["success"]:
            assert r["gripper_moves"] >= 0 and r["configurations"] >= 1
            assert r["timing_s"]["stable_sequence"] > 0
        else:
            assert r["gripper_moves"] is None and r["reason"]
    for c in cats:
        rr = {r["planner"]: r for r in records if r["category"] == c}
        # min-regrasp and greedy share their samples: both fail or both succeed, and the
        # optimum over the samples moves no more than greedy's myopic choice
        assert rr["greedy"]["success"] == rr["min-regrasp"]["success"], c
        if rr["min-regrasp"]["success"]:
            assert rr["min-regrasp"]["gripper_moves"] <= rr["greedy"]["gripper_moves"], c
            assert rr["min-regrasp"]["samples"] == rr["greedy"]["samples"] == SAMPLES
            forces = rr["min-regrasp"]["stability_checks"] // SAMPLES
            assert rr["greedy"]["stability_checks"] == SAMPLES * forces
        if rr["random"]["success"]:
            assert rr["random"]["samples_per_force"] > 0


def test_bench_regrasps_summary(table1):
    out, cats, records = table1
    text = (out / "summary.md").read_text()
    assert text.startswith("# Table I: number of gripper moves (regrasps), mean (std)")
    assert f"1 tasks per category, seed 1, {SAMPLES} sampled configurations per task" in text
    assert "| planner | " + " | ".join(cats) + " |" in text
    for p in BENCH_PLANNERS:
        row = next(line for line in text.splitlines() if line.startswith(f"| {p} | "))
        for c in cats:
            m, sd = PAPER_TABLE1[c][p]
            assert f"[{m} ({sd})]" in row  # the paper's figure next to ours
        ok = [
            f"{int(r['success'])}/1"
            for c in cats
            for r in records
            if (r["category"], r["planner"]) == (c, p)
        ]
        assert f"| {p} | " + " | ".join(ok) + " |" in text
    mr = {r["category"]: r for r in records if r["planner"] == "min-regrasp"}
    # where min-regrasp is above the paper the density check re-plans it with 1, 2, 4x the
    # samples; the samples are nested (one permutation), so more never moves more, and 1x is
    # the benchmark's own figure
    above = [
        c
        for c in cats
        if mr[c]["success"] and mr[c]["gripper_moves"] > PAPER_TABLE1[c]["min-regrasp"][0]
    ]
    if above:
        assert "## Why min-regrasp is above the paper: sampling density (measured)" in text
        for c in above:
            row = next(line for line in text.splitlines() if line.startswith(f"| {c} | 1 |"))
            x1, x2, x4 = (float(v) for v in row.split("|")[3:6])
            assert x1 == mr[c]["gripper_moves"] and x4 <= x2 <= x1
    else:
        assert "sampling density" not in text


def test_bench_stability_verdicts_identical(tmp_path: Path):
    res = bench_stability(120, 0, tmp_path)
    assert res["verdicts_identical"] and res["pairs"] == 120
    assert 0 < res["stable_fraction"] < 1  # both verdicts were compared
    assert json.loads((tmp_path / "results.json").read_text()) == res
