"""PlanStableSequence with regrasp motions (Alg. 1, outer loop).

Layer 1 (the lead's API) gives the stable sequence Q = (q_1 … q_p) at the
object pose x. Prepending the start q_0 (the task's ``start`` joints, or
:data:`DEFAULT_START`), every consecutive pair is regrasped with
:class:`forceplan.planner.regrasp.motion.RegraspPlanner`. When a regrasp q_{i-1} -> q_i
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
it does, :func:`swing_ok_at_pose`), and a gripper whose straight retreat or
approach at x is blocked (:func:`corridor_ok_at_pose`) costs p per such move.
With p = 1.01 one extra gripper move is accepted to avoid one such regrasp, so
the sequences planned with motion may have more gripper moves than layer 1's
minimum (Table I is layer 1 alone). Every regrasp is still planned and checked
in full; these are only preferences.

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
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from forceplan.planner.errors import InfeasibleTaskError, PlanningTimeout, RegraspFailedError
from forceplan.planner.io import disk_cache_path, load_npz, save_npz
from forceplan.planner.model.collision import collision_checker
from forceplan.planner.model.geometry import pose_to_se3, se3_to_pose
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import SIDE_POSTURE, joints_arrays, joints_dict, other
from forceplan.planner.regrasp.motion import (
    ConnectFailed,
    RegraspOptions,
    RegraspPlanner,
    RegraspResult,
    RegraspTimeout,
    Segment,
    reversed_regrasp,
    segment_to_dict,
)
from forceplan.planner.sequence.problem import (
    Layer1Problem,
    SelectedConfiguration,
    StableSequence,
    count_moves,
    raise_uncovered,
)
from forceplan.planner.sequence.search import search_layers
from forceplan.planner.task import Task

log = logging.getLogger(__name__)

#: Default start q_0: arms out to the sides, grippers about 0.85 m left / right of the
#: base, clear of the board at the default pose and of the table [rad].
DEFAULT_START: dict[str, float] = joints_dict({a: np.array(v) for a, v in SIDE_POSTURE.items()})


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

    def to_plan(self, planner: str, seed: int) -> dict:
        """The whole plan-file dict (``start`` added: q_0, only when the task gave one)."""
        out = {
            "format": "forceplan.plan/1",
            "task": self.problem.task.to_dict(),
            "planner": planner,
            "seed": seed,
            "configurations": self.configurations(),
            "gripper_moves": self.sequence.gripper_moves,
            "trajectories": self.trajectories,
            "timing_s": dict(self.timing_s),
        }
        if self.start:
            out["start"] = dict(self.start)
        return out

    def to_plan_dict(self) -> dict:
        """:meth:`to_plan` with the planner and seed this plan was made with (the CLI's call)."""
        return self.to_plan(self.planner, self.seed)


def _state_of(
    problem: Layer1Problem, c: SelectedConfiguration
) -> tuple[dict[str, np.ndarray], tuple[int, int]]:
    sl = problem.reach.states["left"][c.left]
    sr = problem.reach.states["right"][c.right]
    return {"left": sl.q.copy(), "right": sr.q.copy()}, (sl.grasp, sr.grasp)


def reuse_postures(
    problem: Layer1Problem, confs: tuple[SelectedConfiguration, ...]
) -> tuple[SelectedConfiguration, ...]:
    """Where a gripper keeps its grasp but layer 1 switched its arm to another IK
    solution, keep the previous posture if the configuration stays collision-free and
    stable against the same forces (exact check); such a switch would need a release.

    Never adds a gripper move; merges configurations that become identical.
    """
    from forceplan.planner.stability.lp import ConfigurationCheck

    out: list[SelectedConfiguration] = [confs[0]]
    st = problem.reach.states
    for b in confs[1:]:
        a = out[-1]
        for arm in ARMS:
            sa, sb = getattr(a, arm), getattr(b, arm)
            if sa == sb or st[arm][sa].grasp != st[arm][sb].grasp:
                continue
            cand = (sa, b.right) if arm == "left" else (b.left, sa)
            if not problem.reach.compatible[cand] or not problem.reach.pair_free(*cand):
                continue
            chk = ConfigurationCheck(problem.grips(*cand), problem.box)
            if chk.check(problem.wrenches[list(b.forces)]).all():
                b = SelectedConfiguration(cand[0], cand[1], b.forces)
        if (b.left, b.right) == (a.left, a.right):
            out[-1] = SelectedConfiguration(a.left, a.right, a.forces + b.forces)
        else:
            out.append(b)
    return tuple(out)


def holdable_at_pose(problem: Layer1Problem, X: pin.SE3) -> dict[str, np.ndarray]:
    """Per arm state, whether its gripper alone holds the board against gravity at X
    (wrench box and joint efforts, exact closed form).

    Returns:
        arm -> shape (n_states,) bool, indexed like ``problem.reach.states[arm]``.
    """
    from forceplan.planner.stability.gravity import GravityStability

    st = GravityStability(problem.robot, problem.task.board, problem.box)
    return {
        arm: np.array(
            [
                st.stable(X, {arm: (problem.grasps.grasps[s.grasp].se3, s.q)})
                for s in problem.reach.states[arm]
            ],
            dtype=bool,
        )
        for arm in ARMS
    }


def corridor_ok_at_pose(
    problem: Layer1Problem, rp: RegraspPlanner, X: pin.SE3
) -> dict[str, np.ndarray]:
    """Per arm state, whether its gripper can retreat from (and so approach) its grasp at X
    along the straight corridor: IK tracks it and the arm clears the board and the scene
    (the other arm out at :data:`DEFAULT_START`'s side posture).

    Returns:
        arm -> shape (n_states,) bool, indexed like ``problem.reach.states[arm]``.
    """

    def compute() -> dict[str, np.ndarray]:
        side = joints_arrays(DEFAULT_START)
        out = {}
        for arm in ARMS:
            st = problem.reach.states[arm]
            if not st:
                out[arm] = np.zeros(0, dtype=bool)
                continue
            qs = np.array([s.q for s in st])
            out[arm] = rp.corridors_ok(arm, qs, X, [s.grasp for s in st], side[other(arm)])
        return out

    return _pose_table("corridor", problem, rp, False, compute)


def swing_ok_at_pose(
    problem: Layer1Problem, rp: RegraspPlanner, X: pin.SE3, holdable: dict[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """Per arm state that does not hold the board alone at X, whether its arm can turn the
    board to a pose where it does (:meth:`RegraspPlanner.swings_ok`); True where it holds
    at X already.

    Returns:
        arm -> shape (n_states,) bool, indexed like ``problem.reach.states[arm]``.
    """

    def compute() -> dict[str, np.ndarray]:
        rng = np.random.default_rng(_TABLE_SEED)
        out = {}
        for arm in ARMS:
            st = problem.reach.states[arm]
            ok = holdable[arm].copy()
            todo = np.flatnonzero(~ok)
            if todo.size:
                qs = np.array([st[i].q for i in todo])
                ok[todo] = rp.swings_ok(arm, qs, X, [st[i].grasp for i in todo], rng)
            out[arm] = ok
        return out

    return _pose_table("swing", problem, rp, True, compute)


#: Per-process tables that depend only on the pose, the board and the arm states:
#: the direct-regrasp heuristics of :func:`corridor_ok_at_pose` and :func:`swing_ok_at_pose`.
_POSE_TABLES: dict[tuple, dict[str, np.ndarray]] = {}
#: Version of the pose tables on disk: bump it when what they compute changes.
TABLE_CACHE_VERSION = 1


def _pose_table(
    kind: str,
    problem: Layer1Problem,
    rp: RegraspPlanner,
    mass_matters: bool,
    compute: Callable[[], dict[str, np.ndarray]],
) -> dict[str, np.ndarray]:
    """A pose table (arm -> shape (n_states,) bool), cached in the process and on disk
    (``$FORCEPLAN_CACHE/tables``, like the IK: ``FORCEPLAN_NO_DISK_CACHE=1`` disables it).

    The disk key holds everything the table is a function of: the board (its mass only when
    ``mass_matters``), the pose, every arm state's grasp and joints, the grasps, the wrench
    box, the regrasp options, the scene and :data:`TABLE_CACHE_VERSION`. About 7 s of a cold
    start of the heavy board's plan. A disk entry is used only when it holds this version's
    bool vector of the right length per arm (:func:`forceplan.planner.io.load_npz`).
    """
    bk = _board_key(problem)
    key = (kind, bk if mass_matters else bk[:2], tuple(problem.task.pose))
    if key in _POSE_TABLES:
        return _POSE_TABLES[key]
    b = problem.task.board
    head = (TABLE_CACHE_VERSION, kind, b.shape, tuple(b.size), tuple(b.com))
    head += (float(b.mass),) if mass_matters else ()
    head += (tuple(problem.task.pose), problem.box, rp.options, rp.checker.scene, _TABLE_SEED)
    raw = [repr(head).encode()]
    for arm in ARMS:
        st = problem.reach.states[arm]
        raw.append(np.array([s.grasp for s in st], dtype=np.int64).tobytes())
        raw.append(np.round(np.array([s.q for s in st]), 9).tobytes())
    raw.append(np.round(np.array([g.se3.homogeneous for g in problem.grasps.grasps]), 9).tobytes())
    path = disk_cache_path("tables", b"".join(raw))
    n = {arm: len(problem.reach.states[arm]) for arm in ARMS}
    # a bool vector per arm, one entry per arm state, of this version: anything else
    # (damaged, another version, another shape) is deleted with a warning and recomputed
    z = load_npz(
        path,
        version=TABLE_CACHE_VERSION,
        schema={arm: ("b", (f"n_{arm}",)) for arm in ARMS},
        dims={f"n_{arm}": n[arm] for arm in ARMS},
    )
    if z is not None:
        out = {arm: z[arm] for arm in ARMS}
    else:
        out = {arm: np.asarray(v, dtype=bool) for arm, v in compute().items()}
        if path is not None and not save_npz(path, out, version=TABLE_CACHE_VERSION):
            log.debug("pose table not written: %s", path)
    _POSE_TABLES[key] = out
    return out


#: Pairs drawn per configuration kept: the heavy board is held against its weight alone at
#: x by about a third of the pairs (the grip line must pass within 9 cm of the centre of mass).
GRAVITY_OVERSAMPLE = 4
#: Seed of the swing table's own draws (the table is a function of pose and board only).
_TABLE_SEED = 2018


def _board_key(problem: Layer1Problem) -> tuple:
    b = problem.task.board
    n = {arm: len(problem.reach.states[arm]) for arm in ARMS}
    return (b.shape, tuple(b.size), float(b.mass), tuple(b.com), n["left"], n["right"])


def _verify_regrasp(
    problem: Layer1Problem,
    seq: StableSequence,
    i: int,
    res: RegraspResult | list[Segment],
    q0: dict[str, np.ndarray] | None,
) -> str | None:
    """The verifier's first message on trajectory i -> i+1 alone, or None when it passes."""
    from forceplan.planner.regrasp.verify import verify_trajectories

    segs = res.segments if isinstance(res, RegraspResult) else tuple(res)
    mp = MotionPlan(seq, problem, [], {}, [], 0)
    plan = {
        "task": problem.task.to_dict(),
        "configurations": mp.configurations(),
        "trajectories": [
            {"from": i, "to": i + 1, "segments": [segment_to_dict(s, problem.grasps) for s in segs]}
        ],
    }
    errs = verify_trajectories(plan, max_messages=1)
    return errs[0] if errs else None


def _release_filter(
    problem: Layer1Problem,
    rp: RegraspPlanner,
    seq: StableSequence,
    X: pin.SE3,
    rel_ok: dict[tuple, bool],
    nodes: np.ndarray,
    pairs: np.ndarray,
    row: dict[tuple[int, int], int],
) -> list[tuple[int, int, str]]:
    """The regrasps of ``seq`` that :meth:`RegraspPlanner.release_ok` rules out.

    A regrasp moving gripper j is held by the other gripper k: its start configuration must
    release with holder k and its target configuration be regrasped with holder k (the same
    test, the closed chain run backwards). A regrasp moving both grippers passes when one of
    the two orders does. Results are memoised in ``rel_ok`` by (arm states, holder).

    Returns:
        (sample row, moved gripper index, ``leave`` | ``enter``) for each end that fails.
    """

    def ok(c, holder: str) -> bool:
        k = (c.left, c.right, holder)
        if k not in rel_ok:
            q, grasps = _state_of(problem, c)
            g = dict(zip(ARMS, map(int, grasps), strict=True))
            rel_ok[k] = rp.release_ok(q, X, g, holder)
        return rel_ok[k]

    def row_of(c) -> int:
        k = (c.left, c.right)
        if k in row:
            return row[k]
        return row[_replaced_sample(nodes, pairs, c.forces)]

    out: list[tuple[int, int, str]] = []
    confs = seq.configurations
    for a, b in zip(confs[:-1], confs[1:], strict=True):
        moved = [j for j, (x, y) in enumerate(((a.left, b.left), (a.right, b.right))) if x != y]
        if len(moved) == 1:
            j = moved[0]
            h = ARMS[1 - j]
            if not ok(a, h):
                out.append((row_of(a), j, "leave"))
            if not ok(b, h):
                out.append((row_of(b), j, "enter"))
        elif len(moved) == 2:
            orders = [(ok(a, ARMS[0]), ok(b, ARMS[1])), (ok(a, ARMS[1]), ok(b, ARMS[0]))]
            if not any(x and y for x, y in orders):
                for j in (0, 1):
                    if not ok(a, ARMS[1 - j]):
                        out.append((row_of(a), j, "leave"))
                    if not ok(b, ARMS[1 - j]):
                        out.append((row_of(b), j, "enter"))
    return out


def _replaced_sample(
    nodes: np.ndarray, pairs: np.ndarray, forces: tuple[int, ...]
) -> tuple[int, int]:
    """The layer-1 sample the search chose for the first of ``forces``."""
    p = pairs[nodes[forces[0]]]
    return int(p[0]), int(p[1])


def plan_with_motion(
    task: Task,
    planner: str = "min-regrasp",
    seed: int = 0,
    time_limit: float = 60.0,
    samples: int | None = None,
    options: RegraspOptions = RegraspOptions(),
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
        time_limit: Budget of the whole call [s].
        samples: Layer-1 samples (default from configs).
        options: Regrasp layer options.
        max_sequence_attempts: Layered-graph searches at most.
        verify_each: Check each planned regrasp with
            :func:`forceplan.planner.regrasp.verify.verify_trajectories` (the independent verifier) and
            treat a failure as a failed regrasp.

    Returns:
        The plan with trajectories and per-layer timings.

    Raises:
        InfeasibleTaskError: layer 1 finds no stable sequence.
        RegraspFailedError: no sequence among the samples could be connected (names the
            regrasp and why).
        PlanningTimeout: the budget ran out (names the regrasp in progress).
    """
    t_start = time.perf_counter()
    deadline = t_start + time_limit
    rng = np.random.default_rng(seed)
    problem = Layer1Problem(task)
    n = samples or problem.defaults.samples
    if planner == "min-regrasp":
        # n configurations that hold the board against its weight alone at x: drawn from
        # one uniform stream of pairs (the first n of them that do), so for the light board,
        # which nearly every pair holds, these are nearly the first n pairs drawn
        cand = problem.sample_pairs(GRAVITY_OVERSAMPLE * n, rng)
        pairs = cand[problem.gravity_stability(cand)][:n]
        if len(pairs) == 0:
            raise InfeasibleTaskError(
                f"none of the {len(cand)} sampled configurations holds the board against its "
                f"weight alone at x ({task.board.mass} kg)"
            )
        log.info(
            "%d configurations hold the board against its weight alone (of %d drawn)",
            len(pairs),
            len(cand),
        )
        S, checks = problem.stability(pairs)
        raise_uncovered(task, S, len(pairs), "that hold the board against its weight alone")
        row = {(int(a), int(b)): i for i, (a, b) in enumerate(pairs)}
    elif planner in ("greedy", "random"):
        from forceplan.planner.sequence import plan_stable_sequence

        seq0, problem = plan_stable_sequence(task, planner, seed, samples)
        pairs = np.array([[c.left, c.right] for c in seq0.configurations])
        S, checks, row = None, seq0.stability_checks, {}
    else:
        raise ValueError(f"unknown planner {planner!r}")
    t_layer1 = time.perf_counter() - t_start

    robot = problem.robot
    checker = collision_checker(robot, task.board.shape, tuple(task.board.size))
    rp = RegraspPlanner(
        robot, task.board, problem.grasps, problem.box, checker, rng, options, deadline
    )
    X = pose_to_se3(np.array(task.pose))
    q0 = joints_arrays({**DEFAULT_START, **task.start}) if task.start else None
    if q0 is not None and checker.collision(q0["left"], q0["right"], X) is not None:
        raise RegraspFailedError(
            f"the start q_0 collides: {checker.collision(q0['left'], q0['right'], X)}", 0, 1
        )
    # Every configuration must hold the board against its weight alone at x: the forces come
    # and go, and each regrasp starts and ends there with no force acting. min-regrasp drew
    # only such pairs; the one greedy / random sequence is checked here.
    allowed = np.ones(len(pairs), dtype=bool)
    holds = allowed if S is not None else problem.gravity_stability(pairs)
    if not holds.all():
        i_c = int(np.flatnonzero(~holds)[0])
        raise RegraspFailedError(
            f"configuration {i_c + 1} of the {planner} sequence cannot hold the board against its "
            f"weight alone at x ({task.board.mass} kg)",
            i_c,
            i_c + 1,
        )
    # Which arm states hold the board alone at x (a release there is a direct regrasp):
    # among the minimum-move sequences the search prefers those whose regrasps are direct.
    t_direct = time.perf_counter()
    h = holdable_at_pose(problem, X)
    holdable = np.stack([h["left"][pairs[:, 0]], h["right"][pairs[:, 1]]], axis=1)
    # a holder that cannot hold alone at x costs a release penalty, half of it when it can
    # at least turn the board to a pose where it does (an intermediate pose is likely)
    sw = swing_ok_at_pose(problem, rp, X, h)
    swing = np.stack([sw["left"][pairs[:, 0]], sw["right"][pairs[:, 1]]], axis=1)
    hold_cost = options.release_penalty * np.where(holdable, 0.0, np.where(swing, 0.5, 1.0))
    # a gripper whose straight retreat / approach at x is blocked cannot be regrasped there
    cor = corridor_ok_at_pose(problem, rp, X)
    blocked = options.release_penalty * np.stack(
        [~cor["left"][pairs[:, 0]], ~cor["right"][pairs[:, 1]]], axis=1
    )
    t_layer1 += time.perf_counter() - t_direct  # part of the layered search's costs
    release_rounds = 0
    if not (h["left"].any() or h["right"].any()):
        # no grip holds the board alone at x (the heavy board): every release needs an
        # intermediate pose, and the filter's straight closed chains pass about 2% of them
        # (it switched itself off after two rounds, ~6 s, on every heavy task): off at once
        log.info("release filter off: no arm state holds the board alone at x")
        release_rounds = options.release_filter_rounds
    cache: dict[tuple, RegraspResult | list[Segment] | str] = {}
    rel_ok: dict[tuple, bool] = {}
    leave_extra = np.zeros((len(pairs), 2))
    enter_extra = np.zeros((len(pairs), 2))
    # failed regrasps: penalties on the blamed ends, and failures per configuration
    fail_leave = np.zeros((len(pairs), 2))
    fail_enter = np.zeros((len(pairs), 2))
    failures = np.zeros(len(pairs), dtype=int)
    blame_from: set[tuple] = set()
    fails_from: dict[tuple, set[tuple[int, int]]] = {}  # failed regrasps' targets per start
    coll_ok: dict[tuple[int, int], bool] = {}
    last_fail = "no sequence"
    t_connect0 = 0.0
    attempts = 0
    while attempts < max_sequence_attempts:
        attempts += 1
        t1 = time.perf_counter()
        if S is not None:
            path = search_layers(
                S,
                pairs,
                np.array([1.0, 1.0]),
                allowed=allowed,
                hold_cost=hold_cost,
                leave_cost=blocked + leave_extra + fail_leave,
                enter_cost=blocked + enter_extra + fail_enter,
            )
            if path is None:
                raise RegraspFailedError(
                    f"no stable sequence left among the samples after removing "
                    f"{int((~allowed).sum())} configurations; last failure: {last_fail}",
                    -1,
                    -1,
                )
            from forceplan.planner.sequence.min_regrasp import compress

            confs = reuse_postures(problem, compress(path.nodes, pairs))
            seq = StableSequence(confs, count_moves(confs), checks, len(pairs), None, {})
        else:
            seq = seq0
        t_layer1 += time.perf_counter() - t1
        # collision-free at x?
        bad = None
        for i, c in enumerate(seq.configurations):
            k = (c.left, c.right)
            if k not in coll_ok:
                q, _ = _state_of(problem, c)
                coll_ok[k] = checker.collision(q["left"], q["right"], X, frozenset(ARMS)) is None
            if not coll_ok[k]:
                bad = (i, k)
                break
        if bad is not None:
            last_fail = f"configuration {bad[0] + 1} collides at x"
            if S is None:
                raise RegraspFailedError(last_fail, bad[0], bad[0] + 1)
            allowed[row[bad[1]]] = False
            attempts -= 1  # a collision filter is not a regrasp attempt
            continue
        # lazy release filter: each regrasp's holder must be able to hold alone at x or to
        # turn the board with its partner to a pose where it does (RegraspPlanner.release_ok)
        if S is not None and release_rounds < options.release_filter_rounds:
            passed = sum(rel_ok.values())
            if len(rel_ok) >= 20 and passed < options.release_filter_min_pass * len(rel_ok):
                # the filter rules out nearly every release (the heavy board): it no longer
                # tells them apart; drop it and what it added, and let the planner judge
                log.info("release filter off: %d of %d releases tested pass", passed, len(rel_ok))
                release_rounds = options.release_filter_rounds
                if leave_extra.any() or enter_extra.any():
                    leave_extra[:] = 0.0
                    enter_extra[:] = 0.0
                    attempts -= 1
                    continue
            else:
                tr0 = time.perf_counter()
                hit = _release_filter(problem, rp, seq, X, rel_ok, path.nodes, pairs, row)
                t_layer1 += time.perf_counter() - tr0
                log.info(
                    "release filter round %d: %d ends ruled out (%d of %d tested pass)",
                    release_rounds + 1,
                    len(hit),
                    sum(rel_ok.values()),
                    len(rel_ok),
                )
                if hit:
                    release_rounds += 1
                    for r_, j_, kind in hit:
                        extra = leave_extra if kind == "leave" else enter_extra
                        extra[r_, j_] += options.release_filter_penalty
                    attempts -= 1  # a filter round is not a regrasp attempt
                    continue
        # regrasps
        trajectories: list[dict] = []
        regrasps: list[dict] = []
        failed = None
        prev_key: tuple = ("q0",)
        prev_state = (q0, X)
        prev_grasps: tuple[int, int] | None = None
        for i, c in enumerate(seq.configurations):
            if q0 is None and i == 0:  # no start: the plan begins holding the object at q_1
                q, grasps = _state_of(problem, c)
                prev_key, prev_state, prev_grasps = (c.left, c.right), (q, X), grasps
                continue
            key = (prev_key, (c.left, c.right))
            q, grasps = _state_of(problem, c)
            if key not in cache:
                tc = time.perf_counter()
                back = cache.get((key[1], key[0]))
                try:
                    if isinstance(back, RegraspResult):
                        # planned the other way already: the same motion reversed
                        cache[key] = reversed_regrasp(back)
                    elif prev_grasps is None:
                        cache[key] = rp.approach_from_start(prev_state[0], X, (q, X), grasps)
                    else:
                        cache[key] = rp.plan_regrasp(prev_state, prev_grasps, (q, X), grasps)
                except ConnectFailed as e:
                    cache[key] = e.reason
                    if e.edge[0] == ("S",) and not isinstance(e, RegraspTimeout):
                        blame_from.add(key)  # the start could not release: blame q_i
                except PlanningTimeout:
                    raise PlanningTimeout(
                        f"time budget of {time_limit:.1f} s ran out while planning regrasp {i} -> {i + 1} "
                        f"(sequence attempt {attempts})"
                    ) from None
                finally:
                    t_connect0 += time.perf_counter() - tc
                res = cache[key]
                if not isinstance(res, str) and verify_each:
                    # the independent verifier has the last word: a regrasp whose motion
                    # fails it counts as a failed regrasp (so a written plan always verifies)
                    tv = time.perf_counter()
                    why = _verify_regrasp(problem, seq, i, res, q0)
                    t_connect0 += time.perf_counter() - tv
                    if why is not None:
                        log.info("regrasp %d -> %d fails verification: %s", i, i + 1, why)
                        cache[key] = f"its motion failed verification ({why})"
            res = cache[key]
            if isinstance(res, str):
                # a configuration that failed to regrasp to two different targets is blamed
                # itself: its grippers are the ones that cannot let go (measured on heavy
                # random drilling: 8 targets tried in turn from one configuration, 15-30 s each)
                fails_from.setdefault(prev_key, set()).add((c.left, c.right))
                if (key in blame_from or len(fails_from[prev_key]) >= 2) and i >= 1:
                    p_ = seq.configurations[i - 1]
                    failed = (i - 1, res, (p_.left, p_.right), i)
                else:
                    failed = (i, res, (c.left, c.right), i)
                break
            if isinstance(res, RegraspResult):
                segs, inter, gp, ga = (
                    res.segments,
                    res.intermediate_pose,
                    res.grasp_path,
                    res.graph_attempts,
                )
            else:
                segs, inter, gp, ga = tuple(res), False, (), 0
            trajectories.append(
                {
                    "from": i,
                    "to": i + 1,
                    "segments": [segment_to_dict(s, problem.grasps) for s in segs],
                }
            )
            regrasps.append(
                {
                    "from": i,
                    "to": i + 1,
                    "intermediate_pose": bool(inter),
                    "grasp_path": [list(map(str, n_)) for n_ in gp],
                    "graph_attempts": ga,
                }
            )
            prev_key, prev_state, prev_grasps = (c.left, c.right), (q, X), grasps
        if failed is None:
            t_int = rp.time_intersections
            timing = {
                "stable_sequence": t_layer1,
                "sample_intersections": t_int,
                "connect": max(0.0, t_connect0 - t_int),
            }
            start = joints_dict(q0) if q0 is not None else {}
            return MotionPlan(
                seq, problem, trajectories, timing, regrasps, attempts, start, planner, seed
            )
        # i: the configuration blamed (the regrasp's target, or its start); r: the regrasp
        i, why, k, r = failed
        forces = seq.configurations[i].forces
        last_fail = (
            f"regrasp {r} -> {r + 1}: {why} (blamed: the configuration for forces {list(forces)})"
        )
        if S is None:
            raise RegraspFailedError(why, r, r + 1)
        if k not in row:  # a posture reused by reuse_postures: blame the sample it replaced
            k = _replaced_sample(path.nodes, pairs, forces)
        rk = row[k]
        failures[rk] += 1
        confs_ = seq.configurations
        moved = (
            [j for j, a in enumerate(ARMS) if getattr(confs_[r - 1], a) != getattr(confs_[r], a)]
            if r >= 1
            else []
        )
        if failures[rk] >= options.max_config_failures or not moved:
            log.info("%s; removing that configuration and searching again", last_fail)
            allowed[rk] = False
        else:
            # the edge failed, not necessarily the configuration: make the blamed end dearer
            # so that the search tries it with other neighbours first
            log.info("%s; penalising that end of the regrasp and searching again", last_fail)
            pen = fail_leave if i == r - 1 else fail_enter
            pen[rk, moved] += options.failure_penalty
    raise RegraspFailedError(
        f"gave up after {attempts} sequence searches; last failure: {last_fail}", -1, -1
    )


__all__ = ["DEFAULT_START", "MotionPlan", "plan_with_motion", "InfeasibleTaskError", "pin"]
