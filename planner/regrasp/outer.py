"""PlanStableSequence with regrasp motions (Alg. 1, outer loop).

Layer 1 (the lead's API) gives the stable sequence Q = (q_1 … q_p) at the
object pose x. Prepending the start q_0 (the task's ``start`` joints, or
:data:`DEFAULT_START`), every consecutive pair is regrasped with
:class:`forceplan.planner.regrasp.connect.RegraspPlanner`. When a regrasp q_{i-1} -> q_i
fails, configuration q_i is removed from the layered graph
(``search_layers(..., allowed=mask)``) and the sequence is searched again, so a
complete plan is found whenever one exists among the samples (within the time
budget); regrasps already planned are reused. Configurations that collide
at x (layer 1 does not check collisions) are removed the same way.

Regrasp-aware search. Alg. 1 learns which regrasps fail only by trying them;
here the layered search is also told, per arm state at x, what makes a regrasp
cheap to plan, so that it prefers those sequences (``RegraspOptions.release_penalty``
p, in gripper moves): a release held by a gripper that cannot hold the board
alone at x costs p (p/2 when its arm can at least turn the board to a pose where
it does, :func:`~forceplan.planner.regrasp.pose_tables.swing_ok_at_pose`), and a gripper
whose straight retreat or approach at x is blocked
(:func:`~forceplan.planner.regrasp.pose_tables.corridor_ok_at_pose`) costs p per such move.
Where no grip holds the board alone at x (the heavy board) and ``success_weight`` > 0, a
learned prior replaces these hand-set costs: a logistic model of a regrasp's success from
its holder's and its moving gripper's arm states, fitted to past regrasps
(:mod:`~forceplan.planner.regrasp.success_model`).
With ``RegraspOptions.moves_first`` (the default) these costs, and those the release
filter and failed regrasps add, only break ties among the sequences with the fewest
gripper moves (one move weighs more than all of a path's preferences together,
:meth:`MotionSequencePlanner._move_weight`): a sequence with more moves than layer 1's
minimum over the configurations still allowed is taken only once configurations of every
minimum-move sequence are removed (failed regrasps, collisions), or once
``moves_first_failures`` regrasps have failed (the costs then count at face value). Without
it they are
traded against moves at face value (p = 1.01: one extra move to avoid one such release),
and plans with motion averaged 45% more moves than layer 1's minimum on light random
drilling. Every regrasp is still planned and checked in full; these are only preferences.

Start q_0. The paper's q_0 is the robot already holding the object at x, so
when the task gives no ``start`` the plan begins at q_1 (the first
configuration) and has no approach trajectory. When the task gives a
``start`` (arm joints away from the board), the board is assumed to be handed
over at x (held there by someone else): each arm in turn moves freely from
q_0 into its first grasp (segments with ``holding: "none"``), as trajectory
``{"from": 0, "to": 1}``.

Trajectory indices: ``from``/``to`` index Q with q_0 the start, so trajectory
``{"from": i, "to": i+1}`` ends at ``configurations[i]`` of the plan file
(without a start the first trajectory is ``{"from": 1, "to": 2}``).

The loop is :class:`MotionSequencePlanner`; :func:`plan_with_motion` runs it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from forceplan.planner.config import load_defaults
from forceplan.planner.errors import InfeasibleTaskError, RegraspFailedError
from forceplan.planner.model.collision import collision_checker
from forceplan.planner.model.geometry import pose_to_se3, se3_to_pose
from forceplan.planner.model.robot import ARMS
from forceplan.planner.plan_types import Configuration, Plan, Trajectory
from forceplan.planner.regrasp.common import DEFAULT_START, joints_arrays, joints_dict
from forceplan.planner.regrasp.configurations import replaced_sample, reuse_postures, state_of
from forceplan.planner.regrasp.connect import RegraspPlanner
from forceplan.planner.regrasp.pose_tables import (
    corridor_ok_at_pose,
    holdable_at_pose,
    success_features_at_pose,
    swing_ok_at_pose,
)
from forceplan.planner.regrasp.release_filter import release_filter
from forceplan.planner.regrasp.sequence_regrasps import SequenceRegrasps
from forceplan.planner.regrasp.types import (
    BlamedRegrasp,
    ConfigurationCollides,
    RegraspOptions,
    RegraspResult,
    segment_to_dict,
)
from forceplan.planner.sequence.problem import (
    Layer1Problem,
    StableSequence,
    count_moves,
    raise_uncovered,
)
from forceplan.planner.sequence.search import LayeredPath, search_layers
from forceplan.planner.sequence.verdicts import LazyVerdicts
from forceplan.planner.task import Task

log = logging.getLogger(__name__)

#: Pairs drawn per configuration kept: the heavy board is held against its weight alone at
#: x by about a third of the pairs (the grip line must pass within 9 cm of the centre of mass).
GRAVITY_OVERSAMPLE = 4


@dataclass(frozen=True)
class MotionPlan:
    """A stable sequence with its regrasp trajectories.

    Attributes:
        sequence: The stable sequence Q actually used (after removals).
        problem: Layer-1 problem (arm states, grasps).
        trajectories: the plan file's ``trajectories`` list.
        timing_s: ``stable_sequence``, ``sample_intersections``, ``connect`` [s].
        regrasps: Per trajectory: ``from``, ``to``, ``intermediate_pose`` (the object left x),
            ``grasp_path`` (grasp sequence G), ``graph_attempts``.
        sequence_attempts: Layered-graph searches spent.
        layer1_gripper_moves: Layer 1's minimum gripper moves over the same samples
            (min-regrasp on the same pairs and stability, no regrasp-aware costs; None for
            greedy / random), the bound the moves of ``sequence`` are compared with.
        start: q_0 {joint: rad} (empty: the task gave none and the plan starts at q_1).
        planner: Layer-1 planner used.
        seed: Seed used.
    """

    sequence: StableSequence
    problem: Layer1Problem
    trajectories: list[dict]
    timing_s: dict[str, float]
    regrasps: list[dict]
    sequence_attempts: int
    start: dict[str, float] = field(default_factory=dict)
    layer1_gripper_moves: int | None = None
    planner: str = "min-regrasp"
    seed: int = 0

    def configurations(self) -> list[dict]:
        """The plan file's ``configurations``."""
        out = []
        g = self.problem.grasps
        for c in self.sequence.configurations:
            sl = self.problem.reach.states["left"][c.left]
            sr = self.problem.reach.states["right"][c.right]
            out.append(
                {
                    "forces": list(c.forces),
                    "object_pose": list(self.problem.task.pose),
                    "grasps": {
                        "left": {"pose_in_object": se3_to_pose(g.grasps[sl.grasp].se3)},
                        "right": {"pose_in_object": se3_to_pose(g.grasps[sr.grasp].se3)},
                    },
                    "joint_positions": joints_dict({"left": sl.q, "right": sr.q}),
                }
            )
        return out

    def to_plan(self, planner: str | None = None, seed: int | None = None) -> Plan:
        """The plan (``start``: q_0, only when the task gave one), its trajectories timed
        (:func:`forceplan.planner.regrasp.timing.time_plan`).

        Args:
            planner: Layer-1 planner recorded (default: the one this plan was made with).
            seed: Seed recorded (default: the one used).
        """
        from forceplan.planner.regrasp.timing import time_plan

        plan = Plan.from_parts(
            self.problem.task,
            self.planner if planner is None else planner,
            self.seed if seed is None else seed,
            [Configuration.from_dict(c) for c in self.configurations()],
            self.sequence.gripper_moves,
            trajectories=[Trajectory.from_dict(t) for t in self.trajectories],
            timing_s=dict(self.timing_s),
            start=dict(self.start) or None,
        )
        return time_plan(plan)

    def to_plan_dict(self) -> dict:
        """The plan-file dict of :meth:`to_plan` (``forceplan.plan/1``)."""
        return self.to_plan().to_dict()


class MotionSequencePlanner:
    """Alg. 1's outer loop (PlanStableSequence with motion) for one task.

    :meth:`plan` runs, in order: layer 1 (:meth:`_sample_configurations`: the sampled
    configurations and their stability, Alg. 1 line 1), the regrasp planner and the start
    (:meth:`_start`), the regrasp-aware costs of the layered search (:meth:`_regrasp_costs`),
    then the loop: search a stable sequence Q (:meth:`_search_sequence`, lines 2-3), drop a
    configuration that collides at x (:meth:`_colliding_configuration`), let the lazy release
    filter make dear the regrasps it rules out (:meth:`_release_filter_round`), plan the
    regrasps t_i (:class:`~forceplan.planner.regrasp.sequence_regrasps.SequenceRegrasps`,
    lines 4-5) and, when one fails, penalise or remove the configuration blamed for it
    (:meth:`_blame`, lines 6-8) and search again.

    Args: as :func:`plan_with_motion`.
    """

    #: The samples' stability decided lazily (min-regrasp); None: ``S`` is exact as it is.
    verdicts: LazyVerdicts | None = None
    _S: np.ndarray | None = None

    @property
    def S(self) -> np.ndarray | None:
        """The samples' stability against the forces, (n, m) bool: with lazy verdicts their
        optimistic matrix (:class:`~forceplan.planner.sequence.verdicts.LazyVerdicts`), else
        as set (None for greedy / random)."""
        return self.verdicts.optimistic if self.verdicts is not None else self._S

    @S.setter
    def S(self, value: np.ndarray | None) -> None:
        """An exact stability matrix (or None): it replaces any lazy verdicts."""
        self.verdicts = None
        self._S = value

    def __init__(
        self,
        task: Task,
        planner: str = "min-regrasp",
        seed: int = 0,
        time_limit: float | None = None,
        samples: int | None = None,
        options: RegraspOptions | None = None,
        max_sequence_attempts: int = 40,
        verify_each: bool = True,
    ) -> None:
        self.task = task
        self.planner = planner
        self.seed = seed
        self.time_limit = load_defaults().time_limit if time_limit is None else time_limit
        self.samples = samples
        self.options = options or RegraspOptions.defaults()
        self.max_sequence_attempts = max_sequence_attempts
        self.verify_each = verify_each

    def plan(self) -> MotionPlan:
        """Alg. 1: stable sequence, then regrasp motions, re-searching on failures.

        Returns / Raises: as :func:`plan_with_motion`.
        """
        t_start = time.perf_counter()
        self.deadline = t_start + self.time_limit
        self.rng = np.random.default_rng(self.seed)
        self.problem = Layer1Problem(self.task)
        self._sample_configurations()
        #: Layer 1's minimum gripper moves over the same samples (None: greedy / random).
        self.layer1_gripper_moves = self._layer1_minimum()
        #: Time [s] of the layered search and its costs (``stable_sequence``).
        self.t_layer1 = time.perf_counter() - t_start
        self._start()
        self._regrasp_costs()
        verify = self._verify_regrasp if self.verify_each else None
        self.regrasps = SequenceRegrasps(
            self.problem, self.rp, self.X, self.q0, self.time_limit, verify
        )
        self._reset_search()
        while self.attempts < self.max_sequence_attempts:
            self.attempts += 1
            seq, nodes = self._search_sequence()
            bad = self._colliding_configuration(seq)
            if bad is not None:
                self.last_failure = bad
                if self.S is None:
                    raise RegraspFailedError(str(bad), bad.index, bad.index + 1)
                c = seq.configurations[bad.index]
                self.allowed[self.row[(c.left, c.right)]] = False
                self.attempts -= 1  # a collision filter is not a regrasp attempt
                continue
            if self._release_filter_round(seq, nodes):
                self.attempts -= 1  # a filter round is not a regrasp attempt
                continue
            planned = self.regrasps.plan(seq, self.attempts)
            if not isinstance(planned, BlamedRegrasp):
                return self._motion_plan(seq, *planned)
            self._blame(planned, seq, nodes)
        raise RegraspFailedError(
            f"gave up after {self.attempts} sequence searches; last failure: "
            f"{self._last_failure_text()}",
            -1,
            -1,
        )

    def _reset_search(self) -> None:
        """The outer loop's state before its first search: the filters' verdicts, the
        penalties and failures per sample (none yet) and the counters."""
        #: Release filter verdicts by (left, right, holder).
        self.rel_ok: dict[tuple, bool] = {}
        n = len(self.pairs)
        self.leave_extra = np.zeros((n, 2))
        self.enter_extra = np.zeros((n, 2))
        # failed regrasps: penalties on the blamed ends, and failures per configuration
        self.fail_leave = np.zeros((n, 2))
        self.fail_enter = np.zeros((n, 2))
        self.failures = np.zeros(n, dtype=int)
        self.coll_ok: dict[tuple[int, int], bool] = {}
        #: Hold-cost penalties per (gripper index, arm state) that failed as the first holder.
        self.holder_fail: dict[tuple[int, int], float] = {}
        #: Times the samples were completed after removals (:meth:`_recover_forces`).
        self.recovers = 0
        self.last_failure: BlamedRegrasp | ConfigurationCollides | None = None
        self.attempts = 0

    def _last_failure_text(self) -> str:
        return "no sequence" if self.last_failure is None else str(self.last_failure)

    def _sample_configurations(self) -> None:
        """Layer 1's samples: ``pairs`` (n, 2) of arm-state indices, their stability ``S``
        against the forces (n, m) bool, ``row`` (pair -> index in ``pairs``); for ``greedy``
        / ``random`` the one sequence ``seq0`` (and ``S`` None). For min-regrasp ``S`` is
        ``verdicts.optimistic``: the verdicts the cheap stages leave open count stable until a
        search needs them (:class:`~forceplan.planner.sequence.verdicts.LazyVerdicts`); which
        forces the samples resist is exact. ``checks``: the (configuration, force) pairs
        checked for the pairs added to cover forces (``verdicts`` counts its own).

        Raises:
            InfeasibleTaskError: no sampled configuration holds the board at x, or the
                forces are not covered.
            ValueError: an unknown planner.
        """
        task, problem, planner = self.task, self.problem, self.planner
        n = self.samples or problem.defaults.samples
        self.seq0: StableSequence | None = None
        if planner == "min-regrasp":
            # n configurations that hold the board against its weight alone at x: drawn from
            # one uniform stream of pairs (the first n of them that do), so for the light
            # board, which nearly every pair holds, these are nearly the first n pairs drawn
            cand = problem.sample_pairs(GRAVITY_OVERSAMPLE * n, self.rng)
            pairs = self._first_holding(cand, n)
            if len(pairs) == 0:
                raise InfeasibleTaskError(
                    f"none of the {len(cand)} sampled configurations holds the board against "
                    f"its weight alone at x ({task.board.mass} kg)"
                )
            log.info(
                "%d configurations hold the board against its weight alone (of %d drawn)",
                len(pairs),
                len(cand),
            )
            # verdicts decided where the searches need them (module doc of verdicts)
            verdicts = self.verdicts = LazyVerdicts(problem.table(pairs), problem.wrenches)
            verdicts.prove_columns()  # which forces the samples resist: exact
            checks = 0
            if not verdicts.optimistic.any(axis=0).all():
                n0 = len(pairs)
                pairs, S, checks = self._cover_forces(pairs, verdicts.optimistic, checks)
                verdicts.extend(S[n0:])
            raise_uncovered(
                task,
                verdicts.optimistic,
                len(pairs),
                "that hold the board against its weight alone"
                + ("" if self.options.cover_samples == 0 else " (every collision-free pair tried)"),
            )
            row = {(int(a), int(b)): i for i, (a, b) in enumerate(pairs)}
        elif planner in ("greedy", "random"):
            from forceplan.planner.sequence import plan_stable_sequence

            self.S = None  # and no lazy verdicts
            self.seq0, self.problem = plan_stable_sequence(task, planner, self.seed, self.samples)
            pairs = np.array([[c.left, c.right] for c in self.seq0.configurations])
            checks, row = self.seq0.stability_checks, {}
        else:
            raise ValueError(f"unknown planner {planner!r}")
        self.pairs, self.checks, self.row = pairs, checks, row

    def _first_holding(self, cand: np.ndarray, n: int) -> np.ndarray:
        """The first n pairs of ``cand`` (in order) that hold the board against its weight
        alone at x, checked a block at a time: the first block a tenth larger than n (nearly
        every pair holds the light board), then the rest.

        Args:
            cand: Pairs drawn. Shape (N, 2) int.
            n: How many to keep.

        Returns:
            Shape (n', 2) int, n' <= n.
        """
        first = min(len(cand), n + n // 10 + 1)
        holds = self.problem.gravity_stability(cand[:first])
        if holds.sum() < n and first < len(cand):
            holds = np.concatenate([holds, self.problem.gravity_stability(cand[first:])])
        return cand[: len(holds)][holds][:n]

    def _cover_forces(
        self, pairs: np.ndarray, S: np.ndarray, checks: int
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """Complete the samples where they leave a force unresisted: among *every*
        compatible, collision-free pair at x that holds the board against its weight alone,
        up to ``cover_samples`` of those that resist it (drawn at random) join the samples.
        A force that no such pair resists stays uncovered: the task is then infeasible with
        motion at x (the caller raises). The pairs are checked in a random order, 2,000 at a
        time, until each such force has ``cover_samples`` of them (or every pair is checked).
        Measured: on 2 of 5 heavy (0.4 kg) tick-drilling tasks of seed 100 a drill near a
        short edge was resisted by none of the 1,500 samples, though not proved infeasible.

        Args:
            pairs: The samples. Shape (n, 2) int.
            S: Their stability against the forces. Shape (n, m) bool.
            checks: Verdicts decided so far.

        Returns:
            (pairs, S, checks) with the added pairs appended.
        """
        k = self.options.cover_samples
        if k == 0:
            return pairs, S, checks
        problem = self.problem
        todo = np.flatnonzero(~S.any(axis=0))
        allp = np.argwhere(problem.reach.free_matrix())
        have = {(int(a), int(b)) for a, b in pairs}
        allp = allp[[(int(a), int(b)) not in have for a, b in allp]]
        # in a random order, a chunk at a time, until each force has k (or all are checked)
        allp = allp[self.rng.permutation(len(allp))]
        found: list[list[np.ndarray]] = [[] for _ in todo]
        n_found = np.zeros(len(todo), dtype=int)
        tried = 0
        for s0 in range(0, len(allp), 2000):
            need = np.flatnonzero(n_found < k)
            if not need.size:
                break
            c = allp[s0 : s0 + 2000]
            c = c[problem.gravity_stability(c)]
            tried += len(c)
            if not len(c):
                continue
            col = problem.table(c).check(problem.wrenches[todo[need]])
            checks += col.size
            for jj, j in enumerate(need):
                hit = c[col[:, jj]][: k - n_found[j]]
                found[j].append(hit)
                n_found[j] += len(hit)
        if not n_found.any():
            return pairs, S, checks
        extra = np.unique(np.vstack([h for f in found for h in f]), axis=0)
        S_extra, c_extra = problem.stability(extra)
        log.info(
            "%d forces resisted by no sample: %d pairs that resist them added (%d pairs "
            "holding the board alone checked)",
            len(todo),
            len(extra),
            tried,
        )
        return np.vstack([pairs, extra]), np.vstack([S, S_extra]), checks + c_extra

    def _recover_forces(self) -> bool:
        """After configurations were removed from the layered graph: where a force is
        resisted by no sample still allowed, add pairs that resist it
        (:meth:`_cover_forces`, never a removed pair again), with their regrasp-aware
        costs, so the search goes on instead of giving up while the task may still be
        feasible. At most ``cover_rounds`` times per task.

        Returns:
            Whether pairs were added.
        """
        o = self.options
        if self.S is None or o.cover_samples == 0 or self.recovers >= o.cover_rounds:
            return False
        if self.verdicts is not None:
            self.verdicts.prove_columns(self.allowed)
        live = self.S & self.allowed[:, None]
        if live.any(axis=0).all():  # every force has a sample: the removals cut the links
            return False
        self.recovers += 1
        n0 = len(self.pairs)
        pairs, S, checks = self._cover_forces(self.pairs, live, self.checks)
        if len(pairs) == n0:
            return False
        n1 = len(pairs) - n0
        log.info("removals left a force without a sample: %d pairs added", n1)
        self.pairs, self.checks = pairs, checks
        if self.verdicts is not None:
            self.verdicts.extend(S[n0:])
        else:
            self.S = np.vstack([self.S, S[n0:]])
        self.row.update({(int(a), int(b)): n0 + i for i, (a, b) in enumerate(pairs[n0:])})
        self.allowed = np.concatenate([self.allowed, np.ones(n1, dtype=bool)])
        for name in ("leave_extra", "enter_extra", "fail_leave", "fail_enter"):
            setattr(self, name, np.vstack([getattr(self, name), np.zeros((n1, 2))]))
        self.failures = np.concatenate([self.failures, np.zeros(n1, dtype=int)])
        rounds = self.release_rounds
        self._regrasp_costs()  # hold_cost, leave / enter priors, travel of every pair, the new ones too
        for (k_h, s_h), pen in self.holder_fail.items():
            self._add_hold_cost(k_h, s_h, pen)
        self.release_rounds = rounds
        return True

    def _layer1_minimum(self) -> int | None:
        """Layer 1's min-regrasp gripper moves over ``pairs`` and ``S``: the plain layered
        search (every sample allowed, no regrasp-aware costs), None for greedy / random."""
        if self.S is None:
            return None
        path = self._search(lambda S: search_layers(S, self.pairs, np.array([1.0, 1.0])))
        return None if path is None else int(round(path.cost))

    def _search(self, search: Callable[[np.ndarray], LayeredPath | None]) -> LayeredPath | None:
        """An exact layered search over the samples' stability: over ``S`` as it is, or,
        with verdicts decided lazily, resolving those its path uses until it uses certified
        ones only (:meth:`LazyVerdicts.search`)."""
        if self.verdicts is None:
            return search(self.S)
        return self.verdicts.search(search)

    def _stability_checks(self) -> int:
        """(configuration, force) pairs checked for the samples, those added included: every
        pair of their stability matrix, as layer 1 counts them."""
        return self.checks + (self.verdicts.checks if self.verdicts is not None else 0)

    def _start(self) -> None:
        """The regrasp planner ``rp``, the object pose ``X``, the start ``q0`` (None: the plan
        starts at q_1) and ``allowed`` (configurations the search may use).

        Raises:
            RegraspFailedError: q_0 collides, or a configuration of the greedy / random
                sequence cannot hold the board against its weight alone at x.
        """
        task, problem = self.task, self.problem
        robot = problem.robot
        self.checker = collision_checker(robot, task.board.shape, tuple(task.board.size))
        self.rp = RegraspPlanner(
            robot,
            task.board,
            problem.grasps,
            problem.box,
            self.checker,
            self.rng,
            self.options,
            self.deadline,
        )
        self.X = pose_to_se3(np.array(task.pose))
        q0 = joints_arrays({**DEFAULT_START, **task.start}) if task.start else None
        self.q0 = q0
        hit = None if q0 is None else self.checker.collision(q0["left"], q0["right"], self.X)
        if hit is not None:
            raise RegraspFailedError(f"the start q_0 collides: {hit}", 0, 1)
        # Every configuration must hold the board against its weight alone at x: the forces
        # come and go, and each regrasp starts and ends there with no force acting.
        # min-regrasp drew only such pairs; the one greedy / random sequence is checked here.
        self.allowed = np.ones(len(self.pairs), dtype=bool)
        holds = self.allowed if self.S is not None else problem.gravity_stability(self.pairs)
        if not holds.all():
            i_c = int(np.flatnonzero(~holds)[0])
            raise RegraspFailedError(
                f"configuration {i_c + 1} of the {self.planner} sequence cannot hold the board "
                f"against its weight alone at x ({task.board.mass} kg)",
                i_c,
                i_c + 1,
            )

    def _regrasp_costs(self) -> None:
        """The regrasp-aware costs of the layered search (module doc), per sampled pair:
        ``hold_cost`` (n, 2) of a release held by each gripper, ``leave_prior`` and
        ``enter_prior`` (n, 2) of each gripper leaving or entering its arm state, in gripper
        moves (hand-set, or the learned regrasp-success prior where no grip holds the board
        alone at x and ``success_weight`` > 0); and ``release_rounds``, the filter rounds spent."""
        problem, pairs, X, o = self.problem, self.pairs, self.X, self.options
        # Which arm states hold the board alone at x (a release there is a direct regrasp):
        # among the minimum-move sequences the search prefers those whose regrasps are direct.
        t_direct = time.perf_counter()
        h = holdable_at_pose(problem, X)
        holdable = np.stack([h["left"][pairs[:, 0]], h["right"][pairs[:, 1]]], axis=1)
        # a holder that cannot hold alone at x costs a release penalty, half of it when it
        # can at least turn the board to a pose where it does (an intermediate pose is likely)
        sw = swing_ok_at_pose(problem, self.rp, X, h)
        swing = np.stack([sw["left"][pairs[:, 0]], sw["right"][pairs[:, 1]]], axis=1)
        self.hold_cost = o.release_penalty * np.where(holdable, 0.0, np.where(swing, 0.5, 1.0))
        # a gripper whose straight retreat / approach at x is blocked cannot be regrasped there
        cor = corridor_ok_at_pose(problem, self.rp, X)
        blocked = o.release_penalty * np.stack(
            [~cor["left"][pairs[:, 0]], ~cor["right"][pairs[:, 1]]], axis=1
        )
        #: Costs (n, 2) of each gripper leaving / entering its arm state, in gripper moves.
        self.leave_prior, self.enter_prior = blocked, blocked
        if o.success_weight > 0 and not (h["left"].any() or h["right"].any()):
            # no grip holds the board alone at x: the learned prior replaces the hand-set
            # costs, which do not separate the regrasps that plan from those that fail there
            from forceplan.planner.regrasp.success_model import RegraspSuccessModel, role_costs

            feats = success_features_at_pose(problem, self.rp, X, h, sw, cor)
            costs = role_costs(RegraspSuccessModel.load(), feats, pairs, o.success_weight)
            self.hold_cost = costs["hold"]
            self.leave_prior, self.enter_prior = costs["leave"], costs["enter"]
        self.travel = o.execution_weight * self._travel_seconds() if o.execution_weight else 0.0
        self.t_layer1 += time.perf_counter() - t_direct  # part of the layered search's costs
        self.release_rounds = 0
        if not (h["left"].any() or h["right"].any()):
            # no grip holds the board alone at x (the heavy board): every release needs an
            # intermediate pose, and the filter's straight closed chains pass about 2% of them
            # (it switched itself off after two rounds, ~6 s, on every heavy task): off at once
            log.info("release filter off: no arm state holds the board alone at x")
            self.release_rounds = o.release_filter_rounds

    def _travel_seconds(self) -> np.ndarray:
        """Expected travel of each gripper of each sampled pair, to or from the side posture,
        at the URDF's velocity limits (the slowest joint). Shape (n, 2) [s]."""
        from forceplan.planner.regrasp.common import SIDE_POSTURE

        out = np.zeros((len(self.pairs), 2))
        for k, arm in enumerate(ARMS):
            vmax = np.asarray(self.problem.robot.arms[arm].model.velocityLimit, dtype=float)
            side = np.asarray(SIDE_POSTURE[arm], dtype=float)
            states = self.problem.reach.states[arm]
            t = np.array([np.max(np.abs(st.q - side) / vmax) for st in states])
            out[:, k] = t[self.pairs[:, k]]
        return out

    def _search_sequence(self) -> tuple[StableSequence, np.ndarray | None]:
        """Alg. 1 lines 2-3: the next stable sequence Q and the search's chosen sample per
        force (None for greedy / random: their one sequence).

        Raises:
            RegraspFailedError: no stable sequence is left among the samples.
        """
        t1 = time.perf_counter()
        nodes = None
        if self.S is not None:
            path = self._layered_path()
            while path is None and self._recover_forces():
                path = self._layered_path()  # over the completed samples
            if path is None:
                raise RegraspFailedError(
                    f"no stable sequence left among the samples after removing "
                    f"{int((~self.allowed).sum())} configurations; last failure: "
                    f"{self._last_failure_text()}",
                    -1,
                    -1,
                )
            from forceplan.planner.sequence.min_regrasp import compress

            nodes = path.nodes
            confs = reuse_postures(self.problem, compress(nodes, self.pairs))
            seq = StableSequence(
                confs, count_moves(confs), self._stability_checks(), len(self.pairs), None, {}
            )
        else:
            seq = self.seq0
        self.t_layer1 += time.perf_counter() - t1
        return seq, nodes

    def _layered_path(self) -> LayeredPath | None:
        """The layered search over the allowed samples with the regrasp-aware costs."""
        leave = self.leave_prior + self.leave_extra + self.fail_leave + self.travel
        enter = self.enter_prior + self.enter_extra + self.fail_enter + self.travel
        w = self._move_weight(leave, enter)
        return self._search(
            lambda S: search_layers(
                S,
                self.pairs,
                np.array([w, w]),
                allowed=self.allowed,
                hold_cost=self.hold_cost,
                leave_cost=leave,
                enter_cost=enter,
                both_cost=self.options.both_move_penalty,
            )
        )

    def _move_weight(self, leave: np.ndarray, enter: np.ndarray) -> float:
        """The weight of one gripper move in the layered search: 1 (the preferences count
        at face value, in gripper moves) without ``moves_first`` or once
        ``moves_first_failures`` regrasps have failed; else one more than the largest sum
        of release, leave and enter costs over the m - 1 links of a path, so that one move
        outweighs them all together.

        Args:
            leave: Cost of each gripper leaving its state in each pair. Shape (n, 2).
            enter: Cost of each gripper entering it. Shape (n, 2).
        """
        o = self.options
        tol = o.moves_first_failures
        if not o.moves_first or (tol is not None and int(self.failures.sum()) >= tol):
            return 1.0
        per_link = 2.0 * float(np.max(self.hold_cost, initial=0.0))
        per_link += float(np.sum(np.max(leave, axis=0, initial=0.0)))
        per_link += float(np.sum(np.max(enter, axis=0, initial=0.0)))
        per_link += o.both_move_penalty
        return 1.0 + max(self.S.shape[1] - 1, 1) * per_link

    def _colliding_configuration(self, seq: StableSequence) -> ConfigurationCollides | None:
        """The first configuration of ``seq`` that collides at x (layer 1 does not check
        collisions), or None; memoised per arm-state pair."""
        for i, c in enumerate(seq.configurations):
            k = (c.left, c.right)
            if k not in self.coll_ok:
                q, _ = state_of(self.problem, c)
                self.coll_ok[k] = (
                    self.checker.collision(q["left"], q["right"], self.X, frozenset(ARMS)) is None
                )
            if not self.coll_ok[k]:
                return ConfigurationCollides(i)
        return None

    def _release_filter_round(self, seq: StableSequence, nodes: np.ndarray | None) -> bool:
        """The lazy release filter: each regrasp's holder must be able to hold alone at x or
        to turn the board with its partner to a pose where it does
        (:func:`~forceplan.planner.regrasp.release_filter.release_filter`); the ends it rules
        out are made dearer. Switched off for good once it rules out nearly every release.

        Returns:
            True when the layered search must run again first (the costs changed).
        """
        o = self.options
        if self.S is None or self.release_rounds >= o.release_filter_rounds:
            return False
        rel_ok = self.rel_ok
        passed = sum(rel_ok.values())
        if len(rel_ok) >= 20 and passed < o.release_filter_min_pass * len(rel_ok):
            # the filter rules out nearly every release (the heavy board): it no longer
            # tells them apart; drop it and what it added, and let the planner judge
            log.info("release filter off: %d of %d releases tested pass", passed, len(rel_ok))
            self.release_rounds = o.release_filter_rounds
            if self.leave_extra.any() or self.enter_extra.any():
                self.leave_extra[:] = 0.0
                self.enter_extra[:] = 0.0
                return True
            return False
        tr0 = time.perf_counter()
        hit = release_filter(
            self.problem, self.rp, seq, self.X, rel_ok, nodes, self.pairs, self.row
        )
        self.t_layer1 += time.perf_counter() - tr0
        log.info(
            "release filter round %d: %d ends ruled out (%d of %d tested pass)",
            self.release_rounds + 1,
            len(hit),
            sum(rel_ok.values()),
            len(rel_ok),
        )
        if not hit:
            return False
        self.release_rounds += 1
        for r_, j_, kind in hit:
            extra = self.leave_extra if kind == "leave" else self.enter_extra
            extra[r_, j_] += o.release_filter_penalty
        return True

    def _verify_regrasp(self, seq: StableSequence, i: int, res: RegraspResult) -> str | None:
        """The verifier's first message on trajectory i -> i+1 alone, or None when it passes."""
        from forceplan.planner.regrasp.verify import verify_trajectories

        problem = self.problem
        mp = MotionPlan(seq, problem, [], {}, [], 0)
        plan = {
            "task": problem.task.to_dict(),
            "configurations": mp.configurations(),
            "trajectories": [
                {
                    "from": i,
                    "to": i + 1,
                    "segments": [segment_to_dict(s, problem.grasps) for s in res.segments],
                }
            ],
        }
        errs = verify_trajectories(plan, max_messages=1)
        return errs[0] if errs else None

    def _blame(self, failed: BlamedRegrasp, seq: StableSequence, nodes: np.ndarray | None) -> None:
        """Alg. 1 lines 6-8: after a failed regrasp, remove the blamed configuration from the
        layered graph (after ``max_config_failures``, or when no gripper moves), else make
        the blamed end of the regrasp dearer so that the search tries it with other
        neighbours first.

        Raises:
            RegraspFailedError: for greedy / random, whose one sequence cannot be searched
                again.
        """
        o = self.options
        self.last_failure = failed
        r = failed.regrasp
        if self.S is None:
            raise RegraspFailedError(str(failed.failure), r, r + 1)
        k = failed.pair
        if k not in self.row:  # a posture reused by reuse_postures: blame the sample it replaced
            k = replaced_sample(nodes, self.pairs, failed.forces)
        rk = self.row[k]
        self.failures[rk] += 1
        confs_ = seq.configurations
        moved = (
            [j for j, a in enumerate(ARMS) if getattr(confs_[r - 1], a) != getattr(confs_[r], a)]
            if r >= 1
            else []
        )
        h = failed.failure.holder
        if h is not None and r >= 1 and o.holder_failure_penalty:
            # q_{r-1}'s gripper h could not hold the board alone for the first release: its
            # arm state is made a dearer holder in every configuration that shares it
            k_h = ARMS.index(h)
            s_h = int(getattr(confs_[r - 1], h))
            pen_h = o.holder_failure_penalty
            self.holder_fail[(k_h, s_h)] = self.holder_fail.get((k_h, s_h), 0.0) + pen_h
            self._add_hold_cost(k_h, s_h, pen_h)
        if self.failures[rk] >= o.max_config_failures or not moved:
            log.info("%s; removing that configuration and searching again", failed)
            self.allowed[rk] = False
        else:
            # the edge failed, not necessarily the configuration: make the blamed end dearer
            # so that the search tries it with other neighbours first
            log.info("%s; penalising that end of the regrasp and searching again", failed)
            pen = self.fail_leave if failed.blamed == r - 1 else self.fail_enter
            pen[rk, moved] += o.failure_penalty

    def _add_hold_cost(self, k: int, state: int, cost: float) -> None:
        """Add ``cost`` [gripper moves] to gripper k's hold cost in every sampled pair whose
        arm state k is ``state``."""
        self.hold_cost[self.pairs[:, k] == state, k] += cost

    def _motion_plan(
        self, seq: StableSequence, trajectories: list[dict], regrasps: list[dict]
    ) -> MotionPlan:
        """The plan of the sequence whose regrasps all connected, with per-layer timings."""
        t_int = self.rp.time_intersections
        timing = {
            "stable_sequence": self.t_layer1,
            "sample_intersections": t_int,
            "connect": max(0.0, self.regrasps.time_s - t_int),
        }
        start = joints_dict(self.q0) if self.q0 is not None else {}
        return MotionPlan(
            seq,
            self.problem,
            trajectories,
            timing,
            regrasps,
            self.attempts,
            start,
            layer1_gripper_moves=self.layer1_gripper_moves,
            planner=self.planner,
            seed=self.seed,
        )


def plan_with_motion(
    task: Task,
    planner: str = "min-regrasp",
    seed: int = 0,
    time_limit: float | None = None,
    samples: int | None = None,
    options: RegraspOptions | None = None,
    max_sequence_attempts: int = 40,
    verify_each: bool = True,
) -> MotionPlan:
    """Alg. 1: stable sequence, then regrasp motions, re-searching on failures.

    Args:
        task: The task (its ``start`` is q_0, joints it omits from :data:`DEFAULT_START`;
            None: the plan starts at q_1, see the module doc).
        planner: Layer-1 planner: ``min-regrasp`` (re-searched on failures) or ``greedy`` /
            ``random`` (one sequence, no re-search).
        seed: Seed of the one ``numpy.random.Generator`` used throughout.
        time_limit: Budget of the whole call [s] (default: configs' ``planning.time_limit``).
        samples: Layer-1 samples (default from configs).
        options: Regrasp layer options (default: configs' ``regrasp``).
        max_sequence_attempts: Layered-graph searches at most.
        verify_each: Check each planned regrasp with
            :func:`forceplan.planner.regrasp.verify.verify_trajectories` (the independent
            verifier) and treat a failure as a failed regrasp.

    Returns:
        The plan with trajectories and per-layer timings.

    Raises:
        InfeasibleTaskError: layer 1 finds no stable sequence.
        RegraspFailedError: no sequence among the samples could be connected (names the
            regrasp and why).
        PlanningTimeout: the budget ran out (names the regrasp in progress).
    """
    return MotionSequencePlanner(
        task, planner, seed, time_limit, samples, options, max_sequence_attempts, verify_each
    ).plan()


__all__ = [
    "DEFAULT_START",
    "MotionPlan",
    "MotionSequencePlanner",
    "plan_with_motion",
    "InfeasibleTaskError",
    "pin",
]
