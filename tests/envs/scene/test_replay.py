"""Timed regrasps replayed in MuJoCo: slip in each grip against the 1 cm / 5 degree rule."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from forceplan.envs.scene.replay import replay_trajectory
from forceplan.planner.plan import load_plan


def _short(plan_path: Path):
    """The golden plan's last 12 two-handed waypoints before the left gripper lets go (times
    from the first of them), then the right holds the board still for a moment (a
    single-waypoint segment)."""
    plan = load_plan(plan_path)
    traj = plan.trajectories[0]
    s0, s1 = traj.segments[0], traj.segments[1]
    t0 = s0.waypoints[-12].t
    ws = tuple(replace(w, t=w.t - t0) for w in s0.waypoints[-12:])
    last = ws[-1]
    held = replace(s1, waypoints=(replace(last, t=last.t + 1.0),))
    return plan.task_model().board, replace(
        traj, segments=(replace(s0, waypoints=ws), held), duration_s=last.t + 1.0
    )


def test_planned_speed_is_within_the_rule_and_far_faster_is_not(timed_golden_plan: Path):
    board, traj = _short(timed_golden_plan)
    r = replay_trajectory(board, traj, 1.0)
    assert r.within_rule, r
    assert set(r.slip_m) == {"left", "right"}
    assert r.slip_m["left"] < 0.002 and r.slip_deg["right"] < 1.0
    assert r.tracking_rad < 0.01
    fast = replay_trajectory(board, traj, 25.0)  # accelerations x625
    assert not fast.within_rule, fast


def test_simulate_trajectories_cli_writes_the_report(timed_golden_plan: Path, tmp_path: Path):
    from forceplan.cli import main

    board, traj = _short(timed_golden_plan)
    d = json.loads(timed_golden_plan.read_text())
    d["trajectories"] = [traj.to_dict()]
    p = tmp_path / "short.json"
    p.write_text(json.dumps(d))
    out = tmp_path / "report.json"
    rc = main(["simulate", str(p), "--trajectories", "--horizon", "0.3", "--out", str(out)])
    rep = json.loads(out.read_text())
    (rr,) = rep["regrasps"]
    assert rr["within_rule"] and rr["speed"] == 1.0
    assert rc == (0 if rep["stable"] else 1)


def test_untimed_plan_is_refused(timed_golden_plan: Path, tmp_path: Path, capsys):
    from forceplan.cli import main

    d = json.loads(timed_golden_plan.read_text())
    for s in d["trajectories"][0]["segments"]:
        for w in s["waypoints"]:
            w.pop("t")
    p = tmp_path / "untimed.json"
    p.write_text(json.dumps(d))
    out = tmp_path / "r.json"
    assert main(["simulate", str(p), "--trajectories", "--out", str(out)]) == 2
    assert "not timed" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("speed", [0.0, -1.0])
def test_speed_must_be_positive(timed_golden_plan: Path, speed: float):
    board, traj = _short(timed_golden_plan)
    with pytest.raises(ValueError, match="speed"):
        replay_trajectory(board, traj, speed)
