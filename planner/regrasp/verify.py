"""Independent checks of a plan's ``trajectories``, not using the planner's code paths.

Indexing. ``from``/``to`` index the chain Q = (q_0, q_1 … q_p): q_0 is the start
(the task's ``start`` joints over :data:`forceplan.planner.regrasp.common.SIDE_POSTURE`, no
gripper on the board, the object at the task's pose) and q_k for k >= 1 is
``configurations[k - 1]``. Without a task ``start`` the chain begins at q_1 (the
board is already held there) and index 0 is out of range.

Structure (cheap, checked first; a trajectory that fails it is not interpolated):

* ``from``/``to`` are integers with ``to == from + 1`` inside the chain; with
  ``complete=True`` the trajectories are in increasing order without duplicates
  and every step whose two ends differ (grasps or joints; the start always
  differs from q_1) has one, so a plan missing its first, last or any middle
  regrasp is refused;
* each segment's ``holding`` is ``none``, ``left``, ``right`` or ``both``, its
  ``grasps`` are exactly the holding arms', its ``free_grasps`` only free arms',
  and every pose has a unit quaternion (within :data:`QUAT_TOL`);
* continuity, within :data:`EXACT_TOL`: the first waypoint is the ``from`` end's
  joints and object pose, each segment starts where the previous ended, the last
  waypoint is the ``to`` configuration's joints and ``object_pose``;
* grasps: a gripper holding in two consecutive segments keeps its grasp; the
  first segment's holders hold with the ``from`` configuration's grasps and the
  last segment's with the ``to`` configuration's; a free gripper's
  ``free_grasps`` (where its fingers may touch the board) are only the grasp it
  last held and the grasp it holds next;
* ``holding: "none"`` (the board held at its pose by someone else) only in the
  trajectory from the start, before any gripper holds, with the object at the
  task's pose throughout.

Motion (dense): every segment is interpolated between consecutive waypoints
(joints on a straight line, the object pose straight in position and geodesic
in rotation) so that between checked states no joint moves more than
``resolution`` [rad], the object no more than ``resolution_m`` [m] nor turns more
than ``resolution`` [rad], and each state is checked for

* joint limits (URDF);
* collisions (robot self-collision without the SRDF's disabled pairs, robot vs
  board, robot and board vs the scene of configs/scene.yaml); the fingers of a
  holding gripper, and of a free gripper on the approach line of one of the
  segment's ``free_grasps`` (:func:`forceplan.planner.model.collision.in_approach_corridor`),
  may touch the board;
* the rigid grasp: each holding gripper at its ``pose_in_object`` on the
  object, within ``grasp_tol_m`` / ``grasp_tol_rad``;
* gravity stability under the holding grasp(s) (Eq. 1 with the weight only;
  two grips: ``scipy.optimize.linprog`` reference where the certificate fails).
  ``holding: "none"`` is not checked for stability.

The spacing of the waypoints themselves is not limited: the interpolation checks
the straight lines between them whatever their length, which is what a
controller executes.
"""

from __future__ import annotations

import hashlib
import itertools
import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from forceplan.planner.model.collision import collision_checker, in_approach_corridor
from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.model.robot import ARM_JOINTS, ARMS, load_baxter
from forceplan.planner.plan_types import Plan
from forceplan.planner.regrasp.common import (
    APPROACH_DEPTH_M,
    FINE_STEP_RAD,
    SIDE_POSTURE,
    interpolate_se3,
)
from forceplan.planner.stability.gravity import GravityStability
from forceplan.planner.stability.lp import Grip
from forceplan.planner.task import Task, task_from_dict

log = logging.getLogger(__name__)

#: Default interpolation resolution of :func:`verify_trajectories` [rad].
RESOLUTION_RAD = FINE_STEP_RAD
#: Default interpolation resolution of the object's translation [m].
RESOLUTION_M = 0.01
#: Tolerance of "equal" joints [rad], positions [m] and rotation matrix entries.
EXACT_TOL = 1e-9
#: Largest deviation of a pose quaternion's norm from 1.
QUAT_TOL = 1e-6
HOLDINGS = ("none", "left", "right", "both")


@dataclass(frozen=True)
class _End:
    """One element q_k of the chain.

    Attributes:
        label: How messages name it (``start`` or ``configuration i``).
        q: arm -> joints. Shape (7,) [rad].
        grasps: arm -> grasp in the object frame (empty at the start).
        X: Object pose in ``base``.
    """

    label: str
    q: dict[str, np.ndarray]
    grasps: dict[str, pin.SE3]
    X: pin.SE3


@dataclass(frozen=True)
class _Seg:
    """A segment that passed the structural checks.

    Attributes:
        grasps: arm -> held grasp in the object frame (the holding arms).
        free: arm -> grasps a free gripper leaves or approaches.
        qs: Per waypoint, arm -> joints. Shape (7,) [rad].
        Xs: Per waypoint, the object pose.
    """

    grasps: dict[str, pin.SE3]
    free: dict[str, list[pin.SE3]]
    qs: list[dict[str, np.ndarray]]
    Xs: list[pin.SE3]


def start_joints(task: Task) -> dict[str, np.ndarray] | None:
    """q_0: the task's ``start`` over the side posture, or None when the task has no start.

    Returns:
        arm -> joints. Shape (7,) [rad].
    """
    if task.start is None:
        return None
    q = {a: np.array(v, dtype=float) for a, v in SIDE_POSTURE.items()}
    for a in ARMS:
        for j, n in enumerate(ARM_JOINTS[a]):
            if n in task.start:
                q[a][j] = float(task.start[n])
    return q


def _is_num(x: Any) -> bool:
    """A finite real number (not a bool)."""
    if type(x) is float:  # what a plan file's numbers mostly are
        return math.isfinite(x)
    if not isinstance(x, (int, float, np.integer, np.floating)) or isinstance(x, (bool, np.bool_)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:  # an int too large for a float
        return False


def _pose(v: Any) -> tuple[pin.SE3 | None, str]:
    """A [x y z qx qy qz qw] list as SE3, or (None, why)."""
    if not isinstance(v, (list, tuple)) or len(v) != 7 or not all(_is_num(x) for x in v):
        return None, "expected 7 finite numbers"
    qn = float(np.linalg.norm(v[3:]))
    if abs(qn - 1.0) > QUAT_TOL:
        return None, f"quaternion norm {qn:.6f} is not 1"
    return pose_to_se3(v), ""


def _grasp(g: Any) -> tuple[pin.SE3 | None, str]:
    """A ``{"pose_in_object": [...]}`` as SE3, or (None, why)."""
    if not isinstance(g, dict) or "pose_in_object" not in g:
        return None, "expected {pose_in_object: [7 numbers]}"
    return _pose(g["pose_in_object"])


def _joints(d: Any) -> dict[str, np.ndarray] | None:
    """arm -> joints (shape (7,) [rad]) from {joint name: angle}, or None if one is missing."""
    if not isinstance(d, dict):
        return None
    out = {}
    for a in ARMS:
        v = [d.get(n) for n in ARM_JOINTS[a]]
        if not all(_is_num(x) for x in v):
            return None
        out[a] = np.array(v, dtype=float)
    return out


def _dq(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> float:
    """Largest joint difference of two states [rad]."""
    return max(float(np.max(np.abs(a[x] - b[x]))) for x in ARMS)


def _same_se3(a: pin.SE3, b: pin.SE3) -> bool:
    return bool(
        np.max(np.abs(a.translation - b.translation)) <= EXACT_TOL
        and np.max(np.abs(a.rotation - b.rotation)) <= EXACT_TOL
    )


def _ends(plan: dict, task: Task) -> tuple[dict[int, _End], list[str]]:
    """The chain's elements that parse, by index, and messages for the plan's ``start``."""
    msgs: list[str] = []
    X0 = pose_to_se3(np.array(task.pose))
    ends: dict[int, _End] = {}
    q0 = start_joints(task)
    if q0 is not None:
        ends[0] = _End("start", q0, {}, X0)
        if "start" in plan:
            ps = _joints(plan["start"])
            if ps is None or _dq(ps, q0) > EXACT_TOL:
                msgs.append("start: the plan's start joints are not the task's start")
    elif "start" in plan:
        msgs.append("start: the plan has start joints but its task has no start")
    confs = plan.get("configurations")
    for i, c in enumerate(confs if isinstance(confs, list) else []):
        if not isinstance(c, dict):
            continue
        q = _joints(c.get("joint_positions"))
        X, _ = _pose(c.get("object_pose"))
        gs = c.get("grasps") if isinstance(c.get("grasps"), dict) else {}
        grasps = {a: _grasp(gs.get(a))[0] for a in ARMS}
        if q is None or X is None or any(g is None for g in grasps.values()):
            continue  # the configuration checks name it
        ends[i + 1] = _End(f"configuration {i}", q, grasps, X)  # type: ignore[arg-type]
    return ends, msgs


def _differ(a: _End, b: _End) -> bool:
    """Whether a step from a to b moves anything (joints or grasps)."""
    if set(a.grasps) != set(b.grasps) or _dq(a.q, b.q) > EXACT_TOL:
        return True
    return any(not _same_se3(a.grasps[x], b.grasps[x]) for x in a.grasps)


def _chain(
    trajs: list, ends: dict[int, _End], first: int, last: int, complete: bool
) -> tuple[list[str], list[int]]:
    """Index checks of the trajectories.

    Returns:
        Messages, and the positions in ``trajs`` of the trajectories whose indices are valid.
    """
    msgs: list[str] = []
    ok: list[int] = []
    prev: tuple[int, int] | None = None  # (position, from) of the last valid trajectory
    covered: set[int] = set()
    for ti, tr in enumerate(trajs):
        if not isinstance(tr, dict):
            msgs.append(f"trajectory {ti}: expected an object with from, to, segments")
            continue
        a, b = tr.get("from"), tr.get("to")
        name = f"trajectory {ti} ({a!r}->{b!r})"
        if not all(isinstance(x, int) and not isinstance(x, bool) for x in (a, b)):
            msgs.append(f"{name}: from and to must be integers")
            continue
        if b != a + 1:
            msgs.append(f"{name}: not one step of the chain (to must be from + 1)")
            continue
        if a < first or b > last:
            msgs.append(
                f"{name}: outside the chain {first}..{last} "
                + ("(0 is the start)" if first == 0 else "(the task has no start: it begins at 1)")
            )
            continue
        if complete and prev is not None and a <= prev[1]:
            kind = "duplicates" if a == prev[1] else "comes after"
            msgs.append(f"{name}: {kind} trajectory {prev[0]} ({prev[1]}->{prev[1] + 1})")
            continue
        prev = (ti, a)
        covered.add(a)
        ok.append(ti)
    if complete:
        for k in range(first, last):
            if k in covered or k not in ends or k + 1 not in ends:
                continue
            if _differ(ends[k], ends[k + 1]):
                msgs.append(
                    f"missing trajectory {k}->{k + 1} ({ends[k].label} to {ends[k + 1].label})"
                )
    return msgs, ok


def _structure(
    name: str, tr: dict, start: _End, end: _End, X0: pin.SE3, from_start: bool
) -> tuple[list[str], list[_Seg]]:
    """Structural checks of one trajectory from ``start`` to ``end``.

    Returns:
        Messages, and the parsed segments (complete only when there are no messages).
    """
    msgs: list[str] = []
    segs_raw = tr.get("segments")
    if not isinstance(segs_raw, list) or not segs_raw:
        return [f"{name}: no segments"], []
    segs: list[_Seg] = []
    holdings: list[str] = []
    for si, seg in enumerate(segs_raw):
        where = f"{name} segment {si}"
        if not isinstance(seg, dict):
            msgs.append(f"{where}: expected an object")
            continue
        holding = seg.get("holding")
        if holding not in HOLDINGS:
            msgs.append(f"{where}: unknown holding {holding!r}")
            continue
        arms_h = [] if holding == "none" else list(ARMS) if holding == "both" else [holding]
        graw = seg.get("grasps", {})
        if not isinstance(graw, dict) or set(graw) != set(arms_h):
            given = sorted(graw) if isinstance(graw, dict) else graw
            msgs.append(f"{where}: holding {holding} but grasps given for {given}")
            continue
        grasps: dict[str, pin.SE3] = {}
        for a in arms_h:
            G, why = _grasp(graw[a])
            if G is None:
                msgs.append(f"{where}: {a} grasp: {why}")
            else:
                grasps[a] = G
        fraw = seg.get("free_grasps", {})
        free: dict[str, list[pin.SE3]] = {}
        if not isinstance(fraw, dict):
            msgs.append(f"{where}: free_grasps: expected {{arm: [grasps]}}")
            fraw = {}
        for a, gs in fraw.items():
            if a not in ARMS or a in arms_h:
                msgs.append(f"{where}: free_grasps for {a!r}, which is not a free arm")
                continue
            if not isinstance(gs, list):
                msgs.append(f"{where}: free_grasps.{a}: expected a list of grasps")
                continue
            free[a] = []
            for g in gs:
                G, why = _grasp(g)
                if G is None:
                    msgs.append(f"{where}: free_grasps.{a}: {why}")
                else:
                    free[a].append(G)
        wraw = seg.get("waypoints")
        if not isinstance(wraw, list) or not wraw:
            msgs.append(f"{where}: no waypoints")
            continue
        qs: list[dict[str, np.ndarray]] = []
        Xs: list[pin.SE3] = []
        for wi, w in enumerate(wraw):
            q = _joints(w.get("joint_positions")) if isinstance(w, dict) else None
            X, why = _pose(w.get("object_pose")) if isinstance(w, dict) else (None, "")
            if q is None:
                msgs.append(f"{where} waypoint {wi}: joint_positions: expected the 14 arm joints")
            elif X is None:
                msgs.append(f"{where} waypoint {wi}: object_pose: {why}")
            else:
                qs.append(q)
                Xs.append(X)
        if len(qs) != len(wraw):
            continue
        segs.append(_Seg(grasps, free, qs, Xs))
        holdings.append(holding)
    if msgs:
        return msgs, segs
    # continuity
    prev_q, prev_X, prev_label = start.q, start.X, f"{start.label}'s"
    for si, s in enumerate(segs):
        where = f"{name} segment {si} waypoint 0"
        if _dq(s.qs[0], prev_q) > EXACT_TOL:
            msgs.append(f"{where}: joints are not {prev_label} end")
        if not _same_se3(s.Xs[0], prev_X):
            msgs.append(f"{where}: object pose is not {prev_label} end")
        prev_q, prev_X, prev_label = s.qs[-1], s.Xs[-1], f"segment {si}'s"
    where = f"{name} segment {len(segs) - 1} waypoint {len(segs[-1].qs) - 1}"
    if _dq(segs[-1].qs[-1], end.q) > EXACT_TOL:
        msgs.append(f"{where}: does not end at {end.label}'s joints")
    if not _same_se3(segs[-1].Xs[-1], end.X):
        msgs.append(f"{where}: does not end at {end.label}'s object_pose")
    # who holds the board
    held = False
    for si, (h, s) in enumerate(zip(holdings, segs, strict=True)):
        where = f"{name} segment {si}"
        if h == "none":
            if not from_start or held:
                msgs.append(
                    f"{where}: holding none (board held externally) is only allowed from the "
                    "start, before the first grasp"
                )
            elif any(not _same_se3(X, X0) for X in s.Xs):
                msgs.append(f"{where}: nobody holds the board but it leaves the task's pose")
        held = held or h != "none"
    if from_start and holdings[0] != "none":
        msgs.append(f"{name} segment 0: the start has no gripper on the board but it holds")
    for a in ARMS:
        # the grasp this arm last held (None: not on the board) and, per segment, the next
        last = start.grasps.get(a)
        nxt: list[pin.SE3 | None] = [None] * len(segs)
        upcoming = end.grasps.get(a)
        for si in range(len(segs) - 1, -1, -1):
            nxt[si] = upcoming
            if a in segs[si].grasps:
                upcoming = segs[si].grasps[a]
        for si, s in enumerate(segs):
            where = f"{name} segment {si}"
            if a in s.grasps:
                G = s.grasps[a]
                if si == 0 and a in start.grasps and not _same_se3(G, start.grasps[a]):
                    msgs.append(f"{where}: {a} holds with a grasp other than {start.label}'s")
                elif si > 0 and a in segs[si - 1].grasps and not _same_se3(G, last):
                    msgs.append(f"{where}: {a} grasp changes while it holds")
                if si == len(segs) - 1 and not _same_se3(G, end.grasps[a]):
                    msgs.append(f"{where}: {a} holds with a grasp other than {end.label}'s")
                last = G
            else:
                allowed = [g for g in (last, nxt[si]) if g is not None]
                for G in s.free.get(a, []):
                    if not any(_same_se3(G, g) for g in allowed):
                        msgs.append(
                            f"{where}: free_grasps.{a} is neither the grasp it left nor the "
                            "one it takes next"
                        )
                        break
    return msgs, segs


def verify_trajectories(
    plan: Plan | dict,
    resolution: float = RESOLUTION_RAD,
    grasp_tol_m: float = 0.005,
    grasp_tol_rad: float = 0.05,
    approach_depth: float = APPROACH_DEPTH_M,
    max_messages: int = 50,
    *,
    task: Task | None = None,
    complete: bool = False,
    dense: bool = True,
    resolution_m: float = RESOLUTION_M,
) -> list[str]:
    """Check every trajectory of a plan; an empty list means all checks hold.

    Never raises on a plan whose fields have the wrong values: every problem is a message.

    Args:
        plan: The plan, or a plan file's raw dict (``task`` unless ``task`` is given,
            ``configurations``, ``trajectories``, optional ``start``), checked as given.
        resolution: Largest joint change, and object rotation, between checked states [rad].
        grasp_tol_m: Grasp position tolerance [m].
        grasp_tol_rad: Grasp orientation tolerance [rad].
        approach_depth: Length of a free gripper's approach corridor [m].
        max_messages: Stop after this many failures.
        task: The task to check against (default: the plan's own ``task``).
        complete: Also require the trajectories to form the whole chain from the start
            (or q_1) to the last configuration, in order, one per step that moves.
        dense: Interpolate and check the motion (False: the structural checks only).
        resolution_m: Largest object translation between checked states [m].

    Returns:
        One message per failure, naming trajectory, segment, waypoint (and the
        interpolation fraction after it) and why. When any index check fails, only
        those messages (the motion is not interpolated).
    """
    from forceplan.planner.config import load_defaults

    if isinstance(plan, Plan):
        plan = plan.to_dict()
    if task is None:
        task = task_from_dict(plan["task"], "<plan.task>")
    trajs = plan.get("trajectories", [])
    if not isinstance(trajs, list):
        return ["trajectories: expected a list"]
    ends, msgs = _ends(plan, task)
    confs = plan.get("configurations")
    first = 0 if 0 in ends else 1
    last = len(confs) if isinstance(confs, list) else 0
    chain_msgs, ok = _chain(trajs, ends, first, last, complete)
    msgs += chain_msgs
    if msgs:
        return msgs[:max_messages]
    X0 = pose_to_se3(np.array(task.pose))
    todo: list[tuple[str, list[_Seg]]] = []
    for ti in ok:
        tr = trajs[ti]
        a, b = tr["from"], tr["to"]
        name = f"trajectory {ti} ({a}->{b})"
        if a not in ends or b not in ends:
            msgs.append(f"{name}: an end configuration is malformed")
            continue
        smsgs, segs = _structure(name, tr, ends[a], ends[b], X0, a == 0)
        msgs += smsgs
        if not smsgs:
            todo.append((name, segs))
    if msgs or not dense:
        return msgs[:max_messages]

    robot = load_baxter()
    checker = collision_checker(robot, task.board.shape, tuple(task.board.size))
    box = load_defaults().wrench_box
    stab = GravityStability(robot, task.board, box, reference=True)
    bd = task.board
    # what a state's verdict depends on besides the state: the board, the box, the tolerances
    ctx = repr(
        (bd.shape, tuple(bd.size), bd.mass, tuple(bd.com), box.lower.tobytes(), box.upper.tobytes())
        + (approach_depth, grasp_tol_m, grasp_tol_rad)
    ).encode()
    lo = {a: robot.arms[a].lower for a in ARMS}
    hi = {a: robot.arms[a].upper for a in ARMS}
    lo14 = np.concatenate([lo[a] for a in ARMS])
    hi14 = np.concatenate([hi[a] for a in ARMS])
    for name, segs in todo:
        for si, seg in enumerate(segs):
            qs, Xs = seg.qs, seg.Xs
            seg_key = _segment_id(ctx + _segment_key(seg))
            whole = _motion_key(seg_key, seg, resolution, resolution_m)
            if whole in _PASSED:
                continue  # this very motion, checked state by state before, passed
            n_msgs = len(msgs)
            Q = np.array([np.concatenate([q["left"], q["right"]]) for q in qs])  # (N, 14)
            inside = np.all((Q >= lo14 - 1e-9) & (Q <= hi14 + 1e-9), axis=1).tolist()
            # the largest joint change of each waypoint interval [rad]
            dqs = np.max(np.abs(np.diff(Q, axis=0)), axis=1).tolist() if len(Q) > 1 else []
            # the states of each waypoint interval: (t, joints, pose, memo key)
            intervals: list[list[tuple[float, dict[str, np.ndarray], pin.SE3, bytes]]] = []
            for wi in range(len(qs)):
                steps = [(0.0, qs[wi], Xs[wi])] if inside[wi] else []
                if inside[wi] and wi + 1 < len(qs) and inside[wi + 1]:
                    d = dqs[wi]
                    A, B = Xs[wi], Xs[wi + 1]
                    dp = float(np.linalg.norm(B.translation - A.translation))
                    dr = float(np.linalg.norm(pin.log3(A.rotation.T @ B.rotation)))
                    n = max(
                        1, int(np.ceil(max(d / resolution, dr / resolution, dp / resolution_m)))
                    )
                    for k in range(1, n):
                        t = k / n
                        steps.append(
                            (
                                t,
                                {a: (1 - t) * qs[wi][a] + t * qs[wi + 1][a] for a in ARMS},
                                interpolate_se3(A, B, t),
                            )
                        )
                intervals.append(
                    [
                        (
                            t,
                            q,
                            X,
                            seg_key
                            + q["left"].tobytes()
                            + q["right"].tobytes()
                            + X.homogeneous.tobytes(),
                        )
                        for t, q, X in steps
                    ]
                )
            unseen = {k: (q, X) for iv in intervals for _, q, X, k in iv if k not in _VERDICTS}
            if unseen:
                verdicts = _check_states(
                    robot,
                    checker,
                    stab,
                    list(unseen.values()),
                    seg.grasps,
                    seg.free,
                    approach_depth,
                    grasp_tol_m,
                    grasp_tol_rad,
                )
                _VERDICTS.update(zip(unseen, verdicts, strict=True))
            for wi, iv in enumerate(intervals):
                where = f"{name} segment {si} waypoint {wi}"
                for a in ARMS:
                    bad = np.flatnonzero((qs[wi][a] < lo[a] - 1e-9) | (qs[wi][a] > hi[a] + 1e-9))
                    for j in bad:
                        msgs.append(
                            f"{where}: joint {robot.arms[a].joint_names[j]} = {qs[wi][a][j]:.4f} rad "
                            f"outside [{lo[a][j]:.4f}, {hi[a][j]:.4f}]"
                        )
                for t, _, _, key in iv:
                    why = _VERDICTS[key]
                    if why:
                        at = where if t == 0 else f"{where} (+{t:.2f} towards waypoint {wi + 1})"
                        msgs.append(f"{at}: {why}")
                        break  # one message per waypoint interval
                if len(msgs) >= max_messages:
                    return msgs[:max_messages]
            if len(msgs) == n_msgs:
                _PASSED.add(whole)
    return msgs


#: Verdicts of :func:`_check_states` already computed in this process, by everything they
#: depend on: the board, the box, the tolerances, the segment's grasps and corridors (all
#: interned as the segment's id in ``_SEGMENTS``), and the state's joints and pose. A plan
#: verified while it is planned, one regrasp at a time, and again whole at the end checks
#: the same states: the second time they are looked up, not recomputed (the same pure
#: function of the same inputs). About 300 bytes an entry: at most ``_VERDICTS_MAX``
#: entries (about 20 MB), then cleared with the ids.
_VERDICTS: dict[bytes, str | None] = {}
_SEGMENTS: dict[bytes, bytes] = {}
#: Digests (:func:`_motion_key`) of the segments whose every interpolated state passed:
#: the plan verified whole at the end skips the motions verified one regrasp at a time
#: (the same states, so the same verdicts; without it, the look-ups of their states cost
#: about a third of checking them). Cleared with the ids it contains.
_PASSED: set[bytes] = set()
_SEGMENT_IDS = itertools.count()
_VERDICTS_MAX = 60_000


def _segment_id(full_key: bytes) -> bytes:
    """A short id (8 bytes) of a segment's full key, the same for the same key while the
    memo lives; clears the memo (verdicts, ids and passed motions together) when it is
    full."""
    if len(_VERDICTS) >= _VERDICTS_MAX or len(_PASSED) >= _VERDICTS_MAX:
        _VERDICTS.clear()
        _SEGMENTS.clear()
        _PASSED.clear()
    sid = _SEGMENTS.get(full_key)
    if sid is None:
        # never reused, also after a clear: a digest in ``_PASSED`` names one segment only
        sid = _SEGMENTS[full_key] = next(_SEGMENT_IDS).to_bytes(8, "little")
    return sid


def _motion_key(seg_id: bytes, seg: _Seg, resolution: float, resolution_m: float) -> bytes:
    """A digest (BLAKE2b, 32 bytes) of everything a segment's dense check depends on: its
    id (board, box, tolerances, grasps, corridors), the resolutions and every waypoint's
    joints and object pose."""
    h = hashlib.blake2b(seg_id, digest_size=32)
    h.update(np.array([resolution, resolution_m]).tobytes())
    for q, X in zip(seg.qs, seg.Xs, strict=True):
        h.update(q["left"].tobytes())
        h.update(q["right"].tobytes())
        h.update(X.homogeneous.tobytes())
    return h.digest()


def _segment_key(seg: _Seg) -> bytes:
    """The segment's holding grasps and free grippers' corridor grasps, as bytes."""
    parts = [b"grasps"]
    for a in sorted(seg.grasps):
        parts += [a.encode(), seg.grasps[a].homogeneous.tobytes()]
    parts.append(b"free")
    for a in sorted(seg.free):
        parts.append(a.encode())
        parts += [G.homogeneous.tobytes() for G in seg.free[a]]
    return b"|".join(parts)


def _check_states(
    robot,
    checker,
    stab: GravityStability,
    states: list[tuple[dict[str, np.ndarray], pin.SE3]],
    grasps: dict[str, pin.SE3],
    free: dict[str, list[pin.SE3]],
    depth: float,
    tol_m: float,
    tol_rad: float,
) -> list[str | None]:
    """Why each state of one segment fails (the first of grasp, collision, gravity), or None.

    Args:
        states: (arm -> joints (7,) [rad], object pose) of each state.
        grasps: The segment's holding grasps (the same at every state).
        free: The free grippers' corridor grasps.
        depth, tol_m, tol_rad: As :func:`verify_trajectories`' approach depth and tolerances.

    Returns:
        One verdict per state, in order. Gravity is checked for the states that pass the
        grasp and collision checks, all at once (:meth:`GravityStability.states`: the
        closed form of one grip, the certificate of two, then the reference LP of the
        states it leaves open).
    """
    out: list[str | None] = [None] * len(states)
    held: list[int] = []
    for i, (q, X) in enumerate(states):
        off = None
        for a, G in grasps.items():
            rel = (X * G).inverse() * robot.gripper_pose(a, q[a])
            dp = math.hypot(*rel.translation.tolist())
            dr = math.hypot(*pin.log3(rel.rotation).tolist())
            if dp > tol_m or dr > tol_rad:
                off = (
                    f"{a} gripper off its grasp by {dp * 1000:.1f} mm / {dr:.3f} rad "
                    f"(tolerance {tol_m * 1000:.1f} mm / {tol_rad:.3f} rad)"
                )
                break
        if off is not None:
            out[i] = off
            continue
        exempt = set(grasps)
        for a, gs in free.items():
            if a in exempt:
                continue
            gi = X.inverse() * robot.gripper_pose(a, q[a])
            if any(in_approach_corridor(gi, G, depth) for G in gs):
                exempt.add(a)
        c = checker.collision(q["left"], q["right"], X, frozenset(exempt))
        if c is not None:
            out[i] = f"collision {c}"
        elif grasps:
            held.append(i)
    if held:
        arms = list(grasps)
        configs = [
            [
                Grip(grasps[a], robot.gripper_jacobian(a, states[i][0][a]), robot.arms[a].effort)
                for a in arms
            ]
            for i in held
        ]
        w = np.array([stab.board.weight_wrench(states[i][1].rotation) for i in held])
        ok = stab.states(configs).holds(w)
        why = f"not stable against gravity under the {'+'.join(sorted(grasps))} grasp(s)"
        for i, o in zip(held, ok, strict=True):
            if not o:
                out[i] = why
    return out


__all__ = ["RESOLUTION_M", "RESOLUTION_RAD", "start_joints", "verify_trajectories"]
