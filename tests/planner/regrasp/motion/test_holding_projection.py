"""Projection onto the single-grip holding manifold (regrasp.motion.holding_projection).

Hand cases on one arm: the "free arm" is a copy of the holder's own arm, so that its
closure (reach the holder's gripper pose, or a pose 5 cm behind it) is feasible by
construction, and every constraint of the result can be checked directly.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.model.robot import Baxter
from forceplan.planner.regrasp.common import SIDE_POSTURE
from forceplan.planner.regrasp.motion.holding_projection import ArmClearance, project_to_holding

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics(Baxter(), "left")


@pytest.fixture(scope="module")
def q0() -> np.ndarray:
    return np.array(SIDE_POSTURE["left"], dtype=float)


def _tilted_down(kin: ArmKinematics, q: np.ndarray, angle: float) -> np.ndarray:
    """A gripper-frame direction that points `angle` [rad] away from straight down at q."""
    R = kin.pose(q)[:3, :3]
    return R.T @ (pin.exp3(np.array([angle, 0.0, 0.0])) @ DOWN)


def _closure_error(kin: ArmKinematics, qh: np.ndarray, qf: np.ndarray, C: np.ndarray) -> float:
    Ts = kin.pose(qh) @ C
    Tf = kin.pose(qf)
    return float(
        np.linalg.norm(Tf[:3, 3] - Ts[:3, 3]) + np.linalg.norm(pin.log3(Tf[:3, :3] @ Ts[:3, :3].T))
    )


def test_gravity_direction_is_brought_down_and_closures_hold(kin, q0):
    u = _tilted_down(kin, q0, 0.5)
    back = np.eye(4)
    back[2, 3] = -0.05
    corners = np.zeros((1, 3))
    p = project_to_holding(kin, kin, q0, [(q0, np.eye(4)), (q0, back)], u, corners, -10.0)
    assert p is not None
    Th = kin.pose(p.q_holder)
    np.testing.assert_allclose(Th[:3, :3] @ u, DOWN, atol=1e-4)
    np.testing.assert_allclose(Th, p.holder_pose, atol=1e-12)
    assert _closure_error(kin, p.q_holder, p.q_followers[0], np.eye(4)) < 1e-4
    assert _closure_error(kin, p.q_holder, p.q_followers[1], back) < 1e-4
    for q in (p.q_holder, *p.q_followers):
        assert np.all(q >= kin.lower - 1e-12) and np.all(q <= kin.upper + 1e-12)
    # a projection: the start needed a 0.5 rad turn, the result moved the joints by about that
    assert np.max(np.abs(p.q_holder - q0)) < 1.5


def test_already_on_the_manifold_returns_the_start(kin, q0):
    u = kin.pose(q0)[:3, :3].T @ DOWN
    p = project_to_holding(kin, kin, q0, [(q0, np.eye(4))], u, np.zeros((1, 3)), -10.0)
    assert p is not None
    np.testing.assert_allclose(p.q_holder, q0, atol=1e-12)


def test_floor_lifts_the_lowest_corner(kin, q0):
    u = kin.pose(q0)[:3, :3].T @ DOWN  # gravity already fine: only the floor acts
    corner = np.array([[0.0, 0.0, 0.3]])  # 30 cm along the gripper's approach axis
    T0 = kin.pose(q0)
    z0 = float((T0[:3, :3] @ corner[0] + T0[:3, 3])[2])
    floor = z0 + 0.05
    p = project_to_holding(kin, kin, q0, [(q0, np.eye(4))], u, corner, floor)
    assert p is not None
    z = float((p.holder_pose[:3, :3] @ corner[0] + p.holder_pose[:3, 3])[2])
    assert z >= floor - 1e-6
    np.testing.assert_allclose(p.holder_pose[:3, :3] @ u, DOWN, atol=1e-4)


def test_keep_out_sphere_pushes_the_elbow_out(kin, q0):
    elbow_pt = ((4, (0.0, 0.0, 0.0)),)
    _, _, P, _ = kin.pose_jacobian_points(q0, elbow_pt)
    elbow = P[0]
    centre = elbow + np.array([0.0, 0.0, 0.04])  # 4 cm above the elbow, radius 10 cm
    clear = ArmClearance(spheres=((tuple(centre), 0.10),), sphere_points=elbow_pt)
    u = kin.pose(q0)[:3, :3].T @ DOWN
    p = project_to_holding(kin, kin, q0, [(q0, np.eye(4))], u, np.zeros((1, 3)), -10.0, clear)
    assert p is not None
    _, _, P1, _ = kin.pose_jacobian_points(p.q_holder, elbow_pt)
    assert np.linalg.norm(P1[0] - centre) >= 0.10 - 1e-6
    # the gripper did not turn: gravity still points along u
    np.testing.assert_allclose(p.holder_pose[:3, :3] @ u, DOWN, atol=1e-4)


def test_infeasible_clearance_gives_none(kin, q0):
    # a ball around the whole arm's reach: no joint state keeps the elbow out
    clear = ArmClearance(spheres=(((0.0, 0.0, 0.0), 5.0),), sphere_points=((4, (0.0, 0.0, 0.0)),))
    u = kin.pose(q0)[:3, :3].T @ DOWN
    p = project_to_holding(kin, kin, q0, [(q0, np.eye(4))], u, np.zeros((1, 3)), -10.0, clear)
    assert p is None


def test_point_jacobians_match_finite_differences(kin, q0):
    joints = ((3, (0.0, 0.0, 0.0)), (3, (0.0, 0.0, 0.2)), (5, (0.01, -0.02, 0.1)), (6, (0, 0, 0)))
    _, _, P, JP = kin.pose_jacobian_points(q0, joints)
    eps = 1e-6
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        _, _, Pp, _ = kin.pose_jacobian_points(q0 + dq, joints)
        _, _, Pm, _ = kin.pose_jacobian_points(q0 - dq, joints)
        np.testing.assert_allclose((Pp - Pm) / (2 * eps), JP[:, :, i], atol=1e-6)
