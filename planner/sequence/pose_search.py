"""Layer 1 chooses the board's pose x: the candidate poses of a region, each planned with
min-regrasp over its whole candidate set, the best kept.

The best pose resists every force of the task (some stable configuration for each) and
needs the fewest gripper moves; among those, the one with the largest stability margin:
the smallest, over the forces, share of the pose's candidate configurations certified to
resist the force (a force only a few configurations resist leaves little choice and little
slack). Every configuration of the plan then holds the board at that pose.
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
from forceplan.planner.task import Task

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PoseEvaluation:
    """One candidate pose.

    Attributes:
        pose: [x y z qx qy qz qw] in ``base``.
        gripper_moves: min-regrasp's optimum there; None when some force is resisted by no
            configuration.
        margin: Stability margin (module docstring), 0 where infeasible.
        resisted: Whether each force is resisted by some configuration there. Shape (m,).
        candidates: Reachable, collision-free grasp pairs at the pose.
        exhaustive: Whether all of them were searched (else a sample).
    """

    pose: tuple[float, ...]
    gripper_moves: int | None
    margin: float
    resisted: tuple[bool, ...]
    candidates: int
    exhaustive: bool


@dataclass(frozen=True)
class PoseChoice:
    """What :func:`choose_pose` returns.

    Attributes:
        task: The task at the chosen pose, carrying the region.
        region: The region searched.
        sequence: min-regrasp's stable sequence at the chosen pose.
        problem: Its :class:`Layer1Problem`.
        evaluated: Every candidate pose, in the order evaluated.
        seconds: Time spent [s].
    """

    task: Task
    region: PoseRegion
    sequence: StableSequence
    problem: Layer1Problem
    evaluated: tuple[PoseEvaluation, ...]
    seconds: float


def _evaluate(
    task: Task, pose: tuple[float, ...], rng: np.random.Generator, defaults: Defaults
) -> tuple[PoseEvaluation, StableSequence | None, Layer1Problem | None]:
    m = len(task.forces)
    t = replace(task, pose=pose)
    try:
        problem = Layer1Problem(t, defaults=defaults)
    except InfeasibleTaskError:  # no grasp pair reachable there
        return PoseEvaluation(pose, None, 0.0, (False,) * m, 0, True), None, None
    t0 = time.perf_counter()
    pairs, exhaustive = problem.candidate_pairs(rng)
    n = problem.candidate_count()
    # screen: a force every grasp pair reachable here rejects (grasp-only bounds, once per
    # distinct grasp pair) rules the pose out before any configuration is checked
    table = problem.table(pairs)
    screen = ~table.reject_grasp_pairs(problem.wrenches).all(axis=0)
    if not screen.all():
        return (
            PoseEvaluation(pose, None, 0.0, tuple(bool(x) for x in screen), n, exhaustive),
            None,
            problem,
        )
    S, checks, path, optimistic = lazy_search(problem, pairs, with_optimistic=True, table=table)
    resisted = tuple(bool(x) for x in optimistic.any(axis=0))
    if path is None:
        resisted = tuple(bool(x) for x in S.any(axis=0)) if all(resisted) else resisted
        return PoseEvaluation(pose, None, 0.0, resisted, n, exhaustive), None, problem
    seq = compress(path.nodes, pairs)
    moves = count_moves(seq)
    margin = float(S.sum(axis=0).min()) / max(len(pairs), 1)
    ev = PoseEvaluation(pose, moves, margin, (True,) * m, n, exhaustive)
    result = StableSequence(
        seq,
        moves,
        checks,
        len(pairs),
        None,
        {"stable_sequence": time.perf_counter() - t0 + problem.setup_s},
        exhaustive=exhaustive,
        candidates=n,
    )
    return ev, result, problem


def choose_pose(
    task: Task,
    rng: np.random.Generator,
    region: PoseRegion | None = None,
    defaults: Defaults | None = None,
) -> PoseChoice:
    """Search the candidate poses of ``region`` (default: the task's ``pose_region``, else
    configs/defaults.yaml ``pose_region``; the grid of ``pose_search.grid``) for the best
    pose (module docstring), planning min-regrasp at each.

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
    best: tuple[tuple, StableSequence, Layer1Problem] | None = None
    for pose in poses:
        ev, seq, problem = _evaluate(task, pose, rng, defaults)
        evals.append(ev)
        log.info(
            "pose %s: %s moves, margin %.2e, %d candidates",
            np.round(pose, 3).tolist(),
            ev.gripper_moves,
            ev.margin,
            ev.candidates,
        )
        if seq is None or problem is None:
            continue
        key = (ev.gripper_moves, -ev.margin)
        if best is None or key < best[0]:
            best = (key, seq, problem)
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
        "seconds": choice.seconds,
        "region": choice.region.to_dict(),
    }
    seq = replace(
        seq,
        timing_s={**seq.timing_s, "stable_sequence": time.perf_counter() - t0},
        pose_search=info,
    )
    return seq, problem, choice
