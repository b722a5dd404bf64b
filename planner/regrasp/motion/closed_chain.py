"""Closed-chain motion (Sec. III-E: MotionPlan while both grippers hold the object).

The straight line of object poses is tried first, densified (1 cm / 0.03 rad) and
*tracked* by continuation IK (each state seeded by the previous, null-space joint-limit
avoidance), every tracked state checked again (joint limits, collisions, two-grip gravity
stability) and rejected if a joint jumps by more than 0.1 rad
(:meth:`ClosedChainMotion.closed_chain`). When the line cannot be tracked, CBiRRT plans in
both arms' joint space on the grasp-closure manifold (:func:`cbirrt`,
:mod:`forceplan.planner.regrasp.motion.closure`), so the chain may change IK branch and
reach release poses whose IK came from random restarts. The closed chain into the target
configuration q_t is planned backwards from q_t, so it ends exactly at q_t's joints. (OMPL
RRTConnect over the object pose, IK in every validity check, remains as the
``closed_chain_rrt`` option.)

CBiRRT (Berenson et al. 2009: the constrained bidirectional RRT of OpenRAVE, whose planners
the paper used): each extension step is projected onto the manifold by Newton steps with the
analytic Jacobian :func:`~forceplan.planner.regrasp.motion.closure.closure_jacobian`. Unlike
tracking a line of object poses by continuation IK, this moves through other branches of
either arm's inverse kinematics and around joint limits, and its goal can be any IK solution
at the release pose.

Why our own and not OMPL's constrained planning: with the constraint written in Python
(as the PyPI bindings require), OMPL's ``ProjectedStateSpace`` grew no tree on our
closed chains (its sampler clips projected samples back into the joint box, off the
manifold) and ``AtlasStateSpace`` grew about 2 states per second, against about 300 per
second here (measured on the same heavy-board queries).

The path found is densified to the waypoint resolution and each waypoint made exact
again with the left arm as leader
(:func:`~forceplan.planner.regrasp.motion.closure.follow_left`); every waypoint is checked
again.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import WAYPOINT_STEP_RAD, dls, interpolate_se3, se3_steps
from forceplan.planner.regrasp.motion.closure import follow_left, newton_project
from forceplan.planner.regrasp.motion.context import PlannerContext
from forceplan.planner.regrasp.motion.ompl import rrt_connect
from forceplan.planner.regrasp.types import State

log = logging.getLogger(__name__)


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


def _se3_line(A: pin.SE3, B: pin.SE3) -> list[pin.SE3]:
    """The straight line of poses from A to B, both included, within the waypoint steps."""
    n = se3_steps(A, B)
    return [interpolate_se3(A, B, k / n) for k in range(n + 1)]


class ClosedChainMotion(PlannerContext):
    """Both grippers hold the object: the closed chain between two object poses."""

    def closed_chain(
        self,
        q: dict[str, np.ndarray],
        X0: pin.SE3,
        X1: pin.SE3,
        g: dict[str, int],
        q_goal: dict[str, np.ndarray] | None = None,
    ) -> list[State] | None:
        """Both grippers hold grasps g; the object moves from X0 (joints q) to X1.

        Tried in turn: the tracked straight line, CBiRRT to ``q_goal`` (when given and
        ``cbirrt_checks`` > 0), OMPL over the object pose (``closed_chain_rrt``).
        ``q_goal`` (an IK solution at X1) is a second seed of the planner's IK.
        """
        o = self.options
        if se3_steps(X0, X1) <= 1 and np.allclose(X0.homogeneous, X1.homogeneous):
            return [(q, X0)]
        res = self._track_closed_chain(q, _se3_line(X0, X1), g)
        if res is None and q_goal is not None and o.cbirrt_checks > 0:
            res = self._closed_chain_cbirrt(q, X0, q_goal, X1, g)
        if res is not None or not o.closed_chain_rrt:
            return res
        return self._closed_chain_rrt(q, X0, X1, g, q_goal)

    def _closed_chain_step(
        self, prev: dict[str, np.ndarray], X: pin.SE3, g: dict[str, int]
    ) -> tuple[dict | None, str]:
        """Both arms' seeded DLS from ``prev`` to grasps g on the object at X: the new joints,
        or None and why (IK fails, or a joint jumps by more than ``max_joint_jump``)."""
        o = self.options
        nq = {}
        for arm in ARMS:
            s = dls(
                self.kin[arm],
                prev[arm],
                (X * self.grasp_se3(g[arm])).homogeneous,
                40,
                limit_avoidance=o.limit_avoidance,
            )
            if s is None:
                return None, f"{arm} arm IK fails"
            if np.max(np.abs(s - prev[arm])) > o.max_joint_jump:
                return None, f"{arm} arm IK jumps"
            nq[arm] = s
        return nq, ""

    def _track_closed_chain(
        self, q: dict[str, np.ndarray], poses: list[pin.SE3], g: dict[str, int]
    ) -> list[State] | None:
        """The object poses tracked from the joints q at poses[0] by continuation IK, a step
        that fails bisected (up to 1/8), every state checked; None when a step fails."""
        out: list[State] = [(q, poses[0])]
        for k, X in enumerate(poses[1:], 1):
            nq, why = self._closed_chain_step(out[-1][0], X, g)
            if nq is None:
                # near a singularity the joints move fast: bisect the step (up to 1/8)
                A = out[-1][1]
                for parts in (2, 4, 8):
                    sub: list[State] = []
                    cur = out[-1][0]
                    for j in range(1, parts + 1):
                        Z = interpolate_se3(A, X, j / parts)
                        cur, why = self._closed_chain_step(cur, Z, g)
                        if cur is None or not self.valid(cur, Z, g):
                            break
                        sub.append((cur, Z))
                    if len(sub) == parts:
                        break
                else:
                    log.debug("closed chain: %s at step %d/%d", why, k, len(poses) - 1)
                    return None
                out.extend(sub[:-1])
                nq = sub[-1][0]
            if not self.valid(nq, X, g):
                log.debug(
                    "closed chain: invalid at step %d/%d (%s)",
                    k,
                    len(poses) - 1,
                    self.checker.collision(nq["left"], nq["right"], X, frozenset(g)) or "unstable",
                )
                return None
            out.append((nq, X))
        return out

    def _closed_chain_rrt(
        self,
        q: dict[str, np.ndarray],
        X0: pin.SE3,
        X1: pin.SE3,
        g: dict[str, int],
        q_goal: dict[str, np.ndarray] | None,
    ) -> list[State] | None:
        """Closed chain by OMPL RRTConnect over the object pose (position, rotation vector
        relative to X0), IK from the seeds q and ``q_goal`` in every validity check, the
        path found then tracked (:meth:`_track_closed_chain`)."""
        o = self.options
        self._check_time()
        R0 = X0.rotation

        def to_pose(v: np.ndarray) -> pin.SE3:
            return pin.SE3(R0 @ pin.exp3(v[3:]), v[:3].copy())

        def ok(v: np.ndarray) -> bool:
            X = to_pose(v)
            for seed in seeds:
                nq = {}
                for arm in ARMS:
                    s = dls(self.kin[arm], seed[arm], (X * self.grasp_se3(g[arm])).homogeneous, 60)
                    if s is None:
                        break
                    nq[arm] = s
                if len(nq) == 2 and self.valid(nq, X, g):
                    return True
            return False

        seeds = [q] if q_goal is None else [q, q_goal]

        lo = np.concatenate([o.workspace_lo, -np.pi * np.ones(3)])
        hi = np.concatenate([o.workspace_hi, np.pi * np.ones(3)])
        v0 = np.concatenate([X0.translation, np.zeros(3)])
        v1 = np.concatenate([X1.translation, pin.log3(R0.T @ X1.rotation)])
        lo, hi = np.minimum(lo, np.minimum(v0, v1)), np.maximum(hi, np.maximum(v0, v1))
        if not ok(v0) or not ok(v1):
            return None
        t = max(0.05, self._time_left())
        path = rrt_connect(lo, hi, v0, v1, ok, t, 0.02, o.rrt_checks)
        if path is None:
            return None
        poses: list[pin.SE3] = [X0]
        for a, b in zip(path[:-1], path[1:], strict=True):
            A, B = to_pose(a), to_pose(b)
            poses.extend(_se3_line(A, B)[1:])
        return self._track_closed_chain(q, poses, g)

    def _closed_chain_cbirrt(
        self,
        q: dict[str, np.ndarray],
        X0: pin.SE3,
        q_goal: dict[str, np.ndarray],
        X1: pin.SE3,
        g: dict[str, int],
    ) -> list[State] | None:
        """Closed chain from (q, X0) to the joints q_goal at X1 by CBiRRT in joint space
        (:func:`cbirrt`); every waypoint re-checked."""
        o = self.options
        GL = self.grasp_se3(g["left"])
        GLi = GL.inverse()
        C = (GLi * self.grasp_se3(g["right"])).homogeneous
        kl, kr = self.kin["left"], self.kin["right"]

        def state(x: np.ndarray) -> State:
            return {"left": x[:7], "right": x[7:]}, pin.SE3(kl.pose(x[:7])) * GLi

        def ok(x: np.ndarray) -> bool:
            s, X = state(x)
            return self.valid(s, X, g)

        start = np.concatenate([q["left"], q["right"]])
        goal = np.concatenate([q_goal["left"], q_goal["right"]])
        path = cbirrt(
            kl, kr, C, start, goal, ok, self.rng, CBiRRTOptions(max_checks=o.cbirrt_checks)
        )
        if path is None:
            return None
        return self._dense_closed_chain(q, X0, path, q_goal, X1, g, "cbirrt")

    def _dense_closed_chain(
        self,
        q: dict[str, np.ndarray],
        X0: pin.SE3,
        path: list[np.ndarray],
        q_goal: dict[str, np.ndarray],
        X1: pin.SE3,
        g: dict[str, int],
        label: str,
    ) -> list[State] | None:
        """A joint path [left (7), right (7)] near the closure manifold from q to q_goal,
        densified and made exact with the left arm leading
        (:func:`~forceplan.planner.regrasp.motion.closure.follow_left`), every waypoint checked."""
        GLi = self.grasp_se3(g["left"]).inverse()
        C = (GLi * self.grasp_se3(g["right"])).homogeneous
        kl, kr = self.kin["left"], self.kin["right"]
        dense = follow_left(kl, kr, C, path, WAYPOINT_STEP_RAD, self.options.max_joint_jump)
        if dense is None:
            log.debug("closed chain (%s): the right arm cannot follow", label)
            return None
        out: list[State] = [(q, X0)]
        for x in dense[1:-1]:
            s = {"left": x[:7], "right": x[7:]}
            X = pin.SE3(kl.pose(x[:7])) * GLi
            if not self.valid(s, X, g):
                log.debug("closed chain (%s): a densified waypoint is invalid", label)
                return None
            out.append((s, X))
        out.append(({a: q_goal[a].copy() for a in ARMS}, X1))
        return out
