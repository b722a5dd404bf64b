"""``bench timing``: the board's mass from ``--mass``, layer 1's minimum in every record."""

from __future__ import annotations

import argparse
import json

import pytest

from forceplan.planner.config import load_defaults
from forceplan.planner.errors import ForceplanError, RegraspFailedError
from forceplan.planner.regrasp import bench
from forceplan.planner.regrasp.cli import add_bench_timing
from forceplan.planner.taskgen import generate_tasks


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    add_bench_timing(p.add_subparsers(dest="bench"))
    return p


def test_mass_flag_parses_a_positive_finite_number() -> None:
    p = _parser()
    assert p.parse_args(["timing", "--out", "x"]).mass is None
    assert p.parse_args(["timing", "--mass", "1.0", "--out", "x"]).mass == 1.0
    for bad in ("0", "-1", "nan", "inf", "one"):
        with pytest.raises(SystemExit) as e:
            p.parse_args(["timing", "--mass", bad, "--out", "x"])
        assert e.value.code == 2


def test_mass_applies_to_the_chosen_objects_same_tasks(tmp_path, monkeypatch) -> None:
    seen: list[tuple] = []

    def fake_run(work, jobs=1, dispatch=None, results_path=None, meta=None):
        seen.extend(work)
        return [{**bench._blank_record(w[0], w[2], w[3], w[4]), "total_s": 0.0} for w in work]

    monkeypatch.setattr(bench, "run_tasks", fake_run)
    recs = bench.bench_timing(
        2, 5, tmp_path, categories=("tick-drilling",), objects=("heavy",), mass_kg=1.0
    )
    assert [w[2].board.mass for w in seen] == [1.0, 1.0]
    assert [r["mass_kg"] for r in recs] == [1.0, 1.0] and {r["object"] for r in recs} == {"heavy"}
    # the same tasks as at the configs' mass, only heavier
    base = generate_tasks("tick-drilling", 2, 5, mass="heavy")
    assert [w[2].forces for w in seen] == [t.forces for t in base]
    assert base[0].board.mass != 1.0
    assert "heavy (1 kg)" in (tmp_path / "summary.md").read_text()
    assert json.loads((tmp_path / "results.json").read_text())[0]["mass_kg"] == 1.0
    with pytest.raises(ForceplanError, match="mass_kg"):
        bench.bench_timing(1, 0, tmp_path, mass_kg=float("nan"))


class _FailingPlanner:
    """Stands in for the outer loop: layer 1 ran (its minimum known), the regrasps failed."""

    def __init__(self, *args, **kwargs) -> None:
        pass

    def plan(self):
        self.layer1_gripper_moves = 4
        raise RegraspFailedError("no sequence connected", -1, -1)


def test_a_failed_task_still_records_layer1s_minimum(monkeypatch) -> None:
    monkeypatch.setattr(bench, "MotionSequencePlanner", _FailingPlanner)
    task = generate_tasks("tick-drilling", 1, 0, mass="light")[0]
    rec = bench._one("tick-drilling", 0, task, "light", 0, 10.0)
    assert rec["success"] is False and rec["gripper_moves"] is None
    assert rec["layer1_gripper_moves"] == 4
    assert rec["error"].startswith("RegraspFailedError")


def test_summary_puts_the_moves_beside_layer1s_minimum() -> None:
    task = generate_tasks("tick-drilling", 1, 0, mass="light")[0]
    recs = []
    for moves, l1 in ((6, 4), (4, 4)):
        r = bench._blank_record("tick-drilling", task, "light", 0)
        r.update(success=True, gripper_moves=moves, layer1_gripper_moves=l1, total_s=1.0)
        recs.append(r)
    text = bench.summary(recs)
    row = next(line for line in text.splitlines() if line.startswith("| tick-drilling | light"))
    assert "| 5.00 | 4.00 | 1.25 |" in text.split("## Gripper moves")[1]
    assert f"light ({load_defaults().masses['light']:g} kg)" in row


def test_summary_gives_each_boards_time_medians() -> None:
    """Medians and the slow count over every category of one board, by hand: planning
    times 1, 3, 100 (a failed task counts with its total) -> median 3; totals 2, 4, 100."""
    recs = []
    for cat, plan_s, total in (("tick-drilling", 1.0, 2.0), ("random-drilling", 3.0, 4.0)):
        task = generate_tasks(cat, 1, 0, mass="heavy")[0]
        r = bench._blank_record(cat, task, "heavy", 0)
        r.update(success=True, gripper_moves=1, layer1_gripper_moves=1, plan_s=plan_s)
        r["total_s"] = total
        recs.append(r)
    task = generate_tasks("drilling-cutting", 1, 0, mass="heavy")[0]
    r = bench._blank_record("drilling-cutting", task, "heavy", 0)
    r["total_s"] = 100.0  # failed: no plan_s
    recs.append(r)
    lines = bench.board_times(recs)
    row = next(line for line in lines if line.startswith("| heavy"))
    assert row.endswith("| 3 | 3.0 | 4.0 | 100.0 | 1 |")
    assert "## Time per task, all categories" in bench.summary(recs)
