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
from forceplan.planner.sequence.search import search_layers


@dataclass(frozen=True)
class MinRegraspOptions:
    """Options of :func:`plan_min_regrasp`.

    Attributes:
        samples: Grasp-pair configurations sampled at x.
        mix: With a proposer, the fraction of samples still drawn uniformly.
    """

    samples: int = 1500
    mix: float = 0.5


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


def plan_min_regrasp(
    problem: Layer1Problem,
    rng: np.random.Generator,
    options: MinRegraspOptions = MinRegraspOptions(),
    proposer: Proposer | None = None,
) -> StableSequence:
    """The stable sequence with the fewest gripper moves among the samples.

    Raises:
        InfeasibleTaskError: a force no sample resists.
    """
    clock = timed()
    pairs = problem.sample_pairs(options.samples, rng, proposer, options.mix)
    S, checks = problem.stability(pairs)
    raise_uncovered(problem.task, S, len(pairs))
    path = search_layers(S, pairs, np.array([1.0, 1.0]))
    assert path is not None
    seq = compress(path.nodes, pairs)
    moves = count_moves(seq)
    assert moves == round(path.cost), (moves, path.cost)
    return StableSequence(
        seq, moves, checks, len(pairs), None, {"stable_sequence": clock() + problem.setup_s}
    )
