"""Closed-chain motion planned in both arms' joint space on the grasp-closure manifold.

While both grippers hold the object rigidly, the two arms form a closed chain: the
right gripper's pose is fixed relative to the left's, ``T_R = T_L · C`` with
``C = G_L⁻¹ G_R`` (G: object_T_gripper of each grasp). The 14 joints therefore move
on an 8-dimensional manifold. :func:`cbirrt` plans on it (CBiRRT, Berenson et al.
2009: the constrained bidirectional RRT of OpenRAVE, whose planners the paper used):
each extension step is projected onto the manifold by Newton steps with the analytic
Jacobian :func:`closure_jacobian`. Unlike tracking a line of object poses by
continuation IK, this moves through other branches of either arm's inverse kinematics
and around joint limits, and its goal can be any IK solution at the release pose.

Why our own and not OMPL's constrained planning: with the constraint written in Python
(as the PyPI bindings require), OMPL's ``ProjectedStateSpace`` grew no tree on our
closed chains (its sampler clips projected samples back into the joint box, off the
manifold) and ``AtlasStateSpace`` grew about 2 states per second, against about 300 per
second here (measured on the same heavy-board queries).

The path found is densified to the waypoint resolution and each waypoint made exact
again with the left arm as leader (:func:`follow_left`); the caller checks every
waypoint again.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import skew
from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.regrasp.common import dls

log = logging.getLogger(__name__)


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


@dataclass(frozen=True)
class CBiRRTOptions:
    """Options of :func:`cbirrt`.

    Attributes:
        max_checks: Validity checks one query may spend (its budget, counted in checks so
            that the result does not depend on the machine's speed).
        shortcut_checks: Validity checks the shortcutting of a found path may spend.
        step: Extension step along the manifold [rad, 14-D Euclidean norm].
        margin: Half-width the sampling box extends beyond the start and goal joints [rad].
    """

    max_checks: int = 1500
    shortcut_checks: int = 400
    step: float = 0.08
    margin: float = 0.6


def cbirrt(
    kin_left: ArmKinematics,
    kin_right: ArmKinematics,
    C: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    valid: Callable[[np.ndarray], bool],
    rng: np.random.Generator,
    options: CBiRRTOptions = CBiRRTOptions(),
) -> list[np.ndarray] | None:
    """Constrained bidirectional RRT (CBiRRT, Berenson et al. 2009) on the closure manifold.

    Two trees, rooted at ``start`` and ``goal`` (both on the manifold), grow in turn toward
    random joint vectors drawn in the box spanned by start and goal (± ``margin``, within
    the joint limits): each step of ``step`` toward the target is projected onto the
    manifold (:func:`newton_project`) and kept when it is within the joint limits, makes
    progress and is valid; the other tree then grows greedily toward the newest state
    (RRT-Connect). The path found is shortcut with the same constrained extension.

    Args:
        kin_left: The left arm.
        kin_right: The right arm.
        C: Right gripper pose in the left gripper's frame. Shape (4, 4).
        start: Joints [left, right]. Shape (14,) [rad].
        goal: Joints [left, right]. Shape (14,) [rad].
        valid: State validity of 14 joints (limits, collisions, stability).
        rng: Source of the random targets.
        options: Budget and step.

    Returns:
        States from start to goal, consecutive ones within about ``step``, each (14,);
        None when the budget ran out first.
    """
    o = options
    lo = np.concatenate([kin_left.lower, kin_right.lower])
    hi = np.concatenate([kin_left.upper, kin_right.upper])
    box_lo = np.maximum(lo, np.minimum(start, goal) - o.margin)
    box_hi = np.minimum(hi, np.maximum(start, goal) + o.margin)
    checks = [0]

    def ok(y: np.ndarray) -> bool:
        checks[0] += 1
        return bool(valid(y))

    def extend(
        nodes: list[np.ndarray], parents: list[int], i: int, target: np.ndarray, limit: int
    ) -> tuple[int, bool]:
        """Grow from node i toward target; returns (last node, reached)."""
        q = nodes[i]
        while checks[0] < limit:
            d = target - q
            n = float(np.linalg.norm(d))
            if n < 1e-6:
                return i, True
            cand = target if n <= o.step else q + d * (o.step / n)
            y = newton_project(kin_left, kin_right, C, cand, iterations=8)
            if y is None or np.any(y < lo) or np.any(y > hi):
                return i, False
            m = float(np.linalg.norm(y - q))
            if m > 2 * o.step or float(np.linalg.norm(target - y)) >= n - 1e-9:
                return i, False
            if not ok(y):
                return i, False
            nodes.append(y)
            parents.append(i)
            i, q = len(nodes) - 1, y
            if n <= o.step and float(np.linalg.norm(target - y)) < 1e-4:
                return i, True
        return i, False

    def branch(nodes: list[np.ndarray], parents: list[int], i: int) -> list[np.ndarray]:
        out = []
        while i >= 0:
            out.append(nodes[i])
            i = parents[i]
        return out

    trees = [([np.asarray(start, dtype=float)], [-1]), ([np.asarray(goal, dtype=float)], [-1])]
    path: list[np.ndarray] | None = None
    a = 0
    while checks[0] < o.max_checks:
        na, pa = trees[a]
        nb, pb = trees[1 - a]
        target = rng.uniform(box_lo, box_hi)
        i = int(np.argmin(np.linalg.norm(np.asarray(na) - target, axis=1)))
        j, _ = extend(na, pa, i, target, o.max_checks)
        if j != i:
            q_new = na[j]
            k = int(np.argmin(np.linalg.norm(np.asarray(nb) - q_new, axis=1)))
            kk, reached = extend(nb, pb, k, q_new, o.max_checks)
            if reached:
                # nb[kk] equals na[j] within the projection tolerance
                first, second = branch(na, pa, j)[::-1], branch(nb, pb, kk)[1:]
                path = first + second if a == 0 else (first + second)[::-1]
                break
        a = 1 - a
    log.debug(
        "cbirrt: %s after %d checks (%d + %d states)",
        "solved" if path is not None else "no path",
        checks[0],
        len(trees[0][0]),
        len(trees[1][0]),
    )
    if path is None:
        return None
    path[0], path[-1] = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    # shortcutting: replace a stretch by a direct constrained extension when one exists
    limit = checks[0] + o.shortcut_checks
    while checks[0] < limit and len(path) > 2:
        i, j = sorted(rng.choice(len(path), size=2, replace=False))
        if j - i < 2:
            continue
        nodes, parents = [path[i]], [-1]
        last, reached = extend(nodes, parents, 0, path[j], limit)
        if reached and len(nodes) - 1 < j - i:
            mid = branch(nodes, parents, last)[::-1][1:-1]
            path = path[: i + 1] + mid + path[j:]
    return path
