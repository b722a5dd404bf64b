"""Self-motion: an arm moves through its redundancy (the 7th DOF) while its gripper stays.

Used where both grippers keep their grasps and the object stays (a regrasp that only
changes an arm's IK solution) and at the end of a tracked transfer.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import WAYPOINT_STEP_RAD, dls_batch
from forceplan.planner.regrasp.motion.context import PlannerContext
from forceplan.planner.regrasp.types import State


class SelfMotion(PlannerContext):
    """Joint motions that keep the grippers where they are."""

    def self_motion(
        self, start: State, target: State, grasps: dict[str, int]
    ) -> list[State] | None:
        """Both grippers keep their grasps and the object stays: each arm whose joints differ
        moves in turn through its self-motion (the 7th DOF) to the target joints.

        The joint line from start to target is projected onto the fixed gripper pose by
        seeded DLS, step by step (each step within ``max_joint_jump``), every state checked
        (limits, collisions, two-grip gravity stability). None when a step fails.
        """
        q, X = {a: start[0][a].copy() for a in ARMS}, start[1]
        states: list[State] = [({a: q[a].copy() for a in ARMS}, X)]
        for arm in ARMS:
            if float(np.max(np.abs(target[0][arm] - q[arm]))) < 1e-9:
                continue
            T = (X * self.grasp_se3(grasps[arm])).homogeneous

            def ok(x: np.ndarray, arm: str = arm, q: dict = q) -> bool:
                return self.valid({**q, arm: x}, X, grasps)

            path = self._projected_line(arm, q[arm], target[0][arm], T, ok)
            if path is None:
                return None
            for x in path[1:]:
                q = {**q, arm: x}
                states.append(({a: q[a].copy() for a in ARMS}, X))
        return states

    def _projected_line(
        self,
        arm: str,
        q_from: np.ndarray,
        q_to: np.ndarray,
        T: np.ndarray,
        ok: Callable[[np.ndarray], bool],
    ) -> list[np.ndarray] | None:
        """Self-motion of one arm whose gripper stays at T (4, 4): the joint line from q_from to
        q_to (both at T) projected onto the gripper pose by seeded DLS, step by step (each step
        within ``max_joint_jump``), every state checked by ``ok``. None when a step fails."""
        d = float(np.max(np.abs(q_to - q_from)))
        n = max(1, int(np.ceil(d / WAYPOINT_STEP_RAD)))
        # each step's DLS is seeded by its point of the joint line, not by the step before:
        # all of them are solved at once (dls_batch is dls vectorised)
        seeds = q_from + (q_to - q_from) * (np.arange(1, n)[:, None] / n)  # (n - 1, 7)
        inner, conv = dls_batch(self.kin[arm], seeds, np.repeat(T[None], n - 1, 0), 40)
        out = [q_from.copy()]
        for k in range(1, n + 1):
            nq = q_to.copy() if k == n else (inner[k - 1] if conv[k - 1] else None)
            if nq is None or np.max(np.abs(nq - out[-1])) > self.options.max_joint_jump:
                return None
            if not ok(nq):
                return None
            out.append(nq)
        return out
