"""The regrasp planner's shared state and its state checks (joint limits, collisions,
gravity stability) and budgets; the base of every motion primitive and layer.

:class:`PlannerContext` holds what the primitives share: the robot and its arm kinematics,
the board, the grasps, the collision checker, the gravity stability check, the one random
generator, the options and the time and check budgets. The primitives (the modules of
:mod:`forceplan.planner.regrasp.motion`), SampleIntersection
(:mod:`forceplan.planner.regrasp.intersection`) and Connect
(:mod:`forceplan.planner.regrasp.connect`) are mixins on it, which call one another through
``self``; :class:`forceplan.planner.regrasp.connect.RegraspPlanner` composes them all.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from forceplan.planner.errors import PlanningTimeout
from forceplan.planner.model.board import Board
from forceplan.planner.model.collision import CollisionChecker
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.model.ik import ArmKinematics, BimanualKinematics
from forceplan.planner.model.robot import ARMS, Baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.regrasp.motion.holding_projection import ArmClearance
from forceplan.planner.regrasp.motion.ompl import seed_ompl
from forceplan.planner.regrasp.types import RegraspOptions, RegraspTimeout
from forceplan.planner.stability.gravity import GravityStability

#: Work other than state checks, counted in the regrasps' budgets in state-check units (one
#: check, with its stability test, takes about 0.7 ms here): one iteration of a holding
#: projection (its arm copies' Jacobians and a 20-40 row least-norm step, about 4 ms), and
#: one (pose, restart) problem of batched IK (about 1 ms). Without them a regrasp that
#: failed in sampling and projections ran for up to 43 s within 16,000 checks.
WORK_PROJECTION_ITERATION = 5
WORK_IK_PROBLEM = 1


def _board_corners(board: Board) -> np.ndarray:
    """Points bounding the board in its frame: the box's 8 corners, or 16 rim points
    above and below a disc. Shape (k, 3) [m]."""
    if board.shape == "box":
        sx, sy, sz = (v / 2 for v in board.size)
        return np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
    r, t = board.size[0], board.size[1] / 2
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    return np.concatenate([np.c_[ring, np.full(8, -t)], np.c_[ring, np.full(8, t)]])


#: Radius [m] added to a keep-out sphere for the arm link around a joint origin (Baxter's
#: elbow and forearm links are about 7 cm in radius), with a centimetre to spare.
_LINK_RADIUS_M = 0.08
#: Height [m] above the table top that the wrist joints and the gripper keep in projection.
_TABLE_CLEARANCE_M = 0.08


def _arm_clearance(checker: CollisionChecker) -> ArmClearance:
    """The head spheres of the robot model and the table of the scene (when it has one named
    ``table``) as the release projection's clearance inequalities."""
    spheres = tuple(
        (tuple(float(v) for v in c), r + _LINK_RADIUS_M)
        for c, r in checker.fixed_spheres("collision_head_link")
    )
    for o in checker.scene.obstacles:
        if o.name == "table":
            return ArmClearance(
                spheres,
                table_x_min=float(o.center[0] - o.size[0] / 2 - _LINK_RADIUS_M),
                table_z_min=float(o.center[2] + o.size[2] / 2 + _TABLE_CLEARANCE_M),
            )
    return ArmClearance(spheres)


class PlannerContext:
    """The state the regrasp layers share for one task (board, grasp set) and one time budget.

    Args:
        robot: The Baxter.
        board: The object (mass matters for stability).
        grasps: The grasp candidates.
        box: Grasp wrench box.
        checker: Collision checker for this board geometry.
        rng: The only source of randomness (OMPL's own sampler is seeded from it once).
        options: Limits.
        deadline: ``time.perf_counter()`` value at which planning stops.
    """

    def __init__(
        self,
        robot: Baxter,
        board: Board,
        grasps: GraspSet,
        box: WrenchBox,
        checker: CollisionChecker,
        rng: np.random.Generator,
        options: RegraspOptions | None = None,
        deadline: float = float("inf"),
    ) -> None:
        self.robot = robot
        self.board = board
        self.grasps = grasps
        self.checker = checker
        self.rng = rng
        self.options = options or RegraspOptions.defaults()
        self.deadline = deadline
        #: State validity checks spent so far (the regrasps' budgets are counted in them), and
        #: projections and batched IK in the same units (:data:`WORK_IK_PROBLEM`).
        self.checks = 0
        self._regrasp_check_limit = 0
        self.stability = GravityStability(robot, board, box)
        self.kin = {arm: ArmKinematics(robot, arm) for arm in ARMS}
        #: both arms in one batch, rows in :data:`ARMS` order
        self.kin_both = BimanualKinematics([self.kin[a] for a in ARMS])
        self.lower = {arm: robot.arms[arm].lower for arm in ARMS}
        self.upper = {arm: robot.arms[arm].upper for arm in ARMS}
        # the joint ranges widened by 1e-9 rad, as floats: :meth:`valid`'s first test, run
        # some 10,000 times a task, in plain Python (3 µs where numpy takes 20 on 7 values)
        self._ranges = {
            arm: tuple(
                zip(
                    (self.lower[arm] - 1e-9).tolist(),
                    (self.upper[arm] + 1e-9).tolist(),
                    strict=True,
                )
            )
            for arm in ARMS
        }
        self.time_intersections = 0.0
        #: (left grasp, right grasp, holder) of intersections whose sampled poses gave no
        #: stable sample: later calls try only their ``first`` states (see sample_intersection)
        self.empty_intersections: set[tuple[int, int, str]] = set()
        #: grasp -> (gravity directions under which its grip alone holds the board, the
        #: points of the sphere they were found on)
        self._good_dirs: dict[int, tuple[np.ndarray, int]] = {}
        self._board_corners = _board_corners(board)
        self.clearance = _arm_clearance(checker)
        self._seed_ompl()

    def _seed_ompl(self) -> None:
        """Seed OMPL's global generator from ours
        (:func:`~forceplan.planner.regrasp.motion.ompl.seed_ompl`: one draw, the seed set once
        per process)."""
        seed_ompl(self.rng)

    # ------------------------------------------------------------ checks
    def _check_time(self) -> None:
        now = time.perf_counter()
        if self.checks > self._regrasp_check_limit and now <= self.deadline:
            raise RegraspTimeout(
                (("S",), ("T",)),
                f"the regrasp's own budget of {self.options.regrasp_checks} state checks ran out",
            )
        if now > self.deadline:
            raise PlanningTimeout("regrasp planning ran out of its time budget")

    def _time_left(self) -> float:
        """Seconds until the call's deadline."""
        return self.deadline - time.perf_counter()

    def _start_regrasp_budget(self) -> None:
        self._regrasp_check_limit = self.checks + self.options.regrasp_checks

    def grasp_se3(self, g: int) -> pin.SE3:
        """object_T_gripper of grasp g."""
        return self.grasps.grasps[g].se3

    def valid(
        self,
        q: dict[str, np.ndarray],
        X: pin.SE3,
        holding: dict[str, int],
        exempt: frozenset[str] = frozenset(),
        moving: str | None = None,
    ) -> bool:
        """Joint limits, collisions and gravity stability under the holding grasps.

        ``moving``: only this arm differs from a state already found valid with the same
        object pose and holding arms, so only its collision pairs are checked and
        stability (which the free arm does not change) is not checked again.
        """
        self.checks += 1
        for arm in ARMS:
            for x, (lo, hi) in zip(q[arm].tolist(), self._ranges[arm], strict=True):
                if not lo <= x <= hi:
                    return False
        if (
            self.checker.collision(
                q["left"], q["right"], X, frozenset(holding) | exempt, moving, explain=False
            )
            is not None
        ):
            return False
        if holding and moving is None:
            return self.stability.stable(
                X, {a: (self.grasp_se3(g), q[a]) for a, g in holding.items()}
            )
        return True

    def stable(self, q: dict[str, np.ndarray], X: pin.SE3, holding: dict[str, int]) -> bool:
        """Gravity stability only."""
        return self.stability.stable(X, {a: (self.grasp_se3(g), q[a]) for a, g in holding.items()})
