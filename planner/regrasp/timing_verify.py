"""`forceplan verify`'s checks of a timed plan's stamps and speeds (finite differences).

A trajectory is timed when any of its waypoints has ``t``; then every waypoint must, the
stamps must not decrease along the trajectory (two waypoints share a stamp only where
their joints agree), ``duration_s`` (when given) must be the last stamp, and between
consecutive waypoints of a segment:

* velocity: |Δq| / Δt <= v_max (1 + tol) per joint, v_max the URDF's;
* acceleration: at each waypoint, the change of the two neighbouring interval velocities
  over half the time between the neighbours, <= a_max (1 + tol) per joint, a_max of
  configs/defaults.yaml ``timing``. Each segment starts and ends at rest (the robot stops
  while a gripper opens or closes): the first and last waypoints take zero velocity
  outside the segment, so a start from rest with constant acceleration a over the first
  interval is measured as exactly a.

While the board is held (a segment with ``grasps``), the board's weight plus its inertial
wrench, from the waypoints' finite-difference velocities and accelerations (the same
differences, central), divided by (1 + tol), must be held by the segment's grips (the
reference ``linprog`` of Eq. 1), at every waypoint where the weight alone is held (the
plan's gravity claim is :mod:`forceplan.planner.regrasp.verify`'s to check).

``tol`` is ``timing.verify_tolerance`` (5%): the plan's path is the spline through the
waypoints and its limits hold on the timing grid; the finite differences are interval
averages of the spline's speeds, within that slack of the limits. An absolute slack of
1e-6 s on the stamps covers their rounding to microseconds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from forceplan.planner.model.board import Board
from forceplan.planner.model.robot import ARM_JOINTS

JOINTS = ARM_JOINTS["left"] + ARM_JOINTS["right"]
#: Rounding of the written stamps [s].
STAMP_TOL = 1e-6


def _segment_limits(
    q: np.ndarray, t: np.ndarray, vlim: np.ndarray, alim: np.ndarray, tol: float
) -> list[str]:
    """Violations in one segment: q (N, 14) [rad], t (N,) [s]; messages name the waypoint."""
    out: list[str] = []
    dq = np.diff(q, axis=0)
    moving = np.any(np.abs(dq) > 1e-9, axis=1)
    keep = np.concatenate([[True], moving])
    idx = np.flatnonzero(keep)
    qk, tk = q[keep], t[keep]
    if len(qk) < 2:
        return out
    dqk, dtk = np.diff(qk, axis=0), np.diff(tk)
    bad = np.flatnonzero(dtk <= STAMP_TOL * 0.5)
    if len(bad):
        i = idx[bad[0] + 1]
        return [f"waypoint {i}: moves without time passing (t {t[i]:.6f} s)"]
    v = dqk / dtk[:, None]
    vmax = vlim * (1 + tol) + 1e-9
    over = np.abs(v) > vmax
    if over.any():
        i, j = np.argwhere(over)[0]
        out.append(
            f"waypoints {idx[i]}-{idx[i + 1]}: {JOINTS[j]} at {abs(v[i, j]):.3f} rad/s "
            f"above its limit {vlim[j]:.3f} rad/s"
        )
    vz = np.vstack([np.zeros((1, 14)), v, np.zeros((1, 14))])
    half = np.concatenate([[dtk[0]], dtk[:-1] + dtk[1:], [dtk[-1]]]) / 2.0
    a = np.diff(vz, axis=0) / half[:, None]
    amax = alim * (1 + tol) + 1e-6
    over = np.abs(a) > amax
    if over.any():
        i, j = np.argwhere(over)[0]
        out.append(
            f"waypoint {idx[i]}: {JOINTS[j]} accelerates at {abs(a[i, j]):.3f} rad/s^2, "
            f"above its limit {alim[j]:.3f} rad/s^2"
        )
    return out


def _grip_violation(seg: dict, q: np.ndarray, t: np.ndarray, board: Board, tol: float) -> str:
    """The first waypoint whose inertial wrench the grips do not hold ('' if none)."""
    from forceplan.planner.config import load_defaults
    from forceplan.planner.model.geometry import pose_to_se3
    from forceplan.planner.model.robot import load_baxter
    from forceplan.planner.regrasp.timing import _GripCheck
    from forceplan.planner.stability.gravity import GravityStability

    holding = {"both": ("left", "right"), "none": ()}.get(seg["holding"], (seg["holding"],))
    grasps = seg.get("grasps") or {}
    if not holding or any(a not in grasps for a in holding):
        return ""
    keep = np.concatenate([[True], np.diff(t) > STAMP_TOL * 0.5])
    qk, tk = q[keep], t[keep]
    if len(qk) < 2:
        return ""
    idx = np.flatnonzero(keep)
    v = np.diff(qk, axis=0) / np.diff(tk)[:, None]
    vz = np.vstack([np.zeros((1, 14)), v, np.zeros((1, 14))])
    dtk = np.diff(tk)
    half = np.concatenate([[dtk[0]], dtk[:-1] + dtk[1:], [dtk[-1]]]) / 2.0
    qd = (vz[:-1] + vz[1:]) / 2.0
    qdd = np.diff(vz, axis=0) / half[:, None] / (1.0 + tol)
    gc = _GripCheck(
        load_baxter(),
        board,
        holding,
        {a: pose_to_se3(np.asarray(grasps[a]["pose_in_object"], dtype=float)) for a in holding},
    )
    gc.stab = GravityStability(gc.robot, board, load_defaults().wrench_box, reference=True)
    configs, w0, w1 = gc.wrenches(qk, qd / np.sqrt(1.0 + tol), qdd)
    held = gc.holds(configs, w0)
    ok = gc.holds(configs, w1) | ~held
    if ok.all():
        return ""
    i = int(np.flatnonzero(~ok)[0])
    return (
        f"waypoint {idx[i]}: the grips do not hold the board's weight and inertial wrench "
        "(too fast for the grasp wrench box)"
    )


def verify_timing(plan: dict[str, Any], board: Board | None = None) -> list[str]:
    """Every violated timing claim of a plan file's content (empty: none, or untimed).

    Args:
        plan: The plan file's content (``trajectories`` as the file gives them).
        board: The object, for the grip's wrench check (None: that check is skipped).

    Returns:
        One message per problem, naming the trajectory, segment and waypoint.
    """
    from forceplan.planner.regrasp.timing import TimingOptions, joint_limits

    opts = TimingOptions.defaults()
    vlim, alim = joint_limits(opts)
    errors: list[str] = []
    trajs = plan.get("trajectories") if isinstance(plan, dict) else None
    if not isinstance(trajs, list):
        return errors  # the plan's structure is the other checks' to report
    for ti, traj in enumerate(trajs):
        where = f"trajectories[{ti}]"
        try:
            segs = traj["segments"]
            ws = [w for s in segs for w in s["waypoints"]]
            timed = ["t" in w for w in ws]
            if not any(timed):
                if "duration_s" in traj:
                    errors.append(f"{where}: duration_s without waypoint times")
                continue
            if not all(timed):
                k = timed.index(False)
                errors.append(f"{where}: waypoint {k} (of the trajectory) has no t")
                continue
            t_all = np.array([float(w["t"]) for w in ws])
            if np.any(np.diff(t_all) < -STAMP_TOL) or t_all[0] < 0:
                k = int(np.argmax(np.diff(t_all) < -STAMP_TOL)) + 1
                errors.append(f"{where}: waypoint {k} (of the trajectory): t decreases")
                continue
            if "duration_s" in traj and abs(float(traj["duration_s"]) - t_all[-1]) > STAMP_TOL:
                errors.append(
                    f"{where}: duration_s {float(traj['duration_s']):.6f} s is not the last "
                    f"waypoint's t {t_all[-1]:.6f} s"
                )
            for si, seg in enumerate(segs):
                q = np.array(
                    [[float(w["joint_positions"][n]) for n in JOINTS] for w in seg["waypoints"]]
                )
                t = np.array([float(w["t"]) for w in seg["waypoints"]])
                errs = _segment_limits(q, t, vlim, alim, opts.verify_tolerance)
                if not errs and board is not None:
                    e = _grip_violation(seg, q, t, board, opts.verify_tolerance)
                    errs = [e] if e else []
                for e in errs:
                    errors.append(f"{where}.segments[{si}]: {e}")
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
            errors.append(f"{where}: unreadable for the timing check ({type(e).__name__}: {e})")
    return errors


__all__ = ["verify_timing"]
