"""Single-arm transfer (Sec. III-E: MotionPlan while one gripper holds the object alone).

The holding arm carries the object while the other has retreated; the object follows the
gripper; every state must be collision-free and stable against gravity under the single
grasp (exact closed form). Tried in turn: the straight joint line, the object's straight line
(or the level line) tracked by the holder's DLS with a final self-motion, and OMPL RRTConnect
in the holder's 7-D joint space.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from forceplan.planner.regrasp.common import (
    FINE_STEP_RAD,
    WAYPOINT_STEP_RAD,
    dls,
    interpolate_se3,
    level_path,
    other,
    se3_steps,
)
from forceplan.planner.regrasp.motion.context import PlannerContext
from forceplan.planner.regrasp.motion.util import densify
from forceplan.planner.regrasp.types import State

log = logging.getLogger(__name__)

#: A transfer is planned by RRTConnect in the holder's joint space only when the holder's
#: grip alone holds the board for at least this share of gravity directions: the share of
#: joint-space samples that hold is about that share, and the 0.4 kg board's grips hold for
#: 0.2-1.6% of them (the 0.1 kg board's for 3-25%), a band RRTConnect cannot follow (on
#: heavy random drilling, 14 failed transfers spent 11 s of one task's 120 s in it).
RRT_MIN_HOLDING_SHARE = 0.02


class TransferMotion(PlannerContext):
    """The holding arm carries the object alone."""

    def transfer(
        self, arm: str, q: dict[str, np.ndarray], g: int, q_goal: np.ndarray
    ) -> list[State] | None:
        """The holding arm carries the object (single grasp g) from q[arm] to q_goal.

        Tried in turn: the straight joint line; the object's straight line tracked by the
        holder's DLS, then the holder's self-motion (gripper fixed) to q_goal; the same along
        the level line; OMPL RRTConnect in the holder's joint space (only where the grip
        holds the board for a fair share of gravity directions, see
        :data:`RRT_MIN_HOLDING_SHARE`). Every state is checked (limits, collisions,
        stability under g alone)."""
        o = other(arm)
        G = self.grasp_se3(g)
        Ginv = G.inverse()

        def state(x: np.ndarray) -> State:
            return {arm: x, o: q[o]}, self.robot.gripper_pose(arm, x) * Ginv

        def ok(x: np.ndarray) -> bool:
            s, X = state(x)
            return self.valid(s, X, {arm: g})

        if ok(q_goal) and all(ok(x) for x in densify([q[arm], q_goal], FINE_STEP_RAD)[1:]):
            return [state(x) for x in densify([q[arm], q_goal], WAYPOINT_STEP_RAD)]
        path = None
        for level in (False, True):
            path = self._tracked_transfer(arm, q, g, q_goal, ok, level)
            if path is not None and not all(ok(x) for x in densify(path, FINE_STEP_RAD)):
                # tracked states are up to max_joint_jump apart: what lies between them must
                # hold too (the free gripper waits a few cm from the moving board)
                path = None
            if path is not None:
                log.debug("transfer: along the %s line", "level" if level else "straight")
                break
        if path is None and self.holding_share(g) >= RRT_MIN_HOLDING_SHARE:
            path = self._rrt(arm, q[arm], q_goal, ok, try_line=False)
            if path is not None:
                log.debug("transfer: by RRTConnect")
        return None if path is None else [state(x) for x in path]

    def _tracked_transfer(
        self,
        arm: str,
        q: dict[str, np.ndarray],
        g: int,
        q_goal: np.ndarray,
        ok: Callable[[np.ndarray], bool],
        level: bool = False,
    ) -> list[np.ndarray] | None:
        """The object's straight line from the holder's pose at q[arm] to its pose at q_goal,
        tracked by seeded DLS (steps within ``max_joint_jump``), then the self-motion to
        q_goal; the holder's joints along the way, or None.

        With ``level``, the line is :func:`~forceplan.planner.regrasp.common.interpolate_level`
        of the holder's gripper poses instead (gravity's direction in the grip frame on the great
        circle between its ends, the yaw about the vertical apart): a heavy board held alone
        stays held on the way where the straight line in SE(3) tilts it out."""
        G = self.grasp_se3(g)
        Ginv = G.inverse()
        W1 = self.robot.gripper_pose(arm, q[arm])
        W2 = self.robot.gripper_pose(arm, q_goal)
        X1, X2 = W1 * Ginv, W2 * Ginv
        if level:
            line = level_path(W1, W2)
        else:
            n = se3_steps(X1, X2)
            line = (interpolate_se3(X1, X2, k / n) * G for k in range(1, n + 1))
        out = [np.asarray(q[arm], dtype=float).copy()]
        if not np.allclose(X1.homogeneous, X2.homogeneous, atol=1e-9):
            for W in line:
                T = W.homogeneous
                nq = dls(
                    self.kin[arm], out[-1], T, 40, limit_avoidance=self.options.limit_avoidance
                )
                if nq is None or np.max(np.abs(nq - out[-1])) > self.options.max_joint_jump:
                    return None
                if not ok(nq):
                    return None
                out.append(nq)
        rest = self._projected_line(arm, out[-1], q_goal, (X2 * G).homogeneous, ok)
        return None if rest is None else out + rest[1:]
