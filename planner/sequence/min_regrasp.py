"""min-regrasp: the optimal path through the layered graph (Sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.sequence.problem import (
    Layer1Problem,
    Proposer,
    SelectedConfiguration,
    StableSequence,
    count_moves,
    raise_uncovered,
    timed,
)
from forceplan.planner.sequence.search import LayeredPath, search_layers
from forceplan.planner.sequence.verdicts import LazyVerdicts
from forceplan.planner.stability.table import StabilityTable


@dataclass(frozen=True)
class MinRegraspOptions:
    """Options of :func:`plan_min_regrasp`.

    Attributes:
        samples: Grasp-pair configurations sampled at x; None: the whole candidate set
            when it has at most ``max_exhaustive`` pairs (else ``layer1.samples`` samples).
        mix: With a proposer, the fraction of samples still drawn uniformly.
        max_exhaustive: Largest candidate set taken whole; None: configs/defaults.yaml.
    """

    samples: int | None = None
    mix: float = 0.5
    max_exhaustive: int | None = None


def compress(nodes: np.ndarray, pairs: np.ndarray) -> tuple[SelectedConfiguration, ...]:
    """Turn a per-force node sequence into configurations with their force lists."""
    out: list[SelectedConfiguration] = []
    cur: list[int] = []
    for i, c in enumerate(nodes):
        if i > 0 and c != nodes[i - 1]:
            p = pairs[nodes[i - 1]]
            out.append(SelectedConfiguration(int(p[0]), int(p[1]), tuple(cur)))
            cur = []
        cur.append(i)
    p = pairs[nodes[-1]]
    out.append(SelectedConfiguration(int(p[0]), int(p[1]), tuple(cur)))
    return tuple(out)


def lazy_search(
    problem: Layer1Problem,
    pairs: np.ndarray,
    max_rounds: int = 30,
    with_optimistic: bool = False,
    table: StabilityTable | None = None,
    first_path: LayeredPath | None = None,
) -> tuple:
    """The minimum-move path over ``pairs`` with stability decided lazily.

    The cheap exact stages (:meth:`StabilityTable.decide_cheap`) leave some (configuration,
    force) verdicts undecided. The search runs on the optimistic matrix (undecided counted
    stable), whose optimum bounds the true one from below; the undecided verdicts on its
    path are resolved exactly and the search repeats, until the path uses certified
    verdicts only: then it is optimal for the exact matrix. After ``max_rounds`` every
    remaining verdict is resolved at once.

    Args:
        pairs: Candidate configurations. Shape (N, 2) int.
        table: ``problem.table(pairs)`` when already built.
        first_path: The optimal path over the verdicts the grasp-only bounds leave open
            (every configuration not rejected by them counted stable), when already known:
            the first round's path.

    Returns:
        stable: Certified verdicts (undecided ones left False). Shape (N, m) bool.
        checks: Verdicts decided (cheap stages count every pair).
        path: The optimal path, or None when some force has no stable candidate.
        optimistic: With ``with_optimistic``, also the verdicts with the undecided ones
            counted stable (a force without any there is resisted by no candidate).
    """
    table = table if table is not None else problem.table(pairs)
    verdicts = LazyVerdicts(table, problem.wrenches)
    optimistic = verdicts.optimistic.copy()  # the cheap stages' verdicts, undecided stable
    weights = np.array([1.0, 1.0])
    path = verdicts.search(lambda S: search_layers(S, pairs, weights), max_rounds, first_path)
    stable = verdicts.optimistic & ~verdicts.undecided
    out = (stable, verdicts.checks, path)
    return (*out, optimistic) if with_optimistic else out


def plan_min_regrasp(
    problem: Layer1Problem,
    rng: np.random.Generator,
    options: MinRegraspOptions = MinRegraspOptions(),
    proposer: Proposer | None = None,
) -> StableSequence:
    """The stable sequence with the fewest gripper moves among the candidate configurations
    (all of them, or samples: :meth:`Layer1Problem.candidate_pairs`).

    Raises:
        InfeasibleTaskError: a force no candidate resists.
    """
    clock = timed()
    pairs, exhaustive = problem.candidate_pairs(
        rng, options.max_exhaustive, options.samples, proposer, options.mix
    )
    S, checks, path, optimistic = lazy_search(problem, pairs, with_optimistic=True)
    if path is None:
        # a force with no candidate even counting the undecided is resisted by none
        raise_uncovered(
            problem.task,
            optimistic if not optimistic.any(axis=0).all() else S,
            len(pairs),
            exhaustive=exhaustive,
        )
    assert path is not None
    seq = compress(path.nodes, pairs)
    moves = count_moves(seq)
    assert moves == round(path.cost), (moves, path.cost)
    return StableSequence(
        seq,
        moves,
        checks,
        len(pairs),
        None,
        {"stable_sequence": clock() + problem.setup_s},
        exhaustive=exhaustive,
        candidates=problem.candidate_count(),
    )
