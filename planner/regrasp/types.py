"""The regrasp layers' data: options, states, segments, results and typed failures.

* :class:`RegraspOptions`: the limits of layers 2-4 and of the outer loop's preferences.
* :data:`State`, :data:`Node`: a robot-object state and a grasp-graph node.
* :class:`Segment`, :class:`RegraspResult`: a planned regrasp t_i (Alg. 1, PlanRegrasp's
  answer), :func:`reversed_regrasp` and the plan-file form :func:`segment_to_dict`.
* Failures inside a regrasp, raised: :class:`ConnectFailed` (Connect could not link two grasps
  of G; PlanRegrasp removes the edge), :class:`IntersectionEmpty` (SampleIntersection found
  nothing), :class:`RegraspTimeout` (the regrasp's own budget ran out).
* Failures the outer loop keeps, as values: :class:`RegraspFailure` (a regrasp q_{i-1} -> q_i
  that could not be planned), :class:`VerificationFailure` (one the independent verifier
  rejected), :class:`BlamedRegrasp` (a failed regrasp with the configuration blamed for it)
  and :class:`ConfigurationCollides` (a configuration of Q that collides at x).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import se3_to_pose
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.regrasp.common import joints_dict

State = tuple[dict[str, np.ndarray], pin.SE3]
"""({arm: joints (7,)}, object pose in ``base``)."""

Node = tuple
"""``("S",)``, ``("T",)``, ``("B", left_grasp, right_grasp)`` or ``("U", arm, grasp)``."""


@dataclass(frozen=True)
class RegraspOptions:
    """Options of the regrasp layers (values: configs/defaults.yaml ``regrasp``, read by
    :meth:`defaults`).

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
            rejects, before planning motion, because
            :meth:`~forceplan.planner.regrasp.motion.release_checks.ReleaseChecks.release_ok` rules
            out one of its regrasps (0: no filter).
        release_filter_penalty: Cost, in gripper moves, the layered search then adds to
            each ruled-out release or regrasp of that configuration.
        release_projections: Release states Connect projects from the current bimanual state
            onto the holder's holding manifold
            (:meth:`~forceplan.planner.regrasp.intersection.SampleIntersection.projected_releases`),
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
            intermediate pose). With ``moves_first`` only its size among the other
            preferences matters (ties among the minimum-move sequences); without it, 1.01:
            one more gripper move is worth one direct regrasp instead of an intermediate
            pose.
        failure_penalty: Cost, in gripper moves, the outer loop adds to the blamed end of a
            regrasp that failed (leaving the start configuration, or entering the target, by
            the moved gripper), so that the search tries that configuration with other
            neighbours before it gives it up (Alg. 1 removes the failing edge, not the node).
        holder_failure_penalty: Cost, in gripper moves, the outer loop adds to a gripper's
            arm state as a holder (in every sampled configuration that shares it) when a
            regrasp failed at its first release held by that arm state, so that the search
            tries other holders before the same one again (0: only the failed configuration
            is penalised, by ``failure_penalty``).
        success_weight: Gripper moves per unit of log-odds of the learned regrasp-success
            prior (:mod:`~forceplan.planner.regrasp.success_model`), which replaces the
            hand-set release and corridor costs where no grip holds the board alone at x
            (0: the hand-set costs everywhere).
        regrasp_projections: Like ``release_projections``, on the target's side: regrasp
            states projected from q_t onto the holder's holding manifold
            (:meth:`~forceplan.planner.regrasp.connect.RegraspPlanner._target_candidates`), tried
            after the target itself and
            before sampled poses (0: none).
        max_extra_releases: Grasp sequences with more than this many releases beyond the
            first (shortest) sequence's are not tried: PlanRegrasp fails instead and the outer
            loop searches another stable sequence (None: no bound).
        max_config_failures: Failed regrasps blamed on one configuration before the outer
            loop removes it from the layered graph.
        execution_weight: Weigh each gripper move by its expected execution time as well
            as counting it: the layered search adds this many gripper moves per second of
            the moved arm's expected travel, estimated as the time at the URDF's velocity
            limits from its grasp posture to the side posture and from there to its next
            grasp (a proxy: the free arm's path is planned only later). 0: moves only (the
            paper's cost).
        moves_first: The layered search minimises gripper moves first: every preference
            above (release, corridor, filter and failure penalties, expected travel) only
            breaks ties among the sequences with the fewest moves over the configurations
            still allowed, so a sequence with more moves is taken only once every
            minimum-move one has lost a configuration (removed after
            ``max_config_failures`` failed regrasps, or colliding at x), or until
            ``moves_first_failures`` regrasps have failed. False: the penalties are traded
            against moves at their face value in gripper moves.
        both_move_penalty: Cost, in gripper moves, the outer loop's layered search adds to a
            regrasp that moves both grippers at once (it releases twice in one PlanRegrasp);
            with ``moves_first`` it only breaks ties, so that the search splits such a regrasp
            into two one-gripper regrasps where a configuration in between resists the forces
            between. On the heavy (0.4 kg) board's Table II tasks of seed 411, 46% of the
            two-gripper regrasps planned, against 75% of the one-gripper ones, and they
            spent half the regrasp time for a fifth of the planned regrasps (0: no
            preference).
        moves_first_failures: Failed regrasps (blamed on any configuration) after which the
            layered search counts the penalties at face value again, so that a dearer
            sequence avoiding the regrasps that failed may be taken (None: never; heavy
            drilling & cutting, seed 100, task 0: five regrasps of 3-move sequences failed,
            14-25 s each under load, before the budget ran out, where a 4-move sequence plans).
        cover_samples: Where the outer loop's samples leave a force that no sample resists,
            up to this many pairs that resist it, drawn among every compatible,
            collision-free pair at x that holds the board against its weight alone, join
            the samples (0: none; the task then fails as infeasible among the samples).
        cover_rounds: After failed regrasps removed configurations, the times per task the
            samples are completed again the same way where a force is left with no allowed
            sample (the search otherwise gives up while the task may be feasible).
        regrasp_checks: Budget of one regrasp (PlanRegrasp) in state validity checks
            (counted in checks so that plans do not depend on the machine's speed); when it
            runs out the regrasp fails and the outer loop searches another stable sequence.
            Projection iterations and batched IK problems are counted in the same units
            (:data:`~forceplan.planner.regrasp.motion.context.WORK_PROJECTION_ITERATION`,
            :data:`~forceplan.planner.regrasp.motion.context.WORK_IK_PROBLEM`). 20,000: on the
            heavy board's Table II run the planned regrasps spent at most 14,100 (95% under
            10,100) and the failed ones stopped after 6-27 s.
    """

    intersection_samples: int
    pose_tries: int
    extra_grasps: int
    max_graph_attempts: int
    rrt_checks: int
    rrt_retries: int
    closed_chain_rrt: bool
    approach_depth: float
    workspace_lo: tuple[float, float, float]
    workspace_hi: tuple[float, float, float]
    max_joint_jump: float
    max_barren_releases: int
    limit_avoidance: float
    release_penalty: float
    regrasp_checks: int
    cbirrt_checks: int
    release_filter_rounds: int
    release_filter_penalty: float
    failure_penalty: float
    max_config_failures: int
    max_extra_releases: int | None
    regrasp_projections: int
    release_filter_min_pass: float
    release_projections: int
    execution_weight: float
    moves_first: bool
    cover_samples: int
    cover_rounds: int
    moves_first_failures: int | None
    both_move_penalty: float
    holder_failure_penalty: float
    success_weight: float

    def __post_init__(self) -> None:
        for name in (
            "release_penalty",
            "release_filter_penalty",
            "failure_penalty",
            "holder_failure_penalty",
            "both_move_penalty",
            "execution_weight",
            "success_weight",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"regrasp.{name}: a finite number >= 0, got {v!r}")

    @classmethod
    def defaults(cls, **overrides) -> RegraspOptions:
        """configs/defaults.yaml's ``regrasp`` options, with ``overrides`` replaced."""
        from dataclasses import replace

        from forceplan.planner.config import load_defaults

        return replace(load_defaults().regrasp, **overrides)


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
    """Connect could not link two grasps of the sequence (carries the failing edge).

    Attributes:
        edge: The failing edge of the grasp sequence G.
        reason: Why, in words.
        holder: ``left`` / ``right`` when the failure is the first release from q_s (the
            gripper of q_s that was to hold the object alone could not make it), else None.
        start_side: Set by PlanRegrasp when every grasp sequence it tried failed at an empty
            intersection of q_s's own grasp pair (its holder alone at any pose): a property
            of q_s's grasps, not of the target, so the start is to blame.
    """

    def __init__(self, edge: tuple[Node, Node], reason: str, holder: str | None = None) -> None:
        self.edge = edge
        self.reason = reason
        self.holder = holder
        self.start_side = False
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

    return {
        "holding": seg.holding,
        "grasps": {a: gp(g) for a, g in seg.grasps.items()},
        "free_grasps": {a: [gp(g) for g in gs] for a, gs in seg.free_grasps.items()},
        "waypoints": [
            {"joint_positions": joints_dict(q), "object_pose": se3_to_pose(X)}
            for q, X in seg.states
        ],
    }


@dataclass(frozen=True)
class RegraspFailure:
    """A regrasp q_{i-1} -> q_i the outer loop could not plan (its cached answer).

    Attributes:
        reason: Why, in words (the :class:`ConnectFailed` reason that ended PlanRegrasp).
        holder: The gripper of q_{i-1} that could not hold the object alone for the first
            release (:attr:`ConnectFailed.holder`), or None.
    """

    reason: str
    holder: str | None = None

    def __str__(self) -> str:
        return self.reason


@dataclass(frozen=True)
class VerificationFailure(RegraspFailure):
    """A planned regrasp whose motion the independent verifier rejected (``reason``: the
    verifier's first message); it counts as a failed regrasp."""

    def __str__(self) -> str:
        return f"its motion failed verification ({self.reason})"


@dataclass(frozen=True)
class BlamedRegrasp:
    """A failed regrasp r -> r+1 of a stable sequence and the configuration blamed for it.

    Attributes:
        regrasp: r: the regrasp from q_r to q_{r+1} (indices as the plan's trajectories).
        blamed: Index in the sequence of the blamed configuration (the regrasp's target, or
            its start when the start is the one that cannot let go).
        pair: (left, right) arm-state indices of the blamed configuration.
        forces: The forces the blamed configuration is stable against.
        failure: Why the regrasp failed.
    """

    regrasp: int
    blamed: int
    pair: tuple[int, int]
    forces: tuple[int, ...]
    failure: RegraspFailure

    def __str__(self) -> str:
        r = self.regrasp
        return (
            f"regrasp {r} -> {r + 1}: {self.failure} "
            f"(blamed: the configuration for forces {list(self.forces)})"
        )


@dataclass(frozen=True)
class ConfigurationCollides:
    """Configuration ``index`` (0-based) of the stable sequence collides at x (layer 1
    does not check collisions)."""

    index: int

    def __str__(self) -> str:
        return f"configuration {self.index + 1} collides at x"
