"""The command line: clear errors, no partial files, --jobs does not change results."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from forceplan.cli import main


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "forceplan", *args], capture_output=True, text=True
    )


def test_bad_task_file_one_clear_message_nothing_written(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "pose: [0.6, 0, 0.1, 0, 0, 0, 1]\nforces:\n  - {kind: drill, point: [9, 0, 0], force: [0, 0, -12]}\n"
    )
    out = tmp_path / "plan.json"
    r = run("plan", str(bad), "--no-motion", "--out", str(out))
    assert r.returncode != 0
    assert "Traceback" not in r.stderr
    assert "forces[0].point" in r.stderr and str(bad) in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_tasks_plan_verify_show(tmp_path):
    assert (
        main(
            [
                "tasks",
                "random-drilling",
                "--count",
                "2",
                "--seed",
                "4",
                "--out",
                str(tmp_path / "t"),
            ]
        )
        == 0
    )
    task = sorted((tmp_path / "t").iterdir())[0]
    plan = tmp_path / "p.json"
    assert main(["plan", str(task), "--no-motion", "--samples", "400", "--out", str(plan)]) == 0
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert main(["verify", str(plan)]) == 0
    d = json.loads(plan.read_text())
    d["configurations"][0]["joint_positions"]["right_s0"] = 5.0
    plan.write_text(json.dumps(d))
    assert main(["verify", str(plan)]) == 1
    assert main(["show", str(plan), "--out", str(tmp_path / "s.png")]) == 0


def test_motion_plan_becomes_a_plan_unchanged():
    # the motion planner hands over its Plan; the CLI checks it and writes it unchanged
    from pathlib import Path

    from forceplan.cli import _motion_plan_as_plan
    from forceplan.planner.plan_types import Plan

    text = (Path(__file__).parent / "fixtures" / "light_drills_with_start.plan.json").read_text()

    class Planned:
        def to_plan(self) -> Plan:
            return Plan.from_dict(json.loads(text))

    plan = _motion_plan_as_plan(Planned())  # type: ignore[arg-type]
    assert plan.has_motion and len(plan.trajectories) == 5
    assert json.dumps(plan.to_dict(), separators=(",", ":")) == text.strip()


def test_bench_regrasps_jobs_do_not_change_results(tmp_path):
    args = [
        "bench",
        "regrasps",
        "--tasks",
        "2",
        "--seed",
        "1",
        "--samples",
        "300",
        "--categories",
        "random-drilling,drilling-cutting",
    ]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--jobs", "2", "--out", str(tmp_path / "b")]) == 0
    a = json.loads((tmp_path / "a" / "results.json").read_text())
    b = json.loads((tmp_path / "b" / "results.json").read_text())
    strip = lambda rs: [{k: v for k, v in r.items() if k != "timing_s"} for r in rs]  # noqa: E731
    assert strip(a) == strip(b) and len(a) == 12
    for r in a:
        assert {
            "category",
            "task",
            "planner",
            "seed",
            "gripper_moves",
            "success",
            "timing_s",
        } <= set(r)
    assert "Table I" in (tmp_path / "a" / "summary.md").read_text()


def test_plan_with_motion_is_the_same_in_two_processes(tmp_path):
    # two drills on the light board: regrasps in the air; OMPL and the regrasp budgets
    # count state checks, not seconds, so the plan is a function of the task and seed
    task = tmp_path / "task.yaml"
    task.write_text(
        "object: {mass: 0.1}\nforces:\n"
        "  - {kind: drill, point: [0.2, 0.1, 0.01], force: [0, 0, -14]}\n"
        "  - {kind: drill, point: [-0.2, -0.1, 0.01], force: [0, 0, -14]}\n"
    )
    # each process on its own cold disk cache: the second must not read the first's IK
    # and tables (that would compare a cache write with its read, not two computations)
    plans = []
    for k in range(2):
        out = tmp_path / f"plan{k}.json"
        cache = tmp_path / f"cache{k}"
        env = {**os.environ, "FORCEPLAN_CACHE": str(cache)}
        env.pop("FORCEPLAN_NO_DISK_CACHE", None)
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "forceplan",
                "plan",
                str(task),
                "--seed",
                "3",
                "--out",
                str(out),
            ],
            capture_output=True,
            text=True,
            env=env,
        )
        assert r.returncode == 0, r.stderr
        assert any((cache / "ik").iterdir())  # it wrote its own cache
        p = json.loads(out.read_text())
        p.pop("timing_s")
        plans.append(p)
    assert plans[0] == plans[1]
    assert plans[0]["trajectories"]  # it did plan motions
    r = run("verify", str(tmp_path / "plan0.json"))
    assert r.returncode == 0, r.stdout + r.stderr


def test_bench_timing_bad_objects_clear_message_nothing_written(tmp_path):
    out = tmp_path / "bench"
    r = run("bench", "timing", "--tasks", "1", "--objects", "lead", "--out", str(out))
    assert r.returncode != 0
    assert "Traceback" not in r.stderr and "--objects" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("mass", ["-1", "nan", "heavy", "1e6"])
def test_bench_timing_bad_mass_one_message_exit_2_nothing_written(tmp_path, mass):
    out = tmp_path / "bench"
    r = run("bench", "timing", "--tasks", "1", "--mass", mass, "--out", str(out))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "--mass" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if "error" in ln]) == 1
    assert not out.exists()


def test_bad_pose_region_one_clear_message_nothing_written(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "pose: auto\npose_region: {yaw_deg: [30, -30]}\n"
        "forces:\n  - {kind: drill, point: [0, 0, 0.01], force: [0, 0, -12]}\n"
    )
    out = tmp_path / "plan.json"
    r = run("plan", str(bad), "--no-motion", "--out", str(out))
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "pose_region.yaw_deg" in r.stderr and str(bad) in r.stderr
    bad.write_text(
        "pose: somewhere\nforces:\n  - {kind: drill, point: [0, 0, 0.01], force: [0, 0, -12]}\n"
    )
    r = run("plan", str(bad), "--choose-pose", "--no-motion", "--out", str(out))
    assert r.returncode != 0 and "Traceback" not in r.stderr and "'pose'" in r.stderr
    assert not out.exists()
