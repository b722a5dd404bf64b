"""`forceplan export`: JointTrajectory-shaped JSON and MCAP, read back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from forceplan.cli import main
from forceplan.planner.plan import load_plan
from forceplan.planner.regrasp.export import JOINTS, duration_msg, joint_trajectory_json, read_mcap


def _ns(d) -> int:
    return d["sec"] * 1_000_000_000 + d["nanosec"]


def test_duration_msg_splits_seconds_and_nanoseconds():
    assert duration_msg(0.0) == {"sec": 0, "nanosec": 0}
    assert duration_msg(2.5) == {"sec": 2, "nanosec": 500_000_000}
    assert duration_msg(1.999_999_999_6) == {"sec": 2, "nanosec": 0}


def test_joint_trajectory_json_matches_the_plan(timed_golden_plan: Path, tmp_path: Path):
    out = tmp_path / "traj.json"
    assert main(["export", str(timed_golden_plan), "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    plan = load_plan(timed_golden_plan)
    (traj,) = plan.trajectories
    (m,) = d["trajectories"]
    jt = m["joint_trajectory"]
    assert jt["joint_names"] == list(JOINTS)
    ts = [_ns(p["time_from_start"]) for p in jt["points"]]
    assert ts[0] == 0 and all(b > a for a, b in zip(ts, ts[1:], strict=False))
    assert ts[-1] == pytest.approx(traj.duration_s * 1e9, abs=1)
    first = traj.segments[0].waypoints[0].joint_positions
    assert jt["points"][0]["positions"] == pytest.approx([first[n] for n in JOINTS])
    assert jt["points"][0]["velocities"] == [0.0] * 14  # at rest at the start
    # the left gripper opens after the two-handed segment and closes after the right's
    ev = [(e["gripper"], e["action"]) for e in m["gripper_events"]]
    assert ev == [("left", "open"), ("left", "close")]
    t_open = traj.segments[0].waypoints[-1].t
    assert _ns(m["gripper_events"][0]["time_from_start"]) == pytest.approx(t_open * 1e9, abs=1)


def test_mcap_loads_back_with_the_reader(timed_golden_plan: Path, tmp_path: Path):
    out = tmp_path / "traj.mcap"
    assert main(["export", str(timed_golden_plan), "--format", "mcap", "--out", str(out)]) == 0
    msgs = read_mcap(out)
    topics = [t for t, _, _ in msgs]
    assert topics == ["/forceplan/joint_trajectory", "/forceplan/gripper", "/forceplan/gripper"]
    ref = json.loads(joint_trajectory_json(load_plan(timed_golden_plan)))
    ref = ref["trajectories"][0]["joint_trajectory"]
    jt = msgs[0][2]
    assert list(jt.joint_names) == list(JOINTS)
    assert len(jt.points) == len(ref["points"])
    for p, r in zip(jt.points, ref["points"], strict=True):
        assert np.allclose(p.positions, r["positions"]) and np.allclose(
            p.velocities, r["velocities"]
        )
        assert (p.time_from_start.sec, p.time_from_start.nanosec) == (
            r["time_from_start"]["sec"],
            r["time_from_start"]["nanosec"],
        )
    assert [m.data for _, _, m in msgs[1:]] == ["left open", "left close"]


def test_an_untimed_plan_is_refused_naming_the_field(
    timed_golden_plan: Path, tmp_path: Path, capsys
):
    d = json.loads(timed_golden_plan.read_text())
    for s in d["trajectories"][0]["segments"]:
        for w in s["waypoints"]:
            w.pop("t")
    d["trajectories"][0].pop("duration_s")
    bad = tmp_path / "untimed.json"
    bad.write_text(json.dumps(d))
    out = tmp_path / "x.json"
    assert main(["export", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "untimed.json" in err and "trajectories[0].segments[0]" in err and "not timed" in err
    assert not out.exists()
