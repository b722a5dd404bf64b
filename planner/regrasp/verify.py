"""Independent checks of a plan's ``trajectories`` (SPEC §3), not using the planner's code paths.

Every segment is interpolated between consecutive waypoints (joints on a
straight line, the object pose straight in position and geodesic in rotation)
so that no joint moves more than ``resolution`` [rad] between checked states,
and each state is checked for

* joint limits (URDF);
* collisions (robot self-collision without the SRDF's disabled pairs, robot vs
  board, robot and board vs the scene of configs/scene.yaml); the fingers of a
  holding gripper, and of a free gripper on the approach line of one of the
  segment's ``free_grasps`` (:func:`planner.regrasp.scene.in_approach_corridor`),
  may touch the board;
* the rigid grasp: each holding gripper at its ``pose_in_object`` on the
  object, within ``grasp_tol_m`` / ``grasp_tol_rad``;
* gravity stability under the holding grasp(s) (Eq. 1 with the weight only;
  two grips: ``scipy.optimize.linprog`` reference where the certificate fails).
  ``holding: "none"`` (the board held at its pose by someone else, before the
  first grasp) is not checked for stability.

Continuity is checked too: each segment starts where the previous ended, and
each trajectory ends at its target configuration's joints.
"""

from __future__ import annotations

import logging

import numpy as np
import pinocchio as pin

from planner.geometry import pose_to_se3
from planner.regrasp.common import (
    APPROACH_DEPTH_M,
    FINE_STEP_RAD,
    Stability,
    interpolate_se3,
    joints_arrays,
)
from planner.regrasp.scene import collision_checker, in_approach_corridor
from planner.robot import ARMS, load_baxter
from planner.task import task_from_dict

log = logging.getLogger(__name__)

#: Default interpolation resolution of :func:`verify_trajectories` [rad].
RESOLUTION_RAD = FINE_STEP_RAD


def verify_trajectories(
    plan: dict,
    resolution: float = RESOLUTION_RAD,
    grasp_tol_m: float = 0.005,
    grasp_tol_rad: float = 0.05,
    approach_depth: float = APPROACH_DEPTH_M,
    max_messages: int = 50,
) -> list[str]:
    """Check every trajectory of a plan dict; an empty list means all checks hold.

    Args:
        plan: SPEC §3 plan (``task``, ``configurations``, ``trajectories``).
        resolution: Largest joint change between checked states [rad].
        grasp_tol_m: Grasp position tolerance [m].
        grasp_tol_rad: Grasp orientation tolerance [rad].
        approach_depth: Length of a free gripper's approach corridor [m].
        max_messages: Stop after this many failures.

    Returns:
        One message per failure, naming trajectory, segment, waypoint (and the
        interpolation fraction after it) and why.
    """
    from planner.config import load_defaults

    robot = load_baxter()
    task = task_from_dict(plan["task"], "<plan.task>")
    checker = collision_checker(robot, task.board.shape, tuple(task.board.size))
    stab = Stability(robot, task.board, load_defaults().wrench_box, reference=True)
    lo = {a: robot.arms[a].lower for a in ARMS}
    hi = {a: robot.arms[a].upper for a in ARMS}
    msgs: list[str] = []
    confs = plan.get("configurations", [])
    prev_end: dict[str, np.ndarray] | None = None
    for ti, traj in enumerate(plan.get("trajectories", [])):
        name = f"trajectory {ti} ({traj.get('from')}->{traj.get('to')})"
        for si, seg in enumerate(traj.get("segments", [])):
            holding = seg.get("holding")
            arms_h = [] if holding == "none" else list(ARMS) if holding == "both" else [holding]
            if holding not in ("none", "both", "left", "right"):
                msgs.append(f"{name} segment {si}: unknown holding {holding!r}")
                continue
            grasps = {
                a: pose_to_se3(seg["grasps"][a]["pose_in_object"])
                for a in arms_h
                if a in seg.get("grasps", {})
            }
            if len(grasps) != len(arms_h):
                msgs.append(
                    f"{name} segment {si}: holding {holding} but grasps given for {sorted(grasps)}"
                )
                continue
            free = {
                a: [pose_to_se3(g["pose_in_object"]) for g in gs]
                for a, gs in seg.get("free_grasps", {}).items()
            }
            wps = seg.get("waypoints", [])
            try:
                qs = [joints_arrays(w["joint_positions"]) for w in wps]
                Xs = [pose_to_se3(w["object_pose"]) for w in wps]
            except (KeyError, TypeError, ValueError, IndexError) as e:
                msgs.append(f"{name} segment {si}: malformed waypoint ({e})")
                continue
            if not qs:
                msgs.append(f"{name} segment {si}: no waypoints")
                continue
            if (
                prev_end is not None
                and max(np.max(np.abs(qs[0][a] - prev_end[a])) for a in ARMS) > 1e-6
            ):
                msgs.append(
                    f"{name} segment {si} waypoint 0: does not start where the previous segment ended"
                )
            prev_end = qs[-1]
            for wi in range(len(qs)):
                where = f"{name} segment {si} waypoint {wi}"
                for a in ARMS:
                    bad = np.flatnonzero((qs[wi][a] < lo[a] - 1e-9) | (qs[wi][a] > hi[a] + 1e-9))
                    for j in bad:
                        msgs.append(
                            f"{where}: joint {robot.arms[a].joint_names[j]} = {qs[wi][a][j]:.4f} rad "
                            f"outside [{lo[a][j]:.4f}, {hi[a][j]:.4f}]"
                        )
                steps = [(0.0, qs[wi], Xs[wi])]
                if wi + 1 < len(qs):
                    d = max(np.max(np.abs(qs[wi + 1][a] - qs[wi][a])) for a in ARMS)
                    n = max(1, int(np.ceil(d / resolution)))
                    for k in range(1, n):
                        t = k / n
                        steps.append(
                            (
                                t,
                                {a: (1 - t) * qs[wi][a] + t * qs[wi + 1][a] for a in ARMS},
                                interpolate_se3(Xs[wi], Xs[wi + 1], t),
                            )
                        )
                for t, q, X in steps:
                    at = where if t == 0 else f"{where} (+{t:.2f} towards waypoint {wi + 1})"
                    why = _check_state(
                        robot,
                        checker,
                        stab,
                        q,
                        X,
                        grasps,
                        free,
                        approach_depth,
                        grasp_tol_m,
                        grasp_tol_rad,
                    )
                    if why:
                        msgs.append(f"{at}: {why}")
                        break  # one message per waypoint interval
                if len(msgs) >= max_messages:
                    return msgs
        to = traj.get("to")
        if isinstance(to, int) and 1 <= to <= len(confs) and prev_end is not None:
            want = joints_arrays(confs[to - 1]["joint_positions"])
            if max(np.max(np.abs(want[a] - prev_end[a])) for a in ARMS) > 1e-6:
                msgs.append(f"{name}: does not end at configuration {to - 1}'s joints")
    return msgs


def _check_state(
    robot,
    checker,
    stab: Stability,
    q: dict[str, np.ndarray],
    X: pin.SE3,
    grasps: dict[str, pin.SE3],
    free: dict[str, list[pin.SE3]],
    depth: float,
    tol_m: float,
    tol_rad: float,
) -> str | None:
    """Why a state fails (grasp, collision, gravity), or None."""
    for a, G in grasps.items():
        rel = (X * G).inverse() * robot.gripper_pose(a, q[a])
        dp = float(np.linalg.norm(rel.translation))
        dr = float(np.linalg.norm(pin.log3(rel.rotation)))
        if dp > tol_m or dr > tol_rad:
            return (
                f"{a} gripper off its grasp by {dp * 1000:.1f} mm / {dr:.3f} rad "
                f"(tolerance {tol_m * 1000:.1f} mm / {tol_rad:.3f} rad)"
            )
    exempt = set(grasps)
    for a, gs in free.items():
        if a in exempt:
            continue
        gi = X.inverse() * robot.gripper_pose(a, q[a])
        if any(in_approach_corridor(gi, G, depth) for G in gs):
            exempt.add(a)
    c = checker.collision(q["left"], q["right"], X, frozenset(exempt))
    if c is not None:
        return f"collision {c}"
    if grasps and not stab.stable(X, {a: (G, q[a]) for a, G in grasps.items()}):
        return f"not stable against gravity under the {'+'.join(sorted(grasps))} grasp(s)"
    return None
