"""The grasp-closure manifold of the closed chain.

While both grippers hold the object rigidly, the two arms form a closed chain: the
right gripper's pose is fixed relative to the left's, ``T_R = T_L · C`` with
``C = G_L⁻¹ G_R`` (G: object_T_gripper of each grasp). The 14 joints therefore move
on an 8-dimensional manifold: its residual (:func:`closure_error`), analytic Jacobian
(:func:`closure_jacobian`), the minimum-norm Newton projection onto it
(:func:`newton_project`), and the densification of a joint path near it with every point
made exact again with the left arm as leader (:func:`follow_left`). Used by CBiRRT
(:mod:`forceplan.planner.regrasp.motion.closed_chain`) and by the projection onto the
single-grip holding manifold (:mod:`forceplan.planner.regrasp.motion.holding_projection`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import skew
from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.regrasp.common import dls

_EPS6 = 1e-9 * np.eye(6)


def closure_error(
    kin_left: ArmKinematics, kin_right: ArmKinematics, C: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Residual of the grasp closure at joints x.

    Args:
        kin_left: The left arm.
        kin_right: The right arm.
        C: Right gripper pose in the left gripper's frame that the grasps prescribe.
            Shape (4, 4).
        x: Joints [left (7), right (7)]. Shape (14,) [rad].

    Returns:
        [p_R − p_R*, log3(R_R · R_R*ᵀ)] with T_R* = T_L · C, in ``base`` axes.
        Shape (6,) [m, rad].
    """
    TL = kin_left.pose(x[:7])
    TR = kin_right.pose(x[7:])
    Ts = TL @ C
    return np.concatenate([TR[:3, 3] - Ts[:3, 3], pin.log3(TR[:3, :3] @ Ts[:3, :3].T)])


def closure_residual(
    TL: np.ndarray, JL: np.ndarray, TR: np.ndarray, C: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`closure_error` from the leader's pose TL (4, 4) and Jacobian JL (6, 7) and
    the follower's pose TR (4, 4), with the residual's Jacobian in the leader's joints
    (6, 7); in the follower's joints it is the follower's own Jacobian (see
    :func:`closure_jacobian`)."""
    Ts = TL @ C
    e = np.concatenate([TR[:3, 3] - Ts[:3, 3], pin.log3(TR[:3, :3] @ Ts[:3, :3].T)])
    rc = TL[:3, :3] @ C[:3, 3]
    JLe = np.empty((6, 7))
    JLe[:3] = -(JL[:3] - skew(rc) @ JL[3:])
    JLe[3:] = -JL[3:]
    return e, JLe


def _error_and_jacobian(
    kin_left: ArmKinematics, kin_right: ArmKinematics, C: np.ndarray, x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`closure_error` and :func:`closure_jacobian` at x from one kinematics pass."""
    TL, JL = kin_left.pose_jacobian(x[:7])
    TR, JR = kin_right.pose_jacobian(x[7:])
    e, JLe = closure_residual(TL, JL, TR, C)
    J = np.empty((6, 14))
    J[:, :7] = JLe
    J[:, 7:] = JR
    return e, J


def closure_jacobian(
    kin_left: ArmKinematics, kin_right: ArmKinematics, C: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """Jacobian of :func:`closure_error`, exact on the manifold (error 0).

    With the world-aligned gripper Jacobians [Jv; Jω] of each arm:
    d(p_R − p_R*) = Jv_R dq_R − (Jv_L − [R_L c]× Jω_L) dq_L and
    d log3(R_R R_R*ᵀ) ≈ Jω_R dq_R − Jω_L dq_L (first order in the rotation error).

    Returns:
        Shape (6, 14).
    """
    return _error_and_jacobian(kin_left, kin_right, C, x)[1]


def newton_project(
    kin_left: ArmKinematics,
    kin_right: ArmKinematics,
    C: np.ndarray,
    x: np.ndarray,
    tol: float = 1e-4,
    iterations: int = 20,
) -> np.ndarray | None:
    """Minimum-norm Newton steps from x onto the closure manifold.

    Returns:
        The projected joints (14,), or None when the error does not fall below ``tol``.
    """
    y = np.array(x, dtype=float)
    for _ in range(iterations):
        e, J = _error_and_jacobian(kin_left, kin_right, C, y)
        if np.linalg.norm(e) < tol:
            return y
        y = y - J.T @ np.linalg.solve(J @ J.T + _EPS6, e)
    return None


def follow_left(
    kin_left: ArmKinematics,
    kin_right: ArmKinematics,
    C: np.ndarray,
    path: list[np.ndarray],
    step: float,
    max_jump: float,
) -> list[np.ndarray] | None:
    """Densify a joint path on the closure manifold and make every point exact.

    Consecutive points differ by at most ``step`` (max-norm); each interpolated point keeps
    its left joints and re-solves the right arm (DLS seeded by the interpolated right
    joints) for ``T_L · C``. The given end points are kept as they are.

    Returns:
        Shape (14,) each; None when the right arm cannot follow within ``max_jump`` [rad].
    """
    out = [np.asarray(path[0], dtype=float)]
    last = len(path) - 1
    for s, (a, b) in enumerate(zip(path[:-1], path[1:], strict=True), 1):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        for k in range(1, n + 1):
            x = a + (b - a) * (k / n)
            if not (s == last and k == n):  # the goal is kept exactly
                TL = kin_left.pose(x[:7])
                qr = dls(kin_right, x[7:], TL @ C, 30)
                if qr is None:
                    return None
                x = np.concatenate([x[:7], qr])
            if np.max(np.abs(x - out[-1])) > max_jump:
                return None
            out.append(x)
    return out
