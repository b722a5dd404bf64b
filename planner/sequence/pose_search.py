"""Layer 1 chooses the board's pose x: the candidate poses of a region, each planned with
min-regrasp over its whole candidate set, the best kept.

The best pose resists every force of the task (some stable configuration for each) and
needs the fewest gripper moves; among those, the one with the largest stability margin:
the smallest, over the forces, share of the pose's candidate configurations that the
closed-form certificates of :meth:`StabilityTable.decide_cheap` prove to resist the force
(a force only a few configurations resist leaves little choice and little slack); then the
first in grid order. Every configuration of the plan then holds the board at that pose.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np

from forceplan.planner.config import Defaults, load_defaults
from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.model.pose_region import PoseRegion
from forceplan.planner.sequence.min_regrasp import compress, lazy_search
from forceplan.planner.sequence.problem import Layer1Problem, StableSequence, count_moves
from forceplan.planner.sequence.search import LayeredPath, search_layers
from forceplan.planner.stability.table import StabilityTable
from forceplan.planner.task import Task

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PoseEvaluation:
    """One candidate pose.

    Attributes:
        pose: [x y z qx qy qz qw] in ``base``.
        gripper_moves: min-regrasp's optimum there; None when some force is resisted by no
            configuration, or when the pose was not searched (``searched``).
        margin: Stability margin (module docstring), 0 where infeasible or not searched.
        resisted: Whether each force is resisted by some configuration there (for a pose
            not searched: not ruled out by the grasp-only bounds). Shape (m,).
        candidates: Reachable, collision-free grasp pairs at the pose.
        exhaustive: Whether all of them were searched (else a sample).
        lower_bound: Gripper moves of the best path when every (configuration, force)
            verdict the grasp-only bounds leave open counts as stable: a lower bound on
            ``gripper_moves``; None where some force is ruled out.
        searched: Whether min-regrasp was run there (else the bounds showed that the pose
            cannot beat the one chosen).
    """

    pose: tuple[float, ...]
    gripper_moves: int | None
    margin: float
    resisted: tuple[bool, ...]
    candidates: int
    exhaustive: bool
    lower_bound: int | None = None
    searched: bool = True


@dataclass(frozen=True)
class PoseChoice:
    """What :func:`choose_pose` returns.

    Attributes:
        task: The task at the chosen pose, carrying the region.
        region: The region searched.
        sequence: min-regrasp's stable sequence at the chosen pose.
        problem: Its :class:`Layer1Problem`.
        evaluated: Every candidate pose, in grid order.
        seconds: Time spent [s].
    """

    task: Task
    region: PoseRegion
    sequence: StableSequence
    problem: Layer1Problem
    evaluated: tuple[PoseEvaluation, ...]
    seconds: float


@dataclass
class _Screened:
    """A pose whose grasp-only bounds leave every force some configuration."""

    index: int
    problem: Layer1Problem
    pairs: np.ndarray
    exhaustive: bool
    table: StabilityTable
    lower_bound: int
    margin_bound: float
    setup_s: float
    path: LayeredPath
    open_counts: np.ndarray

    def bound_key(self) -> tuple[int, float, int]:
        """(moves, -margin, grid index) that no evaluation of this pose can beat."""
        return (self.lower_bound, -self.margin_bound, self.index)

    def cannot_beat(self, key: tuple[int, float, int]) -> bool:
        """Whether this pose, whose bound ties ``key``'s moves, cannot beat ``key`` (moves,
        -margin, grid index): some force's certified share is below the margin (or equal to
        it, for a pose later in grid order). Decides one force at a time, those with the
        fewest open configurations first, and stops at the first that rules the pose out
        (the forces decided are kept for the search if it is not ruled out).
        """
        margin = -key[1]
        W = self.problem.wrenches
        n = max(len(self.pairs), 1)
        for i in np.argsort(self.open_counts, kind="stable"):
            share = float(self.table.decide_cheap(W, np.array([i]))[0].sum()) / n
            if share < margin or (share == margin and self.index > key[2]):
                return True
        return False


def _screen(
    task: Task, index: int, pose: tuple[float, ...], rng: np.random.Generator, defaults: Defaults
) -> tuple[PoseEvaluation, _Screened | None]:
    """The cheap part of a pose: its candidates, the grasp-only rejections of every force
    (shared across the poses of one orientation), and the bounds they give: a force no
    candidate can resist rules the pose out; else the best path counting every verdict left
    open as stable bounds the gripper moves from below, and the share of configurations
    not rejected bounds the margin from above."""
    t0 = time.perf_counter()
    m = len(task.forces)
    t = replace(task, pose=pose)
    try:
        problem = Layer1Problem(t, defaults=defaults)
    except InfeasibleTaskError:  # no grasp pair reachable there
        return PoseEvaluation(pose, None, 0.0, (False,) * m, 0, True), None
    pairs, exhaustive = problem.candidate_pairs(rng)
    n = problem.candidate_count()
    table = problem.table(pairs)
    open_ = ~table.reject_grasp_pairs(problem.wrenches)[table.pair_index]  # (N, m)
    resisted = open_.any(axis=0)
    if not resisted.all():
        return PoseEvaluation(
            pose, None, 0.0, tuple(bool(x) for x in resisted), n, exhaustive
        ), None
    path = search_layers(open_, pairs, np.array([1.0, 1.0]))
    assert path is not None  # every column has a node
    lb = int(round(path.cost))
    mb = float(open_.sum(axis=0).min()) / max(len(pairs), 1)
    ev = PoseEvaluation(pose, None, 0.0, (True,) * m, n, exhaustive, lb, False)
    setup = time.perf_counter() - t0 + problem.setup_s
    counts = open_.sum(axis=0)
    return ev, _Screened(index, problem, pairs, exhaustive, table, lb, mb, setup, path, counts)


def _search(sc: _Screened, ev: PoseEvaluation) -> tuple[PoseEvaluation, StableSequence | None]:
    """min-regrasp at a screened pose (:func:`lazy_search` over its whole candidate set)."""
    t0 = time.perf_counter()
    problem, pairs = sc.problem, sc.pairs
    m = len(problem.task.forces)
    S, checks, path, optimistic = lazy_search(
        problem, pairs, with_optimistic=True, table=sc.table, first_path=sc.path
    )
    if path is None:
        resisted = optimistic.any(axis=0)
        resisted = S.any(axis=0) if resisted.all() else resisted
        return replace(ev, resisted=tuple(bool(x) for x in resisted), searched=True), None
    seq = compress(path.nodes, pairs)
    moves = count_moves(seq)
    certified, _ = sc.table.decide_cheap(problem.wrenches)  # the verdicts lazy_search began from
    margin = float(certified.sum(axis=0).min()) / max(len(pairs), 1)
    ev = replace(ev, gripper_moves=moves, margin=margin, resisted=(True,) * m, searched=True)
    result = StableSequence(
        seq,
        moves,
        checks,
        len(pairs),
        None,
        {"stable_sequence": time.perf_counter() - t0 + sc.setup_s},
        exhaustive=sc.exhaustive,
        candidates=ev.candidates,
    )
    return ev, result


def choose_pose(
    task: Task,
    rng: np.random.Generator,
    region: PoseRegion | None = None,
    defaults: Defaults | None = None,
) -> PoseChoice:
    """Search the candidate poses of ``region`` (default: the task's ``pose_region``, else
    configs/defaults.yaml ``pose_region``; the grid of ``pose_search.grid``) for the best
    pose (module docstring).

    Every pose is screened first (:func:`_screen`: grasp-only bounds, in grid order, which
    fixes what each pose samples from ``rng``); min-regrasp then runs at the screened poses
    in the order of their bounds, best first, until the best pose found beats every
    remaining bound. The choice is the one a search of every pose would make: fewest moves,
    then the largest margin, then the first in grid order.

    Raises:
        InfeasibleTaskError: no candidate pose resists every force; the message names the
            force that no pose resists (or, when each force is resisted at some pose but
            never all at one, the force resisted at fewest).
    """
    t0 = time.perf_counter()
    defaults = defaults or load_defaults()
    region = region or task.pose_region or defaults.pose_region
    poses = region.grid(defaults.pose_search.grid)
    evals: list[PoseEvaluation] = []
    screened: list[_Screened] = []
    for i, pose in enumerate(poses):
        ev, sc = _screen(task, i, pose, rng, defaults)
        evals.append(ev)
        if sc is not None:
            screened.append(sc)
    best: tuple[tuple[int, float, int], StableSequence, Layer1Problem] | None = None
    for sc in sorted(screened, key=_Screened.bound_key):
        if best is not None and sc.bound_key() > best[0]:
            break  # this pose and every later one cannot beat the best
        if best is not None and sc.lower_bound == best[0][0] and sc.cannot_beat(best[0]):
            continue
        ev, seq = _search(sc, evals[sc.index])
        evals[sc.index] = ev
        if seq is None:
            continue
        key = (seq.gripper_moves, -ev.margin, sc.index)
        if best is None or key < best[0]:
            best = (key, seq, sc.problem)
    for ev in evals:
        log.info(
            "pose %s: %s moves (bound %s%s), margin %.2e, %d candidates",
            np.round(ev.pose, 3).tolist(),
            ev.gripper_moves,
            ev.lower_bound,
            "" if ev.searched else ", not searched",
            ev.margin,
            ev.candidates,
        )
    seconds = time.perf_counter() - t0
    if best is None:
        counts = np.array([ev.resisted for ev in evals], dtype=int).sum(axis=0)
        i = int(np.argmin(counts))
        f = task.forces[i]
        what = (
            f"is resisted at none of the {len(evals)} candidate poses"
            if counts[i] == 0
            else f"is resisted at only {counts[i]} of the {len(evals)} candidate poses, and no "
            "pose resists every force"
        )
        raise InfeasibleTaskError(
            f"force {i} ({f.kind} {list(f.force)} N at {list(f.point)} m) {what} of the pose "
            f"region {region.to_dict()} (weight {task.board.mass} kg included)",
            force_index=i,
        )
    _, seq, problem = best
    chosen = replace(problem.task, pose_region=region)
    problem.task = chosen
    return PoseChoice(chosen, region, seq, problem, tuple(evals), seconds)


def plan_at_chosen_pose(
    task: Task, planner: str, seed: int, samples: int | None = None
) -> tuple[StableSequence, Layer1Problem, PoseChoice]:
    """Choose the pose (:func:`choose_pose`, with ``default_rng(seed)``), then run ``planner``
    there (min-regrasp's sequence is the one the choice found, unless ``samples`` is given)."""
    from forceplan.planner.sequence import plan_stable_sequence

    t0 = time.perf_counter()
    choice = choose_pose(task, np.random.default_rng(seed))
    if planner == "min-regrasp" and samples is None:
        seq, problem = choice.sequence, choice.problem
    else:
        seq, problem = plan_stable_sequence(choice.task, planner, seed, samples=samples)
    info = {
        "poses": len(choice.evaluated),
        "feasible": sum(e.gripper_moves is not None for e in choice.evaluated),
        "searched": sum(e.searched for e in choice.evaluated),
        "seconds": choice.seconds,
        "region": choice.region.to_dict(),
    }
    seq = replace(
        seq,
        timing_s={**seq.timing_s, "stable_sequence": time.perf_counter() - t0},
        pose_search=info,
    )
    return seq, problem, choice
