"""Time parameterisation (TOPP-RA) and the timing verifier: cases known by hand."""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from forceplan.planner.plan_types import Grasp, Segment, Trajectory, Waypoint
from forceplan.planner.regrasp.timing import (
    JOINTS,
    TimingOptions,
    joint_limits,
    time_segment,
    time_trajectory,
)
from forceplan.planner.regrasp.timing_verify import verify_timing
from forceplan.planner.task import task_from_dict

GOLDEN = Path(__file__).parents[2] / "fixtures" / "golden" / "motion-heavy-drilling-cutting.json"
POSE = (0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0)


def _line(length: float, n: int = 21, joint: int = 0) -> np.ndarray:
    q = np.zeros((n, 14))
    q[:, joint] = np.linspace(0.0, length, n)
    return q


@pytest.mark.parametrize("length", [2.0, 0.3])
def test_straight_single_joint_path_is_the_trapezoid(length: float):
    """v = 1 rad/s, a = 2 rad/s²: full speed after 0.5 rad (0.25 rad accelerating); a
    longer path cruises (T = v/a + L/v), a shorter one is a triangle (T = 2 sqrt(L/a))."""
    v, a = np.full(14, 1.0), np.full(14, 2.0)
    st = time_segment(_line(length), v, a, TimingOptions.defaults())
    want = 0.5 + length / 1.0 if length > 0.5 else 2.0 * np.sqrt(length / 2.0)
    assert st.duration == pytest.approx(want, rel=1e-4)
    assert st.slowdown == 1.0
    assert np.all(np.diff(st.t) > 0)
    # the middle waypoint at half time (the profile is symmetric)
    assert st.t[10] == pytest.approx(want / 2, rel=1e-4)


def test_repeated_waypoints_share_a_time_and_a_still_segment_takes_none():
    q = _line(1.0, 11)
    q = np.insert(q, 5, q[5], axis=0)
    st = time_segment(q, np.full(14, 1.0), np.full(14, 2.0), TimingOptions.defaults())
    assert st.t[5] == st.t[6]
    still = time_segment(np.zeros((3, 14)), np.ones(14), np.ones(14), TimingOptions.defaults())
    assert still.duration == 0.0 and np.all(still.t == 0.0)


def _golden_trajectory() -> tuple[Trajectory, dict]:
    case = json.loads(GOLDEN.read_text())
    t = case["expected"]["trajectories"][0]
    segs = tuple(
        Segment(
            s["holding"],
            {a: Grasp(tuple(g["pose_in_object"])) for a, g in s["grasps"].items()},
            None,
            tuple(Waypoint(dict(w), POSE) for w in s["waypoints"]),
        )
        for s in t["segments"]
    )
    return Trajectory(t["from"], t["to"], segs), case["task"]


def _timed_dict(traj: Trajectory) -> dict:
    return {"trajectories": [traj.to_dict()]}


def test_heavier_board_is_slowed_until_the_grip_holds_its_inertial_wrench():
    traj, task = _golden_trajectory()
    fast = replace(TimingOptions.defaults(), acceleration_limits=(20.0,) * 7)
    heavy = task_from_dict(task).board
    t0 = time_trajectory(traj, heavy, fast)
    assert t0.extra["slowdown"] == [1.0, 1.0, 1.0]
    t1 = time_trajectory(traj, replace(heavy, mass=0.8), fast)
    assert t1.extra["slowdown"][0] > 1.05
    assert t1.duration_s > t0.duration_s
    # the gripper events: left opens, then closes again, 1 s each
    segs = t0.segments
    assert segs[1].waypoints[0].t - segs[0].waypoints[-1].t == pytest.approx(1.0, abs=1e-6)


def test_verify_timing_catches_bad_stamps_and_speeds():
    traj, task = _golden_trajectory()
    timed = time_trajectory(traj, task_from_dict(task).board)
    good = _timed_dict(timed)
    assert verify_timing(good) == []
    assert verify_timing(_timed_dict(traj)) == []  # untimed: nothing to check

    d = copy.deepcopy(good)
    w = d["trajectories"][0]["segments"][0]["waypoints"]
    w[3]["t"], w[4]["t"] = w[4]["t"], w[3]["t"]
    assert any("t decreases" in e for e in verify_timing(d))

    d = copy.deepcopy(good)
    del d["trajectories"][0]["segments"][1]["waypoints"][2]["t"]
    assert any("has no t" in e for e in verify_timing(d))

    d = copy.deepcopy(good)  # twice as fast: acceleration x4, over its limit
    for s in d["trajectories"][0]["segments"]:
        for w in s["waypoints"]:
            w["t"] /= 2.0
    d["trajectories"][0]["duration_s"] /= 2.0
    errs = verify_timing(d)
    assert errs and all("above its limit" in e for e in errs), errs

    d = copy.deepcopy(good)
    d["trajectories"][0]["duration_s"] += 1.0
    assert any("duration_s" in e for e in verify_timing(d))


def test_limits_are_the_urdf_velocities_and_the_configured_accelerations():
    v, a = joint_limits()
    assert v.shape == a.shape == (14,)
    assert v[JOINTS.index("left_s0")] == pytest.approx(1.5)
    assert v[JOINTS.index("right_w2")] == pytest.approx(4.0)
    assert a[:7] == pytest.approx(a[7:])


def test_verify_timing_reports_junk_instead_of_crashing():
    assert verify_timing({"trajectories": 3}) == []
    errs = verify_timing({"trajectories": [{"segments": [{"waypoints": [{"t": "x"}]}]}]})
    assert len(errs) == 1 and errs[0].startswith("trajectories[0]")


def test_verify_timing_checks_the_grip_with_the_board():
    """Timed for the 0.4 kg board, the golden regrasp is too fast for a 1.5 kg one: the
    grips hold its weight (at some waypoints) but not weight plus inertia."""
    traj, task = _golden_trajectory()
    board = task_from_dict(task).board
    d = _timed_dict(time_trajectory(traj, board))
    assert verify_timing(d, board) == []
    errs = verify_timing(d, replace(board, mass=1.5))
    assert errs and all("inertial wrench" in e for e in errs), errs
    slow = time_trajectory(traj, replace(board, mass=1.5))
    assert slow.duration_s > d["trajectories"][0]["duration_s"]
    assert verify_timing(_timed_dict(slow), replace(board, mass=1.5)) == []


def _grip_states(mass: float):
    """The golden trajectory's first held segment as grid states: (grip check, profile)."""
    from forceplan.planner.model.geometry import pose_to_se3
    from forceplan.planner.model.robot import load_baxter
    from forceplan.planner.regrasp.timing import _GripCheck, _profile

    traj, task = _golden_trajectory()
    seg = next(s for s in traj.segments if s.holding_arms)
    board = replace(task_from_dict(task).board, mass=mass)
    robot = load_baxter()
    grip = _GripCheck(
        robot,
        board,
        seg.holding_arms,
        {a: pose_to_se3(np.asarray(seg.grasps[a].pose_in_object)) for a in seg.holding_arms},
    )
    q = np.array([[w.joint_positions[n] for n in JOINTS] for w in seg.waypoints])
    opts = TimingOptions.defaults()
    return grip, _profile(q, *joint_limits(opts, robot), opts.grid_refine)


def test_inertial_wrench_falls_as_one_over_k_squared():
    """Velocities scale by 1/k and accelerations by 1/k²: so does the d'Alembert wrench."""
    from forceplan.planner.regrasp.timing import _states

    grip, p = _grip_states(0.4)
    _, w0, w1 = grip.wrenches(*_states(p, 1.0))
    _, v0, v3 = grip.wrenches(*_states(p, 3.0))
    np.testing.assert_allclose(v0, w0, atol=1e-12)
    np.testing.assert_allclose(v3 - v0, (w1 - w0) / 9.0, rtol=1e-9, atol=1e-12)
    assert np.abs(w1 - w0).max() > 1e-3  # the path does accelerate the board


@pytest.mark.parametrize("mass", [0.4, 3.0])
def test_vectorised_state_checks_equal_the_gravity_check(mass: float):
    """The segment's vectorised verdicts are GravityStability.check's, state by state, at
    time scales where some states hold and some do not (the LP decides the rest)."""
    from forceplan.planner.regrasp.timing import _states

    grip, p = _grip_states(mass)
    configs, w0, w1 = grip.wrenches(*_states(p, 1.0))
    checks = grip.stab.states(configs)
    seen = set()
    for k in (0.05, 0.2, 1.0):
        w = w0 + (w1 - w0) / (k * k)
        got = checks.holds(w)
        want = np.array(
            [grip.stab.check([c], x[None])[0, 0] for c, x in zip(configs, w, strict=True)]
        )
        np.testing.assert_array_equal(got, want)
        seen.update(map(bool, got))
    assert seen == {True, False}
