"""Shared helpers of the regrasp planner: seeded IK tracking, gravity stability, SE(3) steps."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import cross3, pose_to_se3
from forceplan.planner.model.ik import ArmKinematics, BimanualKinematics
from forceplan.planner.model.robot import ARM_JOINTS

#: Largest joint change [rad] (max over joints) between two emitted waypoints.
WAYPOINT_STEP_RAD = 0.03
#: Resolution [rad] at which the planner checks a free arm's joint-space path before it emits
#: it (at :data:`WAYPOINT_STEP_RAD`): the verifier's default resolution, so that a path that
#: grazes the board between two emitted waypoints is caught by the planner, not the verifier.
FINE_STEP_RAD = 0.01
#: Length [m] of a free gripper's straight retreat from / approach to its grasp, along the
#: gripper's -z; the only place its fingers may touch the board. Measured: a Baxter gripper
#: at a grasp of the board clears it after 1.0-2.5 cm of retreat (median 1.5 cm); 5 cm keeps
#: a margin (8 cm makes the retreat fail often at release poses where the arm is stretched).
APPROACH_DEPTH_M = 0.05
#: Largest object translation [m] between two emitted waypoints.
WAYPOINT_STEP_M = 0.01
#: Largest object rotation [rad] between two emitted waypoints.
WAYPOINT_STEP_ROT = 0.03


def other(arm: str) -> str:
    """The other arm's name."""
    return "right" if arm == "left" else "left"


def joints_dict(q: dict[str, np.ndarray]) -> dict[str, float]:
    """{joint name: angle} of both arms from {arm: (7,)} [rad]."""
    return {
        n: float(v)
        for arm in ("left", "right")
        for n, v in zip(ARM_JOINTS[arm], q[arm], strict=True)
    }


def joints_arrays(d: dict[str, float]) -> dict[str, np.ndarray]:
    """{arm: (7,)} from a {joint name: angle} mapping (missing joints are an error)."""
    return {arm: np.array([float(d[n]) for n in ARM_JOINTS[arm]]) for arm in ("left", "right")}


#: Arms out to the sides, grippers about 0.85 m left / right of the base, clear of the board
#: at the default pose and of the table [rad]: the default start q_0, and where a free arm
#: waits while the other carries the board.
SIDE_POSTURE: dict[str, tuple[float, ...]] = {
    "left": (0.6, -0.9, 0.0, 1.8, 0.0, 0.6, 0.0),
    "right": (-0.6, -0.9, 0.0, 1.8, 0.0, 0.6, 0.0),
}

#: Default start q_0 {joint name: angle} [rad]: :data:`SIDE_POSTURE`, arms out to the sides,
#: grippers about 0.85 m left / right of the base, clear of the board at the default pose and
#: of the table.
DEFAULT_START: dict[str, float] = joints_dict({a: np.array(v) for a, v in SIDE_POSTURE.items()})


def interpolate_se3(a: pin.SE3, b: pin.SE3, t: float) -> pin.SE3:
    """Straight line in position, geodesic in rotation, t in [0, 1]."""
    R = a.rotation @ pin.exp3(t * pin.log3(a.rotation.T @ b.rotation))
    return pin.SE3(R, (1 - t) * a.translation + t * b.translation)


def _level_parts(a: pin.SE3, b: pin.SE3) -> tuple[np.ndarray, float]:
    """(ω, ψ) of :func:`interpolate_level`: b.rotation = Rz(ψ) a.rotation Exp(ω)."""
    d = np.array([0.0, 0.0, -1.0])
    u1, u2 = a.rotation.T @ d, b.rotation.T @ d
    ax = np.cross(u1, u2)
    sa = float(np.linalg.norm(ax))
    ang = float(np.arctan2(sa, float(u1 @ u2)))
    if sa > 1e-12:
        w = -ax / sa * ang
    elif u1 @ u2 > 0:
        w = np.zeros(3)
    else:  # antipodal: about any axis perpendicular to u1
        e = np.eye(3)[int(np.argmin(np.abs(u1)))]
        p = np.cross(u1, e)
        w = -p / np.linalg.norm(p) * np.pi
    M = b.rotation @ pin.exp3(-w) @ a.rotation.T
    return w, float(np.arctan2(M[1, 0], M[0, 0]))


def interpolate_level(a: pin.SE3, b: pin.SE3, t: float) -> pin.SE3:
    """Frame poses from a to b (t in [0, 1]) along which the direction of gravity in the
    moving frame follows the great circle between its directions at a and b, and the
    frame turns about the vertical by a yaw linear in t; the origin moves on a straight line.

    For a gripper holding an object alone this keeps the weight's direction in the grip
    frame (what the single-grip stability check depends on, with the grip point) on the
    shortest path between two holding directions: a heavy board, held alone only for
    gravity directions near a few, can be carried between poses that
    :func:`interpolate_se3` would tilt out of them on the way (the geodesic in SO(3)
    mixes a yaw into the tilt).
    """
    return _level_pose(a, b, *_level_parts(a, b), t)


def _level_pose(a: pin.SE3, b: pin.SE3, w: np.ndarray, psi: float, t: float) -> pin.SE3:
    R = pin.exp3(np.array([0.0, 0.0, t * psi])) @ a.rotation @ pin.exp3(t * w)
    return pin.SE3(R, (1 - t) * a.translation + t * b.translation)


def _level_count(a: pin.SE3, b: pin.SE3, w: np.ndarray, psi: float) -> int:
    dp = float(np.linalg.norm(b.translation - a.translation))
    dr = float(np.linalg.norm(w)) + abs(psi)
    return max(1, int(np.ceil(max(dp / WAYPOINT_STEP_M, dr / WAYPOINT_STEP_ROT))))


def level_steps(a: pin.SE3, b: pin.SE3) -> int:
    """Intervals of :func:`interpolate_level` from a to b, each within the waypoint steps
    (the tilt and the yaw each count in full)."""
    return _level_count(a, b, *_level_parts(a, b))


def level_path(a: pin.SE3, b: pin.SE3) -> list[pin.SE3]:
    """:func:`interpolate_level` at t = k / n, k = 1..n, n = :func:`level_steps` (the
    decomposition of a to b computed once)."""
    w, psi = _level_parts(a, b)
    n = _level_count(a, b, w, psi)
    return [_level_pose(a, b, w, psi, k / n) for k in range(1, n + 1)]


def se3_steps(
    a: pin.SE3, b: pin.SE3, step_m: float = WAYPOINT_STEP_M, step_rot: float = WAYPOINT_STEP_ROT
) -> int:
    """Number of interpolation intervals so each is within ``step_m`` and ``step_rot``."""
    dp = float(np.linalg.norm(b.translation - a.translation))
    dr = float(np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)))
    return max(1, int(np.ceil(max(dp / step_m, dr / step_rot))))


def dls(
    kin: ArmKinematics,
    q: np.ndarray,
    target: np.ndarray,
    iterations: int = 60,
    tol: float = 1e-5,
    limit_avoidance: float = 0.0,
) -> np.ndarray | None:
    """Damped least squares from a seed (continuation IK) for one gripper pose.

    Args:
        kin: The arm.
        q: Seed. Shape (7,) [rad].
        target: Gripper pose in ``base``. Shape (4, 4).
        iterations: Iteration limit.
        tol: Position [m] / orientation [rad] tolerance.
        limit_avoidance: Gain of a null-space step toward the middle of the joint ranges
            (the arm's 7th DOF): each of the first 3 iterations adds
            (I - J⁺J)·k·(mid - q)/half_range, which leaves the gripper pose unchanged to first
            order and keeps a tracked chain away from its joint limits. 0: plain DLS.

    A joint at its limit that a step would push further is held there and the step is
    solved with the other joints (an active set), so the iteration does not stall at a limit.

    Returns:
        The solution (7,) within the joint limits, or None.
    """
    q = np.asarray(q, dtype=float).copy()
    mid = (kin.lower + kin.upper) / 2
    half = (kin.upper - kin.lower) / 2
    for it in range(iterations):
        T, J = kin.pose_jacobian(q)
        ep = target[:3, 3] - T[:3, 3]
        eo = pin.log3(target[:3, :3] @ T[:3, :3].T)
        if np.linalg.norm(ep) < tol and np.linalg.norm(eo) < tol:
            return q
        err = np.concatenate([ep, eo])
        # active set: a joint at its limit that the step would push further is frozen and
        # the step solved again with the other joints (the arm's redundancy), instead of
        # being clipped, which stalls the iteration at the limit
        free = np.ones(q.size, dtype=bool)
        for _ in range(q.size):
            Jf = J * free
            Jp = Jf.T @ np.linalg.inv(Jf @ Jf.T + 1e-6 * np.eye(6))
            dq = Jp @ err
            if limit_avoidance and it < 3:  # a few null-space steps, then plain DLS converges
                z = limit_avoidance * (mid - q) / half * free
                z = z - Jp @ (Jf @ z)
                nz = np.max(np.abs(z))
                if nz > 0.01:  # at most 0.01 rad of self-motion per iteration
                    z *= 0.01 / nz
                dq = dq + z
            blocked = free & (
                ((q <= kin.lower + 1e-12) & (dq < 0)) | ((q >= kin.upper - 1e-12) & (dq > 0))
            )
            if not blocked.any():
                break
            free &= ~blocked
        n = np.max(np.abs(dq))
        if n > 0.2:
            dq *= 0.2 / n
        q = np.clip(q + dq, kin.lower, kin.upper)
    return None


def dls_batch(
    kin: ArmKinematics | BimanualKinematics,
    q0: np.ndarray,
    targets: np.ndarray,
    iterations: int = 40,
    tol: float = 1e-5,
    max_step: float = 0.2,
    rows: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Seeded damped least squares for many gripper poses at once (vectorised :func:`dls`,
    with its active set at the joint limits).

    Args:
        kin: The arm, or both arms (:class:`BimanualKinematics`, with ``rows``).
        q0: Seeds. Shape (B, 7) or (7,) (one seed for all) [rad].
        targets: Gripper poses in ``base``. Shape (B, 4, 4).
        iterations: Iteration limit.
        tol: Position [m] / orientation [rad] tolerance.
        max_step: Largest joint change per iteration [rad].
        rows: With both arms: each row's arm index. Shape (B,) int.

    Returns:
        (q, ok): solutions clipped to the joint limits (B, 7) [rad] and which converged (B,).
    """
    from forceplan.planner.model.ik import _rotvec

    B = targets.shape[0]
    q = np.broadcast_to(np.asarray(q0, dtype=float), (B, 7)).copy()
    ok = np.zeros(B, dtype=bool)
    idx = np.arange(B)
    if rows is None:
        lower, upper = kin.lower, kin.upper
    else:
        lower_rows, upper_rows = kin.lower[rows], kin.upper[rows]
    for _ in range(iterations):
        if idx.size == 0:
            break
        if rows is None:
            T, axes, origins = kin.forward(q[idx])
        else:
            T, axes, origins = kin.forward(q[idx], rows[idx])
        tg = targets[idx]
        ep = tg[:, :3, 3] - T[:, :3, 3]
        eo = _rotvec(tg[:, :3, :3] @ np.transpose(T[:, :3, :3], (0, 2, 1)))
        conv = (np.linalg.norm(ep, axis=1) < tol) & (np.linalg.norm(eo, axis=1) < tol)
        ok[idx[conv]] = True
        keep = ~conv
        idx, ep, eo = idx[keep], ep[keep], eo[keep]
        if idx.size == 0:
            break
        axes, origins, pe = axes[keep], origins[keep], T[keep, :3, 3]
        Jv = cross3(axes, pe[:, None, :] - origins)
        J = np.concatenate([Jv, axes], axis=2).transpose(0, 2, 1)  # (b,6,7)
        err = np.concatenate([ep, eo], axis=1)
        qi = q[idx]
        if rows is not None:
            lower, upper = lower_rows[idx], upper_rows[idx]
        free = np.ones(qi.shape, dtype=bool)
        for _ in range(qi.shape[1]):  # the active set of :func:`dls`, per pose
            Jf = J * free[:, None, :]
            dq = (
                Jf.transpose(0, 2, 1)
                @ np.linalg.solve(Jf @ Jf.transpose(0, 2, 1) + 1e-6 * np.eye(6), err[:, :, None])
            )[:, :, 0]
            blocked = free & (
                ((qi <= lower + 1e-12) & (dq < 0)) | ((qi >= upper - 1e-12) & (dq > 0))
            )
            if not blocked.any():
                break
            free &= ~blocked
        n = np.max(np.abs(dq), axis=1, keepdims=True)
        dq *= np.minimum(1.0, max_step / np.maximum(n, 1e-12))
        q[idx] = np.clip(q[idx] + dq, lower, upper)
    return q, ok


def object_pose_of(pose: list[float] | np.ndarray) -> pin.SE3:
    """Alias of :func:`forceplan.planner.model.geometry.pose_to_se3` for readability."""
    return pose_to_se3(pose)
