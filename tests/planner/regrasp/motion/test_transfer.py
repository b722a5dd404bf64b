"""Single-arm motions with the gripper pinned or carrying the board: the self-motion
keeps the gripper where it is, the tracked transfer follows the board's straight line."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.regrasp.common import dls, interpolate_se3
from tests.planner.regrasp.test_holding import _mid_long_edge, _planner

X = pose_to_se3(np.array([0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0]))


def _grasp_state(rp, arm: str = "right"):
    """A grasp near the right long edge's middle and an IK solution for it at X."""
    g = _mid_long_edge(rp)
    T = (X * rp.grasp_se3(g)).homogeneous
    mid = (rp.lower[arm] + rp.upper[arm]) / 2
    q = dls(rp.kin[arm], mid, T, 200)
    assert q is not None
    return g, T, q


def test_projected_line_keeps_the_gripper_pinned() -> None:
    rp = _planner(0.1)
    g, T, q = _grasp_state(rp)
    # another posture at the same gripper pose: DLS from a seed nudged along the elbow
    seed = q.copy()
    seed[2] += 0.4
    q2 = dls(rp.kin["right"], seed, T, 200)
    assert q2 is not None and np.max(np.abs(q2 - q)) > 0.05
    path = rp._projected_line("right", q, q2, T, lambda x: True)
    assert path is not None
    assert np.allclose(path[0], q) and np.allclose(path[-1], q2)
    for a, b in zip(path[:-1], path[1:], strict=True):
        assert np.max(np.abs(b - a)) <= rp.options.max_joint_jump + 1e-12
    for x in path:
        assert np.allclose(rp.kin["right"].pose(x), T, atol=1e-4)
    # a check that refuses every state refuses the motion
    assert rp._projected_line("right", q, q2, T, lambda x: False) is None


def test_projected_line_is_the_line_of_per_step_dls() -> None:
    """The steps are solved at once; each is what DLS seeded by its point of the joint line
    gives, so the path is the one solved step by step."""
    rp = _planner(0.1)
    g, T, q = _grasp_state(rp)
    seed = q.copy()
    seed[2] += 0.4
    q2 = dls(rp.kin["right"], seed, T, 200)
    path = rp._projected_line("right", q, q2, T, lambda x: True)
    n = len(path) - 1
    assert n > 3
    for k in range(1, n):
        want = dls(rp.kin["right"], q + (q2 - q) * (k / n), T, 40)
        assert want is not None and np.allclose(path[k], want, rtol=0, atol=1e-9)
    # a step the check refuses ends the motion, wherever it lies on the line
    seen: list[np.ndarray] = []

    def ok(x: np.ndarray) -> bool:
        seen.append(x)
        return not np.allclose(x, path[n // 2], atol=1e-12)

    assert rp._projected_line("right", q, q2, T, ok) is None
    assert len(seen) == n // 2  # checked in order, up to the refused step


def test_tracked_transfer_follows_the_straight_line_of_the_board() -> None:
    rp = _planner(0.1)
    g, T, q = _grasp_state(rp)
    G = rp.grasp_se3(g)
    X2 = pose_to_se3(np.array([0.62, -0.05, 0.25, 0.0, 0.0, 0.0, 1.0]))  # 10 cm up, 5 cm right
    q_goal = dls(rp.kin["right"], q, (X2 * G).homogeneous, 200)
    assert q_goal is not None
    cur = {"left": (rp.lower["left"] + rp.upper["left"]) / 2, "right": q}
    path = rp._tracked_transfer("right", cur, g, q_goal, lambda x: True)
    assert path is not None and np.allclose(path[-1], q_goal)
    for x in path:  # every board pose lies on the segment from X to X2, level
        Xb = rp.robot.gripper_pose("right", x) * G.inverse()
        assert np.allclose(Xb.rotation, np.eye(3), atol=1e-3)
        t = (Xb.translation - X.translation) @ (X2.translation - X.translation)
        t /= np.linalg.norm(X2.translation - X.translation) ** 2
        assert -1e-3 <= t <= 1 + 1e-3
        on = interpolate_se3(X, X2, float(np.clip(t, 0, 1))).translation
        assert np.linalg.norm(Xb.translation - on) < 2e-3


def test_level_tracked_transfer_follows_the_level_path_of_the_gripper() -> None:
    # the heavy board held alone: from a holding pose, turned 0.6 rad about the vertical,
    # 5 cm up, gravity moved 0.02 rad in the grip frame; the level transfer's gripper poses
    # lie on interpolate_level's path (gravity's direction on its great circle)
    from forceplan.planner.regrasp.common import interpolate_level

    rp = _planner(0.4)
    g = _mid_long_edge(rp)
    G = rp.grasp_se3(g)
    Y = rp._nearest_holding_pose(g, X)
    assert Y is not None
    W1 = Y * G
    R2 = pin.exp3(np.array([0.0, 0.0, 0.6])) @ W1.rotation @ pin.exp3(np.array([0.02, 0.0, 0.0]))
    W2 = pin.SE3(R2, W1.translation + np.array([0.0, 0.0, 0.05]))
    mid = (rp.lower["right"] + rp.upper["right"]) / 2
    q1 = dls(rp.kin["right"], mid, W1.homogeneous, 300)
    assert q1 is not None
    q2 = dls(rp.kin["right"], q1, W2.homogeneous, 300)
    assert q2 is not None
    cur = {"left": (rp.lower["left"] + rp.upper["left"]) / 2, "right": q1}
    path = rp._tracked_transfer("right", cur, g, q2, lambda x: True, level=True)
    assert path is not None and np.allclose(path[-1], q2)
    ts = np.linspace(0.0, 1.0, 201)
    line = [interpolate_level(W1, W2, t) for t in ts]
    for x in path:
        W = pin.SE3(rp.kin["right"].pose(x))
        dist = min(
            np.linalg.norm(W.translation - P.translation)
            + np.linalg.norm(pin.log3(P.rotation.T @ W.rotation))
            for P in line
        )
        assert dist < 5e-3


def test_rrt_transfers_only_where_the_grip_holds_for_a_fair_share_of_directions() -> None:
    # the 0.4 kg board's grips hold it for under 2% of gravity directions (a band a
    # joint-space RRT cannot follow): its transfers skip RRTConnect; the 0.1 kg board's
    # hold it for 3-25% and use it when the straight and level lines fail
    from forceplan.planner.regrasp.motion.transfer import RRT_MIN_HOLDING_SHARE

    for mass, expect_rrt in ((0.4, False), (0.1, True)):
        rp = _planner(mass)
        rp._start_regrasp_budget()
        g, T, q = _grasp_state(rp)
        share = rp.holding_share(g)
        assert (share >= RRT_MIN_HOLDING_SHARE) == expect_rrt, share
        calls: list[int] = []
        rp._rrt = lambda *a, calls=calls, **k: calls.append(1)  # records the call, no path
        rp.valid = lambda *a, **k: False  # no state passes: both lines fail
        cur = {"left": (rp.lower["left"] + rp.upper["left"]) / 2, "right": q}
        goal = q.copy()
        goal[0] += -0.5 if goal[0] > 0 else 0.5
        assert rp.transfer("right", cur, g, goal) is None
        assert bool(calls) == expect_rrt
