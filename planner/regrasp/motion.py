"""Layers 3 and 4 of Alg. 1: SampleIntersection and Connect, and PlanRegrasp around them.

Motions inside one grasp manifold (Sec. III-E):

* **closed chain** (both grippers hold): the straight line of object poses is
  tried first, densified (1 cm / 0.03 rad) and *tracked* by continuation IK (each
  state seeded by the previous, null-space joint-limit avoidance), every tracked
  state checked again (joint limits, collisions, two-grip gravity stability) and
  rejected if a joint jumps by more than 0.1 rad. When the line cannot be tracked,
  CBiRRT plans in both arms' joint space on the grasp-closure manifold
  (:mod:`forceplan.planner.regrasp.closed_chain`), so the chain may change IK branch and reach
  release poses whose IK came from random restarts. The closed chain into the
  target configuration q_t is planned backwards from q_t, so it ends exactly at
  q_t's joints. (OMPL RRTConnect over the object pose, IK in every validity check,
  remains as the ``closed_chain_rrt`` option.)
* **single-arm transfer** (one gripper holds, the other retreated): OMPL
  RRTConnect in the holding arm's 7-D joint space; the object follows the
  gripper; every state must be collision-free and stable against gravity under
  the single grasp (exact closed form).
* **free arm** (to or from a grasp): a straight retreat along the gripper's
  -z (approach axis) by ``approach_depth`` from the old grasp, OMPL RRTConnect
  in its joint space between the two pre-grasp postures, and the straight
  approach into the new grasp. Only on the retreat/approach lines may its
  fingers touch the board (:func:`forceplan.planner.model.collision.in_approach_corridor`).

Every OMPL path is simplified (``simplifySolution``) and densified to the
waypoint resolution (:data:`forceplan.planner.regrasp.common.WAYPOINT_STEP_RAD`), and
every emitted waypoint is re-checked.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from forceplan.planner.errors import PlanningTimeout
from forceplan.planner.model.board import GRAVITY, Board
from forceplan.planner.model.collision import CollisionChecker
from forceplan.planner.model.geometry import se3_to_pose
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.model.ik import ArmKinematics, IKOptions
from forceplan.planner.model.robot import ARMS, Baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.regrasp.closed_chain import CBiRRTOptions, cbirrt, follow_left
from forceplan.planner.regrasp.common import (
    APPROACH_DEPTH_M,
    FINE_STEP_RAD,
    SIDE_POSTURE,
    WAYPOINT_STEP_RAD,
    dls,
    dls_batch,
    interpolate_se3,
    level_path,
    other,
    se3_steps,
)
from forceplan.planner.regrasp.graph import GraspGraph, Node
from forceplan.planner.regrasp.holding_projection import ArmClearance, project_to_holding
from forceplan.planner.stability.gravity import GravityStability

log = logging.getLogger(__name__)

State = tuple[dict[str, np.ndarray], pin.SE3]
"""({arm: joints (7,)}, object pose in ``base``)."""


@dataclass(frozen=True)
class RegraspOptions:
    """Options of the regrasp layers.

    Attributes:
        intersection_samples: m, stable samples per intersection (Alg. 1 SampleIntersection).
        pose_tries: Object poses drawn at most per intersection.
        extra_grasps: Sampled unimanual grasps per arm added to the grasp graph.
        max_graph_attempts: Grasp-graph searches per regrasp (PlanRegrasp's bound).
        rrt_checks: Validity checks one OMPL solve may spend (about 0.1-0.3 s here); counted in
            checks rather than seconds so that plans do not depend on the machine's speed.
        rrt_retries: OMPL solves per joint-space query (each with a fresh tree).
        cbirrt_checks: Budget, in validity checks, of the joint-space CBiRRT that plans a
            closed chain whose straight object-pose line cannot be tracked (0: off). With it,
            release poses also take IK solutions from random restarts (any branch).
        release_filter_rounds: Layered searches at most whose sequence the outer loop
            rejects, before planning motion, because :meth:`RegraspPlanner.release_ok` rules
            out one of its regrasps (0: no filter).
        release_filter_penalty: Cost, in gripper moves, the layered search then adds to
            each ruled-out release or regrasp of that configuration.
        release_projections: Release states Connect projects from the current bimanual state
            onto the holder's holding manifold (:meth:`RegraspPlanner.projected_releases`),
            tried after the direct release and before sampled poses (0: none).
        release_filter_min_pass: The filter stops once 20 or more releases were tested and
            fewer than this fraction passed: it then no longer tells releases apart (the heavy
            board, which few states release by a straight closed chain, about 2%, against
            about 55% for the light one) and the planner's own search, with random-restart IK
            and CBiRRT, is the better judge.
        closed_chain_rrt: Plan closed chains with OMPL when the straight line fails (slow: IK
            in every validity check); off, a sample whose straight closed chain fails is dropped
            and the next one tried.
        approach_depth: Retreat / approach distance along the gripper's approach axis [m].
        workspace_lo: Lower corner of the object-position sampling box in ``base``. [m]
        workspace_hi: Upper corner. [m]
        max_joint_jump: Largest joint change between tracked closed-chain states [rad].
        max_barren_releases: Release poses tried in a row without finding any state at the
            next grasp before Connect gives up on that grasp-graph edge.
        limit_avoidance: Null-space gain toward the joint ranges' middle while tracking a
            closed chain (:func:`forceplan.planner.regrasp.common.dls`).
        release_penalty: Cost, in gripper moves, that the outer loop's layered search adds
            to a regrasp whose holding gripper cannot hold the object alone at x (it needs an
            intermediate pose). 1.01: one more gripper move is worth one direct regrasp
            instead of an intermediate pose; a tiny value (below 1/(2m)) keeps the minimum
            number of moves and only breaks ties toward direct regrasps.
        failure_penalty: Cost, in gripper moves, the outer loop adds to the blamed end of a
            regrasp that failed (leaving the start configuration, or entering the target, by
            the moved gripper), so that the search tries that configuration with other
            neighbours before it gives it up (Alg. 1 removes the failing edge, not the node).
        regrasp_projections: Like ``release_projections``, on the target's side: regrasp
            states projected from q_t onto the holder's holding manifold
            (:meth:`RegraspPlanner._target_candidates`), tried after the target itself and
            before sampled poses (0: none).
        max_extra_releases: Grasp sequences with more than this many releases beyond the
            first (shortest) sequence's are not tried: PlanRegrasp fails instead and the outer
            loop searches another stable sequence (None: no bound).
        max_config_failures: Failed regrasps blamed on one configuration before the outer
            loop removes it from the layered graph.
        regrasp_checks: Budget of one regrasp (PlanRegrasp) in state validity checks
            (counted in checks so that plans do not depend on the machine's speed); when it
            runs out the regrasp fails and the outer loop searches another stable sequence.
            Projection iterations and batched IK problems are counted in the same units
            (:data:`_WORK_PROJECTION_ITERATION`, :data:`_WORK_IK_PROBLEM`). 20,000: on the
            heavy board's Table II run when it was set (code of 33bd8ff) the planned regrasps
            spent at most 14,100 (95% under 10,100) and the failed ones stopped after 6-27 s.
    """

    intersection_samples: int = 8
    pose_tries: int = 256
    extra_grasps: int = 6
    max_graph_attempts: int = 4
    rrt_checks: int = 1000
    rrt_retries: int = 2
    closed_chain_rrt: bool = False
    approach_depth: float = APPROACH_DEPTH_M
    workspace_lo: tuple[float, float, float] = (0.25, -0.75, -0.05)
    workspace_hi: tuple[float, float, float] = (1.05, 0.75, 0.75)
    max_joint_jump: float = 0.1
    max_barren_releases: int = 3
    limit_avoidance: float = 0.05
    release_penalty: float = 1.01
    regrasp_checks: int = 20000
    cbirrt_checks: int = 600
    release_filter_rounds: int = 60
    release_filter_penalty: float = 2.0
    failure_penalty: float = 2.0
    max_config_failures: int = 3
    max_extra_releases: int | None = 1
    regrasp_projections: int = 6
    release_filter_min_pass: float = 0.2
    release_projections: int = 6


@dataclass
class Segment:
    """One segment under construction (see the plan file's ``segments``).

    Attributes:
        holding: ``both``, ``left``, ``right`` or ``none`` (object held externally at its pose).
        grasps: arm -> grasp index of each holding gripper.
        free_grasps: arm -> grasp indices a free gripper leaves or approaches (corridors).
        states: The waypoints.
    """

    holding: str
    grasps: dict[str, int]
    free_grasps: dict[str, list[int]] = field(default_factory=dict)
    states: list[State] = field(default_factory=list)


@dataclass(frozen=True)
class RegraspResult:
    """A planned regrasp.

    Attributes:
        segments: The segments in order.
        grasp_path: The grasp sequence G used (graph nodes).
        intermediate_pose: Whether the object left its pose x on the way.
        graph_attempts: Grasp-graph searches spent.
    """

    segments: tuple[Segment, ...]
    grasp_path: tuple[Node, ...]
    intermediate_pose: bool
    graph_attempts: int


class ConnectFailed(Exception):
    """Connect could not link two grasps of the sequence (carries the failing edge)."""

    def __init__(self, edge: tuple[Node, Node], reason: str) -> None:
        self.edge = edge
        self.reason = reason
        super().__init__(reason)


class IntersectionEmpty(ConnectFailed):
    """SampleIntersection found no stable sample of an edge (bimanual node, unimanual node):
    none of ``pose_tries`` sampled poses, nor the direct release or the projected releases
    from the current state. The edge is then very likely empty from any state, so Connect
    hands it up to PlanRegrasp (which removes it) instead of trying it again from the
    other states of the levels above."""


class RegraspTimeout(ConnectFailed):
    """One regrasp used up its own budget (``RegraspOptions.regrasp_checks``): the regrasp
    fails as a whole (the outer loop then tries another stable sequence)."""


def _ompl_rrt_connect(
    lo: np.ndarray,
    hi: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    valid,
    time_limit: float,
    resolution: float,
    max_checks: int = 3000,
) -> list[np.ndarray] | None:
    """OMPL RRTConnect + simplification in a box of R^d; None when no exact solution.

    Both the solve and the simplification stop after a number of validity checks
    (``max_checks`` and half of it), so that with OMPL's seeded generator the result
    does not depend on the machine's speed; ``time_limit`` [s] only caps them when the
    caller's budget is nearly spent.
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    d = len(start)
    space = ob.RealVectorStateSpace(d)
    b = ob.RealVectorBounds(d)
    for i in range(d):
        b.setLow(i, float(lo[i]))
        b.setHigh(i, float(hi[i]))
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    count = [0]

    def check(s) -> bool:
        count[0] += 1
        return bool(valid(np.array([s[i] for i in range(d)])))

    ss.setStateValidityChecker(check)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(max(1e-4, resolution / space.getMaximumExtent()))
    a, g = space.allocState(), space.allocState()
    for i in range(d):
        a[i] = float(start[i])
        g[i] = float(goal[i])
    ss.setStartAndGoalStates(a, g)
    ss.setPlanner(og.RRTConnect(si))
    t_end = time.perf_counter() + float(time_limit)

    def stop_after(n: int):
        limit = count[0] + n
        return ob.PlannerTerminationCondition(
            lambda: count[0] >= limit or time.perf_counter() >= t_end
        )

    ss.solve(stop_after(max_checks))
    if not ss.haveExactSolutionPath():
        return None
    p = ss.getSolutionPath()
    ss.getPathSimplifier().simplify(p, stop_after(max_checks // 2))
    return [np.array([p.getState(k)[i] for i in range(d)]) for k in range(p.getStateCount())]


class _Memo:
    """A lazy iterator that can be iterated again and again (items computed once)."""

    def __init__(self, it: Iterator) -> None:
        self._it = it
        self._items: list = []
        self._done = False

    def __iter__(self) -> Iterator:
        k = 0
        while True:
            if k < len(self._items):
                yield self._items[k]
                k += 1
                continue
            if self._done:
                return
            try:
                self._items.append(next(self._it))
            except StopIteration:
                self._done = True
                return


def _chain(*its) -> Iterator:
    for it in its:
        yield from it


def densify(path: list[np.ndarray], step: float) -> list[np.ndarray]:
    """Linear interpolation so consecutive points differ by at most ``step`` (max-norm)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return out


_OMPL_SEEDED = False
#: Directions checked by :meth:`RegraspPlanner.holding_directions`.
_SPHERE_POINTS = 4000
#: Work other than state checks, counted in the regrasps' budgets in state-check units (one
#: check, with its stability test, takes about 0.7 ms here): one iteration of a holding
#: projection (its arm copies' Jacobians and a 20-40 row least-norm step, about 4 ms), and
#: one (pose, restart) problem of batched IK (about 1 ms). Without them a regrasp that
#: failed in sampling and projections ran for up to 43 s within 16,000 checks.
_WORK_PROJECTION_ITERATION = 5
_WORK_IK_PROBLEM = 1
#: A transfer is planned by RRTConnect in the holder's joint space only when the holder's
#: grip alone holds the board for at least this share of gravity directions: the share of
#: joint-space samples that hold is about that share, and the 0.4 kg board's grips hold for
#: 0.2-1.6% of them (the 0.1 kg board's for 3-25%), a band RRTConnect cannot follow (on
#: heavy random drilling, 14 failed transfers spent 11 s of one task's 120 s in it).
_RRT_MIN_HOLDING_SHARE = 0.02


def _fibonacci_sphere(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (deterministic). Shape (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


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


class RegraspPlanner:
    """PlanRegrasp for one task (board, grasp set) with one time budget.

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
        options: RegraspOptions = RegraspOptions(),
        deadline: float = float("inf"),
    ) -> None:
        self.robot = robot
        self.board = board
        self.grasps = grasps
        self.checker = checker
        self.rng = rng
        self.options = options
        self.deadline = deadline
        #: State validity checks spent so far (the regrasps' budgets are counted in them), and
        #: projections and batched IK in the same units (:data:`_WORK_IK_PROBLEM`).
        self.checks = 0
        self._regrasp_check_limit = 0
        self.stability = GravityStability(robot, board, box)
        self.kin = {arm: ArmKinematics(robot, arm) for arm in ARMS}
        self.lower = {arm: robot.arms[arm].lower for arm in ARMS}
        self.upper = {arm: robot.arms[arm].upper for arm in ARMS}
        self.time_intersections = 0.0
        #: (left grasp, right grasp, holder) of intersections whose sampled poses gave no
        #: stable sample: later calls try only their ``first`` states (see sample_intersection)
        self.empty_intersections: set[tuple[int, int, str]] = set()
        self._good_dirs: dict[int, np.ndarray] = {}
        self._board_corners = _board_corners(board)
        self.clearance = _arm_clearance(checker)
        self._seed_ompl()

    def _seed_ompl(self) -> None:
        """Seed OMPL's global generator from ours, once per process (OMPL refuses, with an
        error on stderr, to be re-seeded after it has drawn numbers)."""
        global _OMPL_SEEDED
        seed = int(self.rng.integers(1, 2**31 - 1))
        if _OMPL_SEEDED:
            return
        from ompl import util as ou

        try:
            ou.RNG.setSeed(seed)
        except Exception:  # noqa: BLE001 - OMPL allows one global seed per process
            pass
        _OMPL_SEEDED = True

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
            if (q[arm] < self.lower[arm] - 1e-9).any() or (q[arm] > self.upper[arm] + 1e-9).any():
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

    # ------------------------------------------------------------ primitives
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
            path = _ompl_rrt_connect(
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

    def _track_step(
        self, arm: str, cur: np.ndarray, targets: np.ndarray, iterations: int, jump: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One step of batched seeded tracking for the planning heuristics: DLS from the
        joints cur (B, 7) to the gripper poses targets (B, 4, 4).

        Returns:
            (q, ok): the new joints (B, 7) [rad] and where DLS converged with no joint
            moving more than ``jump`` [rad] (B,).
        """
        q, conv = dls_batch(self.kin[arm], cur, targets, iterations=iterations)
        return q, conv & (np.max(np.abs(q - cur), axis=1) <= jump)

    def corridors_ok(
        self, arm: str, qs: np.ndarray, X: pin.SE3, grasps: list[int], other_q: np.ndarray
    ) -> np.ndarray:
        """Batched, approximate :meth:`corridor` for many arm states at object pose X: the
        straight retreat tracked by seeded DLS (no joint step above ``max_joint_jump``) and
        the arm clear of the board and scene at the corridor's middle and end (the other
        arm at ``other_q``). A planning heuristic: the planner checks every state it uses.

        Args:
            arm: The arm.
            qs: Arm states at their grasps. Shape (B, 7) [rad].
            X: Object pose.
            grasps: Grasp index of each state. Length B.
            other_q: The other arm's joints. Shape (7,) [rad].

        Returns:
            Shape (B,) bool.
        """
        d = self.options.approach_depth
        n = max(1, int(np.ceil(d / 0.005)))
        G = [X * self.grasp_se3(g) for g in grasps]
        cur = np.asarray(qs, dtype=float).copy()
        ok = np.ones(len(cur), dtype=bool)
        mid = []
        for k in range(1, n + 1):
            tg = np.array(
                [
                    (Gi * pin.SE3(np.eye(3), np.array([0.0, 0.0, -d * k / n]))).homogeneous
                    for Gi in G
                ]
            )
            cur, good = self._track_step(arm, cur, tg, 40, self.options.max_joint_jump)
            ok &= good
            if k == n // 2:
                mid = cur.copy()
        for i in np.flatnonzero(ok):
            for x in (mid[i], cur[i]):
                pair = (x, other_q) if arm == "left" else (other_q, x)
                if self.checker.collision(*pair, X, frozenset({arm}), arm) is not None:
                    ok[i] = False
                    break
        return ok

    def swings_ok(
        self,
        arm: str,
        qs: np.ndarray,
        X: pin.SE3,
        grasps: list[int],
        rng: np.random.Generator,
        tries: int = 2,
    ) -> np.ndarray:
        """Batched heuristic: can each arm state, holding alone, turn the board from X to a
        pose where its grip alone holds it (:meth:`_nearest_holding_pose` about the grip
        point, ``tries`` draws)? The holder's gripper path is tracked by seeded DLS in 40
        steps (no joint step above ``max_joint_jump``); the other arm and collisions are
        not considered (the planner checks every state it uses).

        Args:
            arm: The holding arm.
            qs: Arm states at their grasps at X. Shape (B, 7) [rad].
            X: Object pose.
            grasps: Grasp index of each state. Length B.
            rng: Draws the target poses (a table of its own: the caller passes a fixed seed
                so that the result depends on the pose and board only).
            tries: Target poses drawn per state.

        Returns:
            Shape (B,) bool.
        """
        B = len(grasps)
        ok = np.zeros(B, dtype=bool)
        n = 20
        for _ in range(tries):
            todo = np.flatnonzero(~ok)
            Ys = [self._nearest_holding_pose(grasps[i], X, rng=rng) for i in todo]
            keep = [j for j, Y in enumerate(Ys) if Y is not None]
            if not keep:
                break
            idx = todo[keep]
            Gs = [self.grasp_se3(grasps[i]) for i in idx]
            Yk = [Ys[j] for j in keep]
            cur = np.asarray(qs, dtype=float)[idx].copy()
            good = np.ones(len(idx), dtype=bool)
            for k in range(1, n + 1):
                tg = np.array(
                    [
                        (interpolate_se3(X, Y, k / n) * G).homogeneous
                        for Y, G in zip(Yk, Gs, strict=True)
                    ]
                )
                # steps twice the planner's: twice its joint-jump bound
                cur, step_ok = self._track_step(arm, cur, tg, 20, 2 * self.options.max_joint_jump)
                good &= step_ok
            ok[idx[good]] = True
        return ok

    def release_ok(
        self,
        q: dict[str, np.ndarray],
        X: pin.SE3,
        g: dict[str, int],
        holder: str,
        n_poses: int = 16,
        steps: int = 20,
    ) -> bool:
        """Cheap test of a release from the bimanual state (q, X) with grasps g: does the
        holder hold the board alone at X, or is there a pose where it does that both arms
        reach along the straight closed-chain line?

        Candidate poses come from :meth:`_candidate_poses` (as for SampleIntersection); both
        grippers' paths are tracked together by seeded DLS in ``steps`` steps (each joint
        step within twice ``max_joint_jump``, as :meth:`swings_ok`); the end state must be
        valid (limits, collisions, two-grip stability) and held by the holder alone.
        Collisions along the line are not checked: this is the layered search's lazy
        filter, and the planner checks every state it uses.

        Returns:
            True when some candidate passes.
        """
        if self.stable(q, X, {holder: g[holder]}):
            return True
        Gh = self.grasp_se3(g[holder])
        Xs = [
            Y
            for Y in self._candidate_poses(n_poses, g[holder], X, (g[other(holder)],))
            if self.stability.box_ok(Y, Gh)
        ]
        if not Xs:
            return False
        idx = np.arange(len(Xs))
        cur = {a: np.repeat(np.asarray(q[a], dtype=float)[None], len(Xs), axis=0) for a in ARMS}
        for k in range(1, steps + 1):
            for a in ARMS:
                G = self.grasp_se3(g[a])
                tg = np.array([(interpolate_se3(X, Xs[i], k / steps) * G).homogeneous for i in idx])
                qn, good = self._track_step(a, cur[a][idx], tg, 20, 2 * self.options.max_joint_jump)
                cur[a][idx] = qn
                idx = idx[good]
                if idx.size == 0:
                    return False
        for i in idx:
            qe = {a: cur[a][i] for a in ARMS}
            if self.stable(qe, Xs[i], {holder: g[holder]}) and self.valid(qe, Xs[i], g):
                return True
        return False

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
        """The free arm from its posture (at grasp g_from, or free) to q_goal (at grasp g_to, or free).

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

    def transfer(
        self, arm: str, q: dict[str, np.ndarray], g: int, q_goal: np.ndarray
    ) -> list[State] | None:
        """The holding arm carries the object (single grasp g) from q[arm] to q_goal.

        Tried in turn: the straight joint line; the object's straight line tracked by the
        holder's DLS, then the holder's self-motion (gripper fixed) to q_goal; the same along
        the level line; OMPL RRTConnect in the holder's joint space (only where the grip
        holds the board for a fair share of gravity directions, see
        :data:`_RRT_MIN_HOLDING_SHARE`). Every state is checked (limits, collisions,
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
        if (
            path is None
            and len(self.holding_directions(g)) / _SPHERE_POINTS >= _RRT_MIN_HOLDING_SHARE
        ):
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

        With ``level``, the line is :func:`~forceplan.planner.regrasp.common.interpolate_level` of the
        holder's gripper poses instead (gravity's direction in the grip frame on the great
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

    def closed_chain(
        self,
        q: dict[str, np.ndarray],
        X0: pin.SE3,
        X1: pin.SE3,
        g: dict[str, int],
        q_goal: dict[str, np.ndarray] | None = None,
    ) -> list[State] | None:
        """Both grippers hold grasps g; the object moves from X0 (joints q) to X1.

        ``q_goal`` (an IK solution at X1) is a second seed of the planner's IK.
        """
        o = self.options

        def step(prev: dict[str, np.ndarray], X: pin.SE3) -> tuple[dict | None, str]:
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

        def track(poses: list[pin.SE3]) -> list[State] | None:
            out: list[State] = [(q, poses[0])]
            for k, X in enumerate(poses[1:], 1):
                nq, why = step(out[-1][0], X)
                if nq is None:
                    # near a singularity the joints move fast: bisect the step (up to 1/8)
                    A = out[-1][1]
                    for parts in (2, 4, 8):
                        sub: list[State] = []
                        cur = out[-1][0]
                        for j in range(1, parts + 1):
                            Z = interpolate_se3(A, X, j / parts)
                            cur, why = step(cur, Z)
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
                        self.checker.collision(nq["left"], nq["right"], X, frozenset(g))
                        or "unstable",
                    )
                    return None
                out.append((nq, X))
            return out

        def line(A: pin.SE3, B: pin.SE3) -> list[pin.SE3]:
            n = se3_steps(A, B)
            return [interpolate_se3(A, B, k / n) for k in range(n + 1)]

        if se3_steps(X0, X1) <= 1 and np.allclose(X0.homogeneous, X1.homogeneous):
            return [(q, X0)]
        res = track(line(X0, X1))
        if res is None and q_goal is not None and o.cbirrt_checks > 0:
            res = self._closed_chain_cbirrt(q, X0, q_goal, X1, g)
        if res is not None or not o.closed_chain_rrt:
            return res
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
        path = _ompl_rrt_connect(lo, hi, v0, v1, ok, t, 0.02, o.rrt_checks)
        if path is None:
            return None
        poses: list[pin.SE3] = [X0]
        for a, b in zip(path[:-1], path[1:], strict=True):
            A, B = to_pose(a), to_pose(b)
            poses.extend(line(A, B)[1:])
        return track(poses)

    def _closed_chain_cbirrt(
        self,
        q: dict[str, np.ndarray],
        X0: pin.SE3,
        q_goal: dict[str, np.ndarray],
        X1: pin.SE3,
        g: dict[str, int],
    ) -> list[State] | None:
        """Closed chain from (q, X0) to the joints q_goal at X1 by CBiRRT in joint space
        (:func:`forceplan.planner.regrasp.closed_chain.cbirrt`); every waypoint re-checked."""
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
        (:func:`forceplan.planner.regrasp.closed_chain.follow_left`), every waypoint checked."""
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

    # ------------------------------------------------------------ layer 3
    def holding_directions(self, holder_grasp: int) -> np.ndarray:
        """Gravity directions, in the holder's gripper frame, under which its grip alone
        balances the board's weight within the wrench box (joint efforts not included).

        The weight m·g·u (u a unit vector, gripper frame) acts at the centre of mass r
        (gripper frame); the gripper must exert f = -(m·g·u, r × m·g·u). Checked on a
        Fibonacci sphere of :data:`_SPHERE_POINTS` directions, once per grasp.

        Returns:
            The good directions u. Shape (k, 3), k may be 0.
        """
        if holder_grasp in self._good_dirs:
            return self._good_dirs[holder_grasp]
        Gh = self.grasp_se3(holder_grasp)
        r = Gh.rotation.T @ (np.asarray(self.board.com, dtype=float) - Gh.translation)
        F = self.board.mass * GRAVITY * _fibonacci_sphere(_SPHERE_POINTS)
        f = -np.concatenate([F, np.cross(r[None], F)], axis=1)
        lo, hi = self.stability._lo, self.stability._hi
        ok = np.all((f >= lo - 1e-9) & (f <= hi + 1e-9), axis=1)
        self._good_dirs[holder_grasp] = _fibonacci_sphere(_SPHERE_POINTS)[ok]
        return self._good_dirs[holder_grasp]

    def release_angle(self, holder_grasp: int, Gw: pin.SE3) -> float:
        """Least rotation [rad] of the board that lets the grip at gripper pose Gw hold it
        alone (0: it already does, as far as the wrench box goes; pi: never)."""
        good = self.holding_directions(holder_grasp)
        if len(good) == 0:
            return float(np.pi)
        d0 = Gw.rotation.T @ np.array([0.0, 0.0, -1.0])
        return float(np.arccos(np.clip(np.max(good @ d0), -1.0, 1.0)))

    def _nearest_holding_pose(
        self,
        holder_grasp: int,
        X: pin.SE3,
        pivot: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> pin.SE3 | None:
        """An object pose reached from X by a small rotation that brings gravity into the
        holder's :meth:`holding_directions` (drawn favouring the least rotation), about
        ``pivot`` (default: the grip point), then a random yaw about the vertical and a
        lift that keeps the board above the table. None when no direction holds."""
        rng = self.rng if rng is None else rng
        good = self.holding_directions(holder_grasp)
        if len(good) == 0:
            return None
        Gw = X * self.grasp_se3(holder_grasp)
        c = Gw.translation if pivot is None else np.asarray(pivot, dtype=float)
        d0 = Gw.rotation.T @ np.array([0.0, 0.0, -1.0])
        ang = np.arccos(np.clip(good @ d0, -1.0, 1.0))
        w = np.exp(-(ang - ang.min()) / 0.15)
        u = good[rng.choice(len(good), p=w / w.sum())]
        ax = np.cross(u, d0)
        sa = float(np.linalg.norm(ax))
        a = float(np.arctan2(sa, float(u @ d0)))
        Q = pin.exp3(ax / sa * a) if sa > 1e-9 else np.eye(3)  # Q u = d0
        yaw = rng.normal(0.0, 0.3)
        # world rotation W: the gripper's new orientation is W·Gw.R = Rz(yaw)·Gw.R·Q
        W = pin.exp3(np.array([0.0, 0.0, yaw])) @ Gw.rotation @ Q @ Gw.rotation.T
        p = c + W @ (X.translation - c) + rng.normal(0.0, 0.02, 3)
        X = pin.SE3(W @ X.rotation, p)
        low = float(np.min((X.rotation @ self._board_corners.T)[2] + X.translation[2]))
        floor = self.options.workspace_lo[2] + 0.03
        if low < floor:
            X = pin.SE3(X.rotation, X.translation + np.array([0.0, 0.0, floor - low]))
        return X

    def projected_releases(
        self,
        state: State,
        g: dict[str, int],
        holder: str,
        next_grasp: int | None = None,
        next_seed: np.ndarray | None = None,
        n: int = 6,
    ) -> Iterator[tuple[State, np.ndarray | None, list[np.ndarray]]]:
        """Release states near ``state`` in joint space where the holder's grip alone holds
        the board (:func:`forceplan.planner.regrasp.holding_projection.project_to_holding`).

        Each is the bimanual state (q, X) projected onto the set where gravity points
        along one of the holder's :meth:`holding_directions` (the first: the one needing
        the least rotation; then drawn favouring small rotations) and the lowest board
        corner stays above the floor; later ones start with a random self-motion (a drift in
        the constraints' null space, 0.03 rad per step for 10 steps), so that each starts
        from the current joints and its iterates stay a closed chain. With ``next_grasp``, the free arm's next grasp must be reached at
        the same pose too (a second copy of the free arm, started at ``next_seed``, else at
        its IK at X): the free gripper then regrasps where it let go.

        Yields:
            ((joints, object pose), the free arm's joints at ``next_grasp`` or None, a joint
            path [left (7), right (7)] from ``state``'s joints to it near the grasp closure:
            the projection's iterates). The caller checks each (collisions, stability,
            corridors).
        """
        q, X = state
        f = other(holder)
        good = self.holding_directions(g[holder])
        if len(good) == 0:
            return
        Gh = self.grasp_se3(g[holder])
        Ghi = Gh.inverse()
        Th = (X * Gh).homogeneous
        d0 = Th[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        ang = np.arccos(np.clip(good @ d0, -1.0, 1.0))
        w = np.exp(-(ang - ang.min()) / 0.3)
        C_free = (Ghi * self.grasp_se3(g[f])).homogeneous
        C_next = None if next_grasp is None else (Ghi * self.grasp_se3(next_grasp)).homogeneous
        if next_grasp is not None and next_seed is None:
            tg = (X * self.grasp_se3(next_grasp)).homogeneous[None]
            qn, ok = dls_batch(self.kin[f], q[f], tg, iterations=60)
            if ok[0]:
                next_seed = qn[0]
            else:
                sol = self.kin[f].solve(tg, self.rng, IKOptions(restarts=4, max_solutions=1))[0]
                next_seed = sol[0] if sol else np.asarray(q[f], dtype=float)
        corners = (Ghi.rotation @ self._board_corners.T).T + Ghi.translation
        floor = self.options.workspace_lo[2] + 0.03
        # the board standing on the grip (centre of mass above it, the weight pushing into
        # the palm) needs no lift; hanging below it, the board must be raised by its size
        r = Ghi.act(np.asarray(self.board.com, dtype=float))
        above = good @ r < 0
        firsts = [int(np.flatnonzero(k)[np.argmin(ang[k])]) for k in (above, ~above) if k.any()]
        back = np.eye(4)
        back[2, 3] = -self.options.approach_depth
        qh, qf = (np.asarray(q[a], dtype=float) for a in (holder, f))
        # the free arm at its grasp and at the end of its straight retreat; then, where
        # asked, at its next grasp and that grasp's retreat
        fol = [(qf, C_free), (qf, C_free @ back)]
        fol_n = None
        if C_next is not None:
            qn0 = np.asarray(next_seed, dtype=float)
            fol_n = [*fol, (qn0, C_next), (qn0, C_next @ back)]
        start = np.concatenate([qh, qf])
        for i in range(n):
            self._check_time()
            if i < len(firsts):
                u = good[firsts[i]]
            else:
                u = good[self.rng.choice(len(good), p=w / w.sum())]
            rest = (u, corners, floor, self.clearance)
            # later ones start with a random self-motion (null space), 0.03 rad per step
            d = None
            if i >= len(firsts):
                d = self.rng.normal(0.0, 1.0, 35)
                d *= 0.03 / np.max(np.abs(d))
            p = None
            path: list[np.ndarray] = []
            if fol_n is not None:  # its next grasp reached at the same pose too
                p = project_to_holding(
                    self.kin[holder], self.kin[f], qh, fol_n, *rest, path=path, drift=d
                )
            if p is None:
                self.checks += _WORK_PROJECTION_ITERATION * len(path)
                path = []
                p = project_to_holding(
                    self.kin[holder],
                    self.kin[f],
                    qh,
                    fol,
                    *rest,
                    path=path,
                    drift=None if d is None else d[:21],
                )
            self.checks += _WORK_PROJECTION_ITERATION * len(path)
            if p is None:
                continue
            X1 = pin.SE3(p.holder_pose) * Ghi
            qn = p.q_followers[2] if len(p.q_followers) > 2 else None
            # the closed chain there: from the current joints along the iterates
            jp = [start, *path]
            if holder == "right":
                jp = [np.concatenate([x[7:], x[:7]]) for x in jp]
            yield ({holder: p.q_holder, f: p.q_followers[0]}, X1), qn, jp

    def _candidate_poses(
        self, n: int, holder_grasp: int, centre: pin.SE3, others: tuple[int, ...] = ()
    ) -> list[pin.SE3]:
        """Object poses where the holder's grip alone is likely to hold the board.

        Three kinds, built around the holder's gripper pose at ``centre``:

        * about half *balanced*: the gripper rotated (by the least rotation, then a
          yaw about the vertical mostly near zero) so that the centre of mass lies
          on the vertical through the grip point, below or above it; the weight then
          puts no moment on the grip (the single-grip check needs only force
          bounds). The gripper is raised 10-35 cm so a hanging board clears the table;
        * a quarter *tilted*: the current orientation tilted by ~0.3 rad;
        * a quarter *uniform*: random orientations near the current position.

        Half of the n poses come first from :meth:`_nearest_holding_pose` (the least
        rotation about the grip point that lets the holder hold alone); the kinds
        above make up the rest.

        Returns:
            Up to n poses in ``base`` whose object position is inside the workspace box.
        """
        o = self.options
        Gh = self.grasp_se3(holder_grasp)
        Gw = centre * Gh
        lo_ws, hi_ws = np.array(o.workspace_lo) - 1e-9, np.array(o.workspace_hi) + 1e-9

        def inside(X: pin.SE3) -> bool:
            return bool(np.all(X.translation >= lo_ws) and np.all(X.translation <= hi_ws))

        out: list[pin.SE3] = []
        if self.stability.box_ok(centre, Gh):
            # turned about the vertical through the grip point and shifted: gravity stays
            # where it is in the holder's frame, on the way too
            for _ in range(n // 4):
                Rz = pin.exp3(np.array([0.0, 0.0, self.rng.uniform(-np.pi / 2, np.pi / 2)]))
                p = Gw.translation + Rz @ (centre.translation - Gw.translation)
                X = pin.SE3(Rz @ centre.rotation, p + self.rng.normal(0.0, 0.06, 3))
                if inside(X):
                    out.append(X)
            n -= n // 4
        r = Gh.rotation.T @ (
            np.asarray(self.board.com, dtype=float) - Gh.translation
        )  # gripper frame
        rn = float(np.linalg.norm(r))
        X0 = centre
        pts = [(X0 * self.grasp_se3(gi)).translation for gi in (others or ())]
        for _ in range(n // 2):
            pivot = None
            if pts:  # about a point between the holder's and the other gripper's grip
                w = self.rng.uniform(0.0, 1.0)
                pivot = (1 - w) * Gw.translation + w * pts[0]
            X = self._nearest_holding_pose(holder_grasp, X0, pivot)
            if X is not None and inside(X):
                out.append(X)
        for i in range(n - n // 2):
            kind = i % 4
            p = Gw.translation + self.rng.normal(0.0, 0.04, 3)
            if kind in (0, 1) and rn > 1e-6:
                s = 1.0 if kind == 0 else -1.0  # COM below / above the grip
                d = Gw.rotation @ (r / rn)
                tgt = np.array([0.0, 0.0, -s])
                ax = np.cross(d, tgt)
                sa = float(np.linalg.norm(ax))
                ang = float(np.arctan2(sa, float(d @ tgt)))
                if sa > 1e-9:
                    D = pin.exp3(ax / sa * ang)
                elif d @ tgt > 0:
                    D = np.eye(3)
                else:
                    D = pin.exp3(np.array([np.pi, 0.0, 0.0]))
                yaw = (
                    self.rng.normal(0.0, 0.4)
                    if self.rng.random() < 0.7
                    else self.rng.uniform(-np.pi, np.pi)
                )
                R = pin.exp3(np.array([0.0, 0.0, yaw])) @ D @ Gw.rotation
                p[2] += self.rng.uniform(0.1, 0.35) if s > 0 else self.rng.uniform(-0.05, 0.15)
            elif kind == 2:
                R = pin.exp3(self.rng.normal(0.0, 0.3, 3)) @ Gw.rotation
            else:
                qv = self.rng.normal(size=4)
                qv /= np.linalg.norm(qv)
                R = pin.Quaternion(qv[3], qv[0], qv[1], qv[2]).matrix()
            X = pin.SE3(R, p) * Gh.inverse()
            if inside(X):
                out.append(X)
        return out

    def sample_intersection(
        self,
        g: dict[str, int],
        holder: str,
        first: list[State] | None = None,
        restarts: bool = True,
        around: State | None = None,
    ) -> Iterator[State]:
        """SampleIntersection(g bimanual, holder's unimanual grasp): up to m stable samples.

        Each sample: an object pose (:meth:`_candidate_poses`), kept when the holder's
        wrench box alone balances the weight (closed form), then IK of both grippers
        for the whole batch at once (DLS seeded by the arms' current joints, which
        keeps the closed chain to the sample short, then, with ``restarts``, random
        restarts for the rest), kept when collision-free, stable under both grips and
        under the holder's grip alone, and when the free gripper's straight corridor out of
        (or into) its grasp is clear there (:meth:`_retreat`; measured on a 0.3 kg board,
        two in five release poses failed it, the free gripper pointing down at the edge of
        its arm's workspace, with no IK solution 5 cm back on any branch). ``first`` (the current state: a direct release) is
        tried before sampling and kept when it qualifies. Poses are sampled around
        ``around`` (the holder's current state; default the first of ``first``); where
        the holder already holds the board alone there, a quarter of them are that pose
        turned about the vertical through the holder's grip and shifted, which leaves
        gravity where it is in the holder's frame, so the holder alone holds the board at
        every pose of the straight transfer to them (a heavy board held by one grip
        cannot be tilted on the way). Lazy: poses are sampled
        (in batches of 64) only when the depth-first search asks for another sample.
        An intersection whose ``pose_tries`` sampled poses gave no sample is recorded in
        :attr:`empty_intersections`; later calls (from other states, in later regrasps of
        the plan) try only ``first`` there (the direct and projected releases, which depend
        on the state) and sample no poses. Measured on heavy random drilling, task 4: one
        such intersection was sampled 16 times in one regrasp (2.5 s each, 0 samples of
        4,096 poses).
        """
        t0 = time.perf_counter()
        o = self.options
        out: list[State] = []
        for s in first or []:
            if (
                self.valid(s[0], s[1], g)
                and self.stable(s[0], s[1], {holder: g[holder]})
                and self._retreat(holder, g, s[0], s[1]) is not None
            ):
                out.append(s)
                self.time_intersections += time.perf_counter() - t0
                yield s
                t0 = time.perf_counter()
        tries = 0
        if around is not None:
            centre, seed_q = around[1], around[0]
        elif first:
            centre, seed_q = first[0][1], first[0][0]
        else:
            centre = pin.SE3(np.eye(3), (np.array(o.workspace_lo) + o.workspace_hi) / 2)
            seed_q = {a: (self.lower[a] + self.upper[a]) / 2 for a in ARMS}
        Gh = self.grasp_se3(g[holder])
        ik = IKOptions(max_iterations=100, restarts=4, max_solutions=1)
        # box ok, holder IK, both IK, holder alone stable, valid, free gripper's corridor clear
        cnt = np.zeros(6, dtype=int)
        key = (int(g["left"]), int(g["right"]), holder)
        budget = o.pose_tries
        if key in self.empty_intersections:
            log.debug("intersection %s / %s: its sampled poses gave nothing before", g, holder)
            budget = 0
        while len(out) < o.intersection_samples and tries < budget:
            self._check_time()
            n = 64
            tries += n
            Xs = [
                X
                for X in self._candidate_poses(n, g[holder], centre, (g[other(holder)],))
                if self.stability.box_ok(X, Gh)
            ]
            cnt[0] += len(Xs)
            if not Xs:
                continue
            sols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
            for arm in (holder, other(holder)):
                tg = np.array([(X * self.grasp_se3(g[arm])).homogeneous for X in Xs])
                q, okm = dls_batch(self.kin[arm], seed_q[arm], tg)
                self.checks += _WORK_IK_PROBLEM * len(Xs)
                miss = np.flatnonzero(~okm)
                if miss.size and arm != holder:
                    # only poses the holder reaches need the free arm's restarts
                    miss = miss[sols[holder][1][miss]]
                if miss.size and restarts:
                    self.checks += _WORK_IK_PROBLEM * miss.size * ik.restarts
                    rs = self.kin[arm].solve(tg[miss], self.rng, ik)
                    for k, sol in zip(miss, rs, strict=True):
                        if sol:
                            q[k], okm[k] = sol[0], True
                sols[arm] = (q, okm)
            cnt[1] += int(sols[holder][1].sum())
            for i, X in enumerate(Xs):
                if not (sols["left"][1][i] and sols["right"][1][i]):
                    continue
                cnt[2] += 1
                q = {arm: sols[arm][0][i].copy() for arm in ARMS}
                if not self.stable(q, X, {holder: g[holder]}):
                    continue
                cnt[3] += 1
                if not self.valid(q, X, g):
                    continue
                cnt[4] += 1
                # the free gripper leaves (or arrives at) its grasp here along its approach
                # axis: release poses at the edge of its arm's workspace are dropped now
                if self._retreat(holder, g, q, X) is not None:
                    cnt[5] += 1
                    out.append((q, X))
                    self.time_intersections += time.perf_counter() - t0
                    yield (q, X)
                    t0 = time.perf_counter()
                    if len(out) >= o.intersection_samples:
                        break
        self.time_intersections += time.perf_counter() - t0
        if budget and tries >= budget and cnt[5] == 0:
            self.empty_intersections.add(key)
        log.debug(
            "intersection %s / %s: %d samples from %d poses (box ok %d, holder IK %d, both IK %d, "
            "holder alone stable %d, collision-free and two-grip stable %d, free gripper's corridor "
            "clear %d)",
            g,
            holder,
            len(out),
            tries,
            *cnt,
        )

    # ------------------------------------------------------------ layer 4
    def _bimanual(self, path: list[Node], graph: GraspGraph, j: int) -> dict[str, int]:
        gn = graph.grasps[path[j]]
        return {"left": int(gn.left), "right": int(gn.right)}  # type: ignore[arg-type]

    def connect(
        self, path: list[Node], graph: GraspGraph, j: int, state: State, target: State
    ) -> list[Segment]:
        """Depth-first Connect from bimanual node path[j] at ``state`` to the target.

        Raises:
            ConnectFailed: with the deepest failing edge.
        """
        q, X = state
        g = self._bimanual(path, graph, j)
        u = path[j + 1]
        h = str(u[1])
        f = other(h)
        nxt = path[j + 2]
        gn = self._bimanual(path, graph, j + 2)
        is_target = nxt == ("T",)
        failure: ConnectFailed | None = None
        any1 = False
        shared = _Memo(self._target_candidates(gn, h, target)) if is_target else None
        barren = 0  # release poses in a row from which no next-grasp state was found
        empty: dict[tuple[Node, Node], int] = {}  # empty intersections met further on
        # the closed chain to a release pose is tracked from the current joints, so only
        # seeded IK solutions are of use there (no random restarts)
        cb = self.options.cbirrt_checks > 0
        # after the direct release: release states projected from this one onto the
        # holder's holding manifold, where the free arm also reaches its next grasp
        # id(release pose) -> (free arm's joints at its next grasp or None, joint path, the
        # pose itself: kept alive so that its id is not reused by a later pose)
        projected_at: dict[int, tuple[np.ndarray | None, list[np.ndarray], pin.SE3]] = {}

        def projected() -> Iterator[State]:
            seed = target[0][f] if is_target else None
            n = self.options.release_projections
            for s, qn, jp in self.projected_releases(state, g, h, gn[f], seed, n):
                projected_at[id(s[1])] = (qn, jp, s[1])
                yield s

        def next_seed(X1: pin.SE3, default: np.ndarray) -> np.ndarray:
            qn = projected_at.get(id(X1), (None, None, None))[0]
            return default if qn is None else qn

        for X1q, X1 in self.sample_intersection(
            g, h, first=_chain([state], projected()), restarts=cb, around=state
        ):
            if barren >= self.options.max_barren_releases:
                break
            any1 = True
            cc = None
            if id(X1) in projected_at:  # a projected release: along the projection's iterates
                jp = projected_at[id(X1)][1]
                cc = self._dense_closed_chain(q, X, jp, X1q, X1, g, "projection")
            if cc is None:
                cc = self.closed_chain(q, X, X1, g, X1q)
            if cc is None or not self.stable(cc[-1][0], X1, {h: g[h]}):
                log.debug("connect %s: no closed chain to a release pose", path[j])
                continue
            q1 = cc[-1][0]
            # intersections of (u, next bimanual): candidate states at the next grasp
            if is_target:
                tq, tX = target
                # regrasp where the free arm let go (X1), else at x, else sampled poses
                via = (
                    []
                    if X1 is tX
                    else self._regrasp_here(f, h, q1, X1, gn[f], next_seed(X1, tq[f]))
                )
                cand2 = _chain(self._target_candidates(gn, h, target, via, sample=False), shared)
            else:
                first = self._regrasp_here(f, h, q1, X1, gn[f], next_seed(X1, q1[f]))
                # sampled around the release state: the holder carries the board there
                cand2 = (
                    (s, [s]) for s in self.sample_intersection(gn, h, first=first, around=(q1, X1))
                )
            barren += 1
            for (q2, X2), tail in cand2:
                barren = 0
                self._check_time()
                segs = self._unimanual(h, g, gn, q1, X1, q2, X2)
                if segs is None:
                    continue
                out = [Segment("both", dict(g), {}, cc), segs]
                if is_target:
                    return [*out, Segment("both", dict(gn), {}, tail)]
                try:
                    return [*out, *self.connect(path, graph, j + 2, (q2, X2), target)]
                except RegraspTimeout:
                    raise
                except IntersectionEmpty as e:
                    # an empty intersection further on: empty from this state, as from the
                    # one before it, it is handed up (PlanRegrasp removes its edge)
                    empty[e.edge] = empty.get(e.edge, 0) + 1
                    if empty[e.edge] >= 2:
                        raise
                    failure = e
                except ConnectFailed as e:
                    failure = e
            if failure is None:
                failure = ConnectFailed((u, nxt), f"no motion in {u} from {path[j]} to {nxt}")
        if not any1:
            raise IntersectionEmpty((path[j], u), f"no stable intersection of {path[j]} and {u}")
        raise failure or ConnectFailed(
            (path[j], u), f"no closed-chain motion of {path[j]} to a release pose"
        )

    def _regrasp_here(
        self, f: str, h: str, q1: dict[str, np.ndarray], X1: pin.SE3, grasp: int, seed: np.ndarray
    ) -> list[State]:
        """The state with the holder still at q1 and the free arm f at ``grasp`` on the object at X1
        (IK seeded by ``seed``, else random restarts); empty when f does not reach it."""
        tg = (X1 * self.grasp_se3(grasp)).homogeneous[None]
        q, ok = dls_batch(self.kin[f], seed, tg, iterations=60)
        if ok[0]:
            return [({h: q1[h], f: q[0]}, X1)]
        sol = self.kin[f].solve(tg, self.rng, IKOptions(restarts=6, max_solutions=1))[0]
        return [({h: q1[h], f: sol[0]}, X1)] if sol else []

    def _target_candidates(
        self, gn: dict[str, int], h: str, target: State, via: list[State] = (), sample: bool = True
    ) -> Iterator[tuple[State, list[State]]]:
        """Intersection samples of (u, T), each reached from q_t backwards by a closed chain.

        Tried first: the target itself (regrasp at x), then the ``via`` states; then (unless
        ``sample`` is False) the target projected onto the holder's holding manifold
        (:meth:`projected_releases` run from q_t, ``regrasp_projections`` of them: the closed
        chain follows the projection's iterates back to q_t) and sampled poses."""
        tq, tX = target
        # id(regrasp pose) -> (joint path, the pose: kept alive so that its id stays unique)
        projected_at: dict[int, tuple[list[np.ndarray], pin.SE3]] = {}

        def projected() -> Iterator[State]:
            n = self.options.regrasp_projections
            for s, _, jp in self.projected_releases(target, gn, h, None, None, n):
                projected_at[id(s[1])] = (jp, s[1])
                yield s

        if sample:
            # tracked backwards from the target's joints: seeded IK only, as above
            gen = self.sample_intersection(
                gn,
                h,
                first=_chain([target, *via], projected()),
                restarts=self.options.cbirrt_checks > 0,
                around=target,
            )
        else:
            gen = (
                s for s in via if self.valid(s[0], s[1], gn) and self.stable(s[0], s[1], {h: gn[h]})
            )
        for s in gen:
            if s[1] is tX:
                yield s, [target]
                continue
            back = None
            if id(s[1]) in projected_at:
                back = self._dense_closed_chain(
                    tq, tX, projected_at[id(s[1])][0], s[0], s[1], gn, "regrasp projection"
                )
            if back is None:
                back = self.closed_chain(tq, tX, s[1], gn, s[0])
            if back is not None and self.stable(back[-1][0], s[1], {h: gn[h]}):
                yield back[-1], back[::-1]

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

    def _unimanual(
        self,
        h: str,
        g: dict[str, int],
        gn: dict[str, int],
        q1: dict[str, np.ndarray],
        X1: pin.SE3,
        q2: dict[str, np.ndarray],
        X2: pin.SE3,
    ) -> Segment | None:
        """Release the free arm at X1, carry the object to X2 with h, regrasp at gn."""
        f = other(h)
        hold = {h: g[h]}
        # 1. the free arm retreats from its grasp
        states = self._retreat(h, g, q1, X1)
        if states is None:
            log.debug("unimanual %s: no clear straight retreat of the %s gripper", gn, f)
            return None
        cur = dict(states[-1][0])
        # 2. the holding arm carries the object
        if np.max(np.abs(q2[h] - cur[h])) > 1e-9:
            tr = self.transfer(h, cur, g[h], q2[h])
            if tr is None:
                # the free arm waits a few cm from the board, in the way of a board that
                # turns: it first moves out to its side posture, then the holder carries
                park = self.free_arm(f, cur, X1, hold, None, np.array(SIDE_POSTURE[f]), None)
                if park is not None:
                    tr = self.transfer(h, dict(park[-1][0]), g[h], q2[h])
                    if tr is not None:
                        states.extend(park[1:])
            if tr is None:
                log.debug("unimanual %s: no transfer by the %s arm", gn, h)
                return None
            states.extend(tr[1:])
            cur = dict(tr[-1][0])
        Xc = states[-1][1]
        if not np.allclose(Xc.homogeneous, X2.homogeneous, atol=1e-3):
            return None
        # 3. the free arm moves to its pre-grasp at X2 and approaches
        fm = self.free_arm(f, cur, X2, hold, None, q2[f], gn[f])
        if fm is None:
            log.debug("unimanual %s: no free motion of the %s arm to its new grasp", gn, f)
            return None
        states.extend(fm[1:])
        return Segment(h, dict(hold), {f: [g[f], gn[f]]}, states)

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
        out = [q_from.copy()]
        for k in range(1, n + 1):
            if k == n:
                nq = q_to.copy()
            else:
                nq = dls(self.kin[arm], q_from + (q_to - q_from) * (k / n), T, 40)
            if nq is None or np.max(np.abs(nq - out[-1])) > self.options.max_joint_jump:
                return None
            if not ok(nq):
                return None
            out.append(nq)
        return out

    # ------------------------------------------------------------ layer 2
    def plan_regrasp(
        self,
        start: State,
        start_grasps: tuple[int, int],
        target: State,
        target_grasps: tuple[int, int],
    ) -> RegraspResult:
        """PlanRegrasp(q_s, q_t): grasp graph, shortest sequence, Connect; drop failing edges.

        Raises:
            ConnectFailed: every grasp sequence tried failed (the last failure).
            PlanningTimeout: the time budget ran out.
        """
        self._start_regrasp_budget()
        if tuple(start_grasps) == tuple(target_grasps) and np.allclose(
            start[1].homogeneous, target[1].homogeneous
        ):
            g = dict(zip(ARMS, map(int, start_grasps), strict=True))
            sm = self.self_motion(start, target, g)
            if sm is not None:
                return RegraspResult((Segment("both", g, {}, sm),), (("S",), ("T",)), False, 0)
        n = len(self.grasps)
        k = self.options.extra_grasps
        extra = {
            arm: [int(x) for x in self.rng.choice(n, size=min(k, n), replace=False)] for arm in ARMS
        }
        graph = GraspGraph(
            start_grasps, target_grasps, extra["left"], extra["right"], self.grasps.compatible
        )
        # Prefer the order of releases in which the holding grippers hold the object alone
        # where it is (a direct regrasp, no intermediate pose): rank the unimanual nodes next
        # to S by the releases that order makes at x without a holder able to hold alone.
        sq, X0 = start
        tq, Xt = target

        def alone(q: dict[str, np.ndarray], X: pin.SE3, arm: str, g: int) -> bool:
            return self.stable(q, X, {arm: g})

        sl, sr = map(int, start_grasps)
        tl, tr = map(int, target_grasps)
        pen = {
            # right holds first (start's right), then the new left (target's left)
            ("U", "right", sr): (not alone(sq, X0, "right", sr)) + (not alone(tq, Xt, "left", tl)),
            ("U", "left", sl): (not alone(sq, X0, "left", sl)) + (not alone(tq, Xt, "right", tr)),
        }
        if sl == tl:  # only the right gripper moves: the left holds throughout
            pen[("U", "left", sl)] = float(not alone(sq, X0, "left", sl))
        if sr == tr:
            pen[("U", "right", sr)] = float(not alone(sq, X0, "right", sr))

        def rank(b: Node) -> float:
            return float(pen.get(b, 0.0))

        last: ConnectFailed | None = None
        shortest = None
        extra = self.options.max_extra_releases
        for attempt in range(1, self.options.max_graph_attempts + 1):
            path = graph.shortest_path(rank)
            if path is None:
                break
            shortest = shortest or len(path)
            if extra is not None and len(path) > shortest + 2 * extra:
                log.debug("grasp sequence %s: more releases than allowed, giving up", path)
                break
            log.debug("grasp sequence (attempt %d): %s", attempt, path)
            try:
                segs = self.connect(path, graph, 0, start, target)
            except RegraspTimeout:
                raise
            except ConnectFailed as e:
                log.debug("connect failed at %s: %s", e.edge, e.reason)
                graph.remove_edge(*e.edge)
                last = e
                continue
            X = start[1]
            inter = any(
                not np.allclose(s[1].homogeneous, X.homogeneous, atol=1e-6)
                for seg in segs
                for s in seg.states
            )
            return RegraspResult(tuple(segs), tuple(path), inter, attempt)
        if last is None:
            last = ConnectFailed((("S",), ("T",)), "the grasp graph has no path from q_s to q_t")
        raise last

    def approach_from_start(
        self, q0: dict[str, np.ndarray], X: pin.SE3, target: State, grasps: tuple[int, int]
    ) -> list[Segment]:
        """q_0 -> q_1: each arm in turn moves freely into its grasp; the object waits at x.

        The board is held at x by someone else (handed over at the first grasp):
        segments with ``holding: none``; the left arm goes first.
        """
        self._start_regrasp_budget()
        q = {a: np.asarray(q0[a], dtype=float) for a in ARMS}
        segs = []
        done: frozenset[str] = frozenset()
        for arm, gi in zip(ARMS, grasps, strict=True):
            fm = self.free_arm(arm, q, X, {}, None, target[0][arm], gi, done)
            done = done | {arm}
            if fm is None:
                raise ConnectFailed(
                    (("q0",), ("S",)),
                    f"the {arm} arm found no free motion from q_0 to its first grasp",
                )
            segs.append(
                Segment("none", {}, {a: [g] for a, g in zip(ARMS, grasps, strict=True)}, fm)
            )
            q = dict(fm[-1][0])
        return segs


def reversed_regrasp(res: RegraspResult) -> RegraspResult:
    """The regrasp from q_t back to q_s: the same states in reverse order.

    Every state keeps its holding grasps, so it stays collision-free and stable; a free
    gripper that left its grasp now approaches it along the same corridor. The grasp path
    is reversed with S and T swapped. Drilling and cutting alternate between forces, so
    a sequence often regrasps from one configuration to another and back.
    """
    swap = {("S",): ("T",), ("T",): ("S",)}
    segs = tuple(
        Segment(
            s.holding,
            dict(s.grasps),
            {a: list(reversed(gs)) for a, gs in s.free_grasps.items()},
            list(reversed(s.states)),
        )
        for s in reversed(res.segments)
    )
    path = tuple(swap.get(n, n) for n in reversed(res.grasp_path))
    return RegraspResult(segs, path, res.intermediate_pose, 0)


def segment_to_dict(seg: Segment, grasps: GraspSet) -> dict:
    """The plan-file form of a segment (plus ``free_grasps``: corridors of a free gripper)."""

    def gp(g: int) -> dict:
        return {"pose_in_object": se3_to_pose(grasps.grasps[g].se3)}

    from forceplan.planner.regrasp.common import joints_dict

    return {
        "holding": seg.holding,
        "grasps": {a: gp(g) for a, g in seg.grasps.items()},
        "free_grasps": {a: [gp(g) for g in gs] for a, gs in seg.free_grasps.items()},
        "waypoints": [
            {"joint_positions": joints_dict(q), "object_pose": se3_to_pose(X)}
            for q, X in seg.states
        ],
    }
