"""Release poses by projection onto the single-grip holding manifold.

A heavy board held by one gripper stays up only when its weight puts (almost) no
moment on the grip: gravity must point along one of the holder's holding directions u
(gripper frame,
:meth:`~forceplan.planner.regrasp.intersection.SampleIntersection.holding_directions`).
Sampling object poses with that property and then solving IK for both arms fails
often: at most such poses the free arm cannot reach its grasp at all. Instead we
solve for the arms' joints directly, starting from the current bimanual state,
and project onto the set where

* the free gripper keeps its grasp on the board the holder holds (the closure
  ``T_f = T_h · C``, 6 equations),
* further copies of the free arm reach other poses fixed to the board (6 equations
  each): the end of its straight retreat (measured: at most release poses of the heavy
  board the free gripper, pointing up at the lower edge, could not retreat at all), and
  optionally its next grasp, so that it can regrasp where it let go and the holder
  need not carry the board anywhere in between,
* gravity lies along u in the holder's frame: ``R_h u = (0, 0, -1)`` (3 equations
  of rank 2),
* the board's lowest corner stays above a floor height (1 inequality, active when
  violated).

Minimum-norm Newton steps (damped, each at most 0.2 rad) with an active set at the
joint limits, as :func:`forceplan.planner.regrasp.common.dls`, so the result is close to the
start in joint space: the closed chain to it is short and stays on the arms' current
IK branches. This is our own because it is the point of the in-the-air regrasp: no
library projects onto this manifold (the closure Jacobian is
:func:`forceplan.planner.regrasp.motion.closure.closure_jacobian`'s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.model.geometry import skew
from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.regrasp.motion.closure import closure_residual

_DOWN = np.array([0.0, 0.0, -1.0])


_O = (0.0, 0.0, 0.0)
#: Points on a Baxter arm's upper arm and forearm: the joint origins from e0 to w1 and
#: points along the e0 and w0 axes, which the upper-elbow and lower-forearm collision
#: cylinders (27 cm long) follow.
BAXTER_ARM_POINTS: tuple[tuple[int, tuple[float, float, float]], ...] = (
    (3, _O),
    (3, (0.0, 0.0, 0.137)),
    (3, (0.0, 0.0, 0.273)),
    (4, _O),
    (5, _O),
    (5, (0.0, 0.0, 0.137)),
    (5, (0.0, 0.0, 0.273)),
    (6, _O),
)


@dataclass(frozen=True)
class ArmClearance:
    """Where the arms must stay: inequalities of :func:`project_to_holding`, added as rows of
    the Newton step while violated (so the result is clear of the head and the table that
    most sampled release poses hit: measured on heavy random drilling, 300 of 530 sampled
    bimanual release states put an elbow into Baxter's head spheres, 140 a wrist into the
    table).

    Attributes:
        spheres: Keep-out balls ((centre (3,) in ``base`` [m], radius [m]), ...) that the
            ``sphere_points`` and the gripper stay out of (link radius included in the
            radius).
        sphere_points: Points on the arm links: (joint index, 1 = s0 ... 7 = w2; offset in
            that joint's frame [m]).
        table_x_min: In front of this x [m] the ``table_points`` and the gripper stay ...
        table_z_min: ... above this height [m].
        table_points: Points kept above the table, as ``sphere_points``.
    """

    spheres: tuple[tuple[tuple[float, float, float], float], ...] = ()
    sphere_points: tuple[tuple[int, tuple[float, float, float]], ...] = BAXTER_ARM_POINTS
    table_x_min: float = float("inf")
    table_z_min: float = float("-inf")
    table_points: tuple[tuple[int, tuple[float, float, float]], ...] = ((6, _O), (7, _O))


@dataclass(frozen=True)
class HoldingProjection:
    """A projected release state.

    Attributes:
        q_holder: Holder joints. Shape (7,) [rad].
        q_followers: The free arm's joints at each follower pose, in the order given.
            Shape (7,) each [rad].
        holder_pose: Holder gripper pose in ``base``. Shape (4, 4).
    """

    q_holder: np.ndarray
    q_followers: tuple[np.ndarray, ...]
    holder_pose: np.ndarray


def _clearance_rows(
    P: np.ndarray,
    JP: np.ndarray,
    T: np.ndarray,
    J: np.ndarray,
    clearance: ArmClearance,
    margin: float,
    spheres: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Violated clearance inequalities of one arm: residuals (k,) (negative) and Jacobian
    rows (k, 7). P (n, 3), JP (n, 3, 7): the sphere points, then the table points;
    ``spheres``: the clearance's sphere centres (S, 3) and radii (S,) as arrays (default:
    built from ``clearance``). Rows in the order sphere by sphere, then the table."""
    ns = len(clearance.sphere_points)
    es: list[np.ndarray] = []
    rows: list[np.ndarray] = []
    if clearance.spheres:
        C, r = spheres if spheres is not None else _sphere_arrays(clearance)
        pts = np.vstack([P[:ns], T[:3, 3][None]])
        v = pts[None] - C[:, None]  # (S, n, 3)
        d = np.linalg.norm(v, axis=2)
        hit = d < (r + margin)[:, None]
        if hit.any():
            si, pi = np.nonzero(hit)  # sphere by sphere, points in order
            Jps = np.concatenate([JP[:ns], J[:3][None]])
            dh = d[si, pi]
            es.append(dh - r[si] - margin)
            n = v[si, pi] / np.maximum(dh, 1e-9)[:, None]
            rows.append(np.einsum("ki,kij->kj", n, Jps[pi]))
    pts = np.vstack([P[ns:], T[:3, 3][None]])
    hit = (pts[:, 0] > clearance.table_x_min) & (pts[:, 2] < clearance.table_z_min + margin)
    if hit.any():
        Jps = np.concatenate([JP[ns:], J[:3][None]])
        es.append(pts[hit, 2] - clearance.table_z_min - margin)
        rows.append(Jps[hit, 2])
    if not es:
        return np.zeros(0), np.zeros((0, 7))
    return np.concatenate(es), np.vstack(rows)


def _sphere_arrays(clearance: ArmClearance) -> tuple[np.ndarray, np.ndarray]:
    """The clearance's keep-out balls as centres (S, 3) [m] and radii (S,) [m]."""
    C = np.array([c for c, _ in clearance.spheres], dtype=float).reshape(-1, 3)
    return C, np.array([r for _, r in clearance.spheres], dtype=float)


def project_to_holding(
    kin_holder: ArmKinematics,
    kin_free: ArmKinematics,
    q_holder: np.ndarray,
    followers: list[tuple[np.ndarray, np.ndarray]],
    gravity_dir: np.ndarray,
    corners: np.ndarray,
    floor: float,
    clearance: ArmClearance = ArmClearance(),
    iterations: int = 150,
    tol: float = 1e-5,
    max_step: float = 0.05,
    trace: list | None = None,
    path: list | None = None,
    drift: np.ndarray | None = None,
    drift_iterations: int = 10,
) -> HoldingProjection | None:
    """Project a bimanual state onto the holder's single-grip holding manifold.

    Args:
        kin_holder: The holding arm.
        kin_free: The free arm.
        q_holder: Holder joints to start from. Shape (7,) [rad].
        followers: Copies of the free arm that must reach gripper poses fixed in the
            holder's gripper frame: (start joints (7,) [rad], pose (4, 4)) each; the first is
            its current grasp, others e.g. the end of its retreat or its next grasp.
        gravity_dir: Unit direction u, holder's gripper frame, that must point down.
            Shape (3,).
        corners: Board corners in the holder's gripper frame: the lowest stays above the
            floor, all stay out of the clearance's spheres. Shape (k, 3) [m].
        floor: Height in ``base`` the lowest corner must stay above [m].
        clearance: Head and table clearance of the arms.
        iterations: Newton iterations at most.
        tol: Residual norm to reach (closures [m, rad], alignment [unit vector]).
        max_step: Largest joint change per iteration [rad].
        trace: When given, one (equality residual norm, violated inequalities) pair is
            appended per iteration (for debugging and tests).
        path: When given, the joints [holder (7), first follower (7)] of every iterate are
            appended (the start first): a joint path from the start to the result, near the
            grasp closure (the closure is one of the constraints), that the caller can make
            exact and check as a closed chain.
        drift: A joint velocity per iteration [rad] (shape like the joints: holder, then
            each follower), added in the constraints' null space during the first
            ``drift_iterations`` iterations: different drifts give different results from
            the same start, and the path stays on the constraints to first order.
        drift_iterations: Iterations with the drift.

    Returns:
        The projected state, or None when the iteration does not converge within the
        joint limits and clearances.
    """
    arms = [kin_holder] + [kin_free] * len(followers)
    x = np.concatenate([q_holder] + [q for q, _ in followers], dtype=float).copy()
    n = x.size
    lo = np.concatenate([k.lower for k in arms])
    hi = np.concatenate([k.upper for k in arms])
    x = np.clip(x, lo, hi)
    u = np.asarray(gravity_dir, dtype=float)
    points = clearance.sphere_points + clearance.table_points
    spheres = _sphere_arrays(clearance)
    margin = 0.01
    hist: list[float] = []
    for it in range(iterations):
        if path is not None:
            path.append(x[:14].copy())
        Ts, Js = [], []
        ineq_es: list[np.ndarray] = []
        ineq_Js: list[np.ndarray] = []
        for b, kin in enumerate(arms):
            T, J, P, JP = kin.pose_jacobian_points(x[7 * b : 7 * b + 7], points)
            Ts.append(T)
            Js.append(J)
            es, rows = _clearance_rows(P, JP, T, J, clearance, margin, spheres)
            if es.size:
                full = np.zeros((es.size, n))
                full[:, 7 * b : 7 * b + 7] = rows
                ineq_es.append(es)
                ineq_Js.append(full)
        Th, Jh = Ts[0], Js[0]
        rows_e, rows_J = [], []
        for b, (_, C) in enumerate(followers, 1):
            e, A = closure_residual(Th, Jh, Ts[b], C)
            J = np.zeros((6, n))
            J[:, :7], J[:, 7 * b : 7 * b + 7] = A, Js[b]
            rows_e.append(e)
            rows_J.append(J)
        v = Th[:3, :3] @ u  # d v = ω × v
        J = np.zeros((3, n))
        J[:, :7] = -skew(v) @ Jh[3:]
        rows_e.append(v - _DOWN)
        rows_J.append(J)
        z = Th[2, 3] + (Th[:3, :3] @ corners.T)[2]
        k = int(np.argmin(z))
        if z[k] < floor:
            rc = Th[:3, :3] @ corners[k]
            J = np.zeros((1, n))
            J[0, :7] = (Jh[:3] - skew(rc) @ Jh[3:])[2]
            rows_e.append(np.array([z[k] - floor]))
            rows_J.append(J)
        # the board's corners stay out of the keep-out spheres too (its top edge, raised,
        # otherwise meets the head)
        pc = Th[:3, 3] + (Th[:3, :3] @ corners.T).T
        if clearance.spheres:
            vv = pc[None] - spheres[0][:, None]  # (S, corners, 3)
            dd = np.linalg.norm(vv, axis=2)
            for s_, i in zip(*np.nonzero(dd < (spheres[1] + margin)[:, None]), strict=True):
                rc = pc[i] - Th[:3, 3]
                row = np.zeros(n)
                row[:7] = (vv[s_, i] / max(dd[s_, i], 1e-9)) @ (Jh[:3] - skew(rc) @ Jh[3:])
                ineq_es.append(np.array([dd[s_, i] - spheres[1][s_] - margin]))
                ineq_Js.append(row[None])
        ineq_e = np.concatenate(ineq_es) if ineq_es else np.zeros(0)
        if ineq_es:
            rows_e.append(ineq_e)
            rows_J.append(np.vstack(ineq_Js))
        e = np.concatenate(rows_e)
        eq = float(np.linalg.norm(e[: e.size - ineq_e.size]))
        if trace is not None:
            trace.append(
                (
                    eq,
                    int(ineq_e.size),
                )
            )
        # converged: equalities met, no inequality violated beyond its margin
        if eq < tol and bool(np.all(ineq_e >= -margin - 1e-9)) and z[k] >= floor - 1e-6:
            return HoldingProjection(
                x[:7].copy(),
                tuple(x[7 * b : 7 * b + 7].copy() for b in range(1, len(arms))),
                Th,
            )
        # under 10% progress over the last 10 iterations: give up (most failures stall)
        total = float(np.linalg.norm(e))
        hist.append(total)
        if len(hist) > 10 and total > 0.9 * hist[-11]:
            return None
        J = np.vstack(rows_J)
        m = J.shape[0]
        free = np.ones(n, dtype=bool)
        for _ in range(n):
            Jf_ = J * free
            dx = -Jf_.T @ np.linalg.solve(Jf_ @ Jf_.T + 1e-6 * np.eye(m), e)
            if drift is not None and it < drift_iterations:
                # self-motion: the drift projected into the constraints' null space
                d = drift * free
                dx = dx + d - Jf_.T @ np.linalg.solve(Jf_ @ Jf_.T + 1e-6 * np.eye(m), Jf_ @ d)
            blocked = free & (((x <= lo + 1e-12) & (dx < 0)) | ((x >= hi - 1e-12) & (dx > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        s_ = float(np.max(np.abs(dx)))
        if s_ > max_step:
            dx *= max_step / s_
        x = np.clip(x + dx, lo, hi)
    return None
