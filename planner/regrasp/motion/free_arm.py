"""The free arm (Sec. III-E: MotionPlan of a gripper that holds nothing).

A free arm moves to or from a grasp: a straight retreat along the gripper's -z (approach
axis) by ``approach_depth`` from the old grasp (:meth:`FreeArmMotion.corridor`), OMPL
RRTConnect in its joint space between the two pre-grasp postures (:meth:`FreeArmMotion._rrt`,
also the holding arm's joint-space path of a transfer), and the straight approach into the
new grasp. Only on the retreat/approach lines may its fingers touch the board
(:func:`forceplan.planner.model.collision.in_approach_corridor`).

Every OMPL path is simplified (``simplifySolution``) and densified to the waypoint
resolution (:data:`forceplan.planner.regrasp.common.WAYPOINT_STEP_RAD`), and every emitted
waypoint is re-checked.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import pinocchio as pin

from forceplan.planner.regrasp.common import (
    FINE_STEP_RAD,
    WAYPOINT_STEP_RAD,
    dls,
    interpolate_se3,
    other,
)
from forceplan.planner.regrasp.motion.context import PlannerContext
from forceplan.planner.regrasp.motion.ompl import rrt_connect
from forceplan.planner.regrasp.motion.util import densify
from forceplan.planner.regrasp.types import State

log = logging.getLogger(__name__)


class FreeArmMotion(PlannerContext):
    """A gripper that holds nothing: its straight corridor out of (or into) a grasp, and its
    joint-space path between two postures."""

    def corridor(
        self, arm: str, q_grasp: np.ndarray, X: pin.SE3, g: int
    ) -> list[np.ndarray] | None:
        """Joint path from the grasp g (at q_grasp) straight back along -z by approach_depth."""
        G = X * self.grasp_se3(g)
        back = G * pin.SE3(np.eye(3), np.array([0.0, 0.0, -self.options.approach_depth]))
        n = max(1, int(np.ceil(self.options.approach_depth / 0.005)))
        qs = [np.asarray(q_grasp, dtype=float)]
        for k in range(1, n + 1):
            q = dls(self.kin[arm], qs[-1], interpolate_se3(G, back, k / n).homogeneous, 40)
            if q is None or np.max(np.abs(q - qs[-1])) > self.options.max_joint_jump:
                return None
            qs.append(q)
        return qs

    def _retreat(
        self, h: str, g: dict[str, int], q1: dict[str, np.ndarray], X1: pin.SE3
    ) -> list[State] | None:
        """The free gripper's straight retreat from its grasp g[f] at (q1, X1) while h holds
        the object alone: every state valid (the retreating fingers may touch the board).
        None when IK cannot track it or a state is invalid."""
        f = other(h)
        ret = self.corridor(f, q1[f], X1, g[f])
        if ret is None:
            return None
        states: list[State] = []
        for x in ret:
            s = {h: q1[h], f: x}
            if not self.valid(s, X1, {h: g[h]}, frozenset({f})):
                return None
            states.append((s, X1))
        return states

    def _rrt(
        self, arm: str, start: np.ndarray, goal: np.ndarray, valid, try_line: bool = True
    ) -> list[np.ndarray] | None:
        """Joint-space path of one arm: the straight line if valid (when ``try_line``), else
        OMPL RRTConnect."""
        if not valid(start) or not valid(goal):
            return None  # OMPL would spend its whole time limit on an invalid end
        if try_line and all(valid(x) for x in densify([start, goal], FINE_STEP_RAD)):
            return densify([start, goal], WAYPOINT_STEP_RAD)
        path = None
        for k in range(self.options.rrt_retries):
            self._check_time()
            t = max(0.05, self._time_left())
            t0 = time.perf_counter()
            path = rrt_connect(
                self.lower[arm],
                self.upper[arm],
                start,
                goal,
                valid,
                t,
                WAYPOINT_STEP_RAD,
                self.options.rrt_checks,
            )
            log.debug(
                "rrt %s try %d: %s in %.2f s",
                arm,
                k + 1,
                "solved" if path is not None else "no path",
                time.perf_counter() - t0,
            )
            if path is not None:
                break
        if path is None:
            return None
        if not all(valid(x) for x in densify(path, FINE_STEP_RAD)):
            return None
        return densify(path, WAYPOINT_STEP_RAD)

    def free_arm(
        self,
        arm: str,
        q: dict[str, np.ndarray],
        X: pin.SE3,
        holding: dict[str, int],
        g_from: int | None,
        q_goal: np.ndarray,
        g_to: int | None,
        gripping: frozenset[str] = frozenset(),
    ) -> list[State] | None:
        """The free arm from its posture (at grasp g_from, or free) to q_goal (at grasp g_to,
        or free).

        ``gripping``: other arms whose fingers are on the board (not holding it).
        """
        o = other(arm)
        ex = frozenset({arm}) | gripping

        def st(x: np.ndarray) -> dict[str, np.ndarray]:
            return {arm: x, o: q[o]}

        c1 = [q[arm]] if g_from is None else self.corridor(arm, q[arm], X, g_from)
        c2 = [q_goal] if g_to is None else self.corridor(arm, q_goal, X, g_to)
        if c1 is None or c2 is None:
            return None
        c2 = c2[::-1]
        for x in (*c1, *c2):
            if not self.valid(st(x), X, holding, ex):
                return None
        # the corridors' states were checked in full; the free arm alone moves in between
        mid = self._rrt(
            arm, c1[-1], c2[0], lambda x: self.valid(st(x), X, holding, gripping, moving=arm)
        )
        if mid is None:
            return None
        return [(st(x), X) for x in (*c1, *mid[1:-1], *c2)]
