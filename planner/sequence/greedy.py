"""greedy: forces revealed one at a time, the cheapest stable move each time (Sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.sequence.problem import (
    Layer1Problem,
    SelectedConfiguration,
    StableSequence,
    count_moves,
    timed,
)


@dataclass(frozen=True)
class GreedyOptions:
    """Options of :func:`plan_greedy`.

    Attributes:
        samples: Grasp-pair configurations sampled at x; None: the same pool min-regrasp
            uses (the whole candidate set where it is small enough).
        max_exhaustive: Largest candidate set taken whole; None: configs/defaults.yaml.
    """

    samples: int | None = None
    max_exhaustive: int | None = None


def plan_greedy(
    problem: Layer1Problem, rng: np.random.Generator, options: GreedyOptions = GreedyOptions()
) -> StableSequence:
    """Online: keep the configuration while it resists the revealed force, otherwise move
    to a stable configuration with the fewest gripper moves (ties broken at random).

    The stability of the samples against force i is computed only when force i
    is revealed: the planner never looks ahead.
    """
    clock = timed()
    pairs, exhaustive = problem.candidate_pairs(rng, options.max_exhaustive, options.samples)
    table = problem.table(pairs)
    cur = -1
    nodes: list[int] = []
    checks = 0
    for i, w in enumerate(problem.wrenches):
        # force i revealed: the cheap exact stages for its column, the rest only as needed
        col, und = (x[:, 0] for x in table.decide_cheap(w[None]))
        checks += col.size
        if cur >= 0 and (col[cur] or (und[cur] and table.resolve([cur], [0], w[None])[0])):
            nodes.append(cur)
            continue
        live = np.flatnonzero(col | und)
        if cur < 0:
            cost = np.zeros(live.size, dtype=int)
        else:
            cost = (pairs[live, 0] != pairs[cur, 0]).astype(int) + (pairs[live, 1] != pairs[cur, 1])
        best = np.zeros(0, dtype=int)
        for tier in np.unique(cost):
            cand = live[cost == tier]
            todo = cand[und[cand]]
            ok = col[cand].copy()
            if todo.size:
                ok[und[cand]] = table.resolve(todo, np.zeros(todo.size, dtype=int), w[None])
            best = cand[ok]
            if best.size:
                break
        if best.size == 0:
            f = problem.task.forces[i]
            raise InfeasibleTaskError(
                f"force {i} ({f.kind} {list(f.force)} N at {list(f.point)} m) is resisted by none of "
                f"the {len(pairs)} {'candidate' if exhaustive else 'sampled'} configurations",
                force_index=i,
            )
        cur = int(best[rng.integers(best.size)])
        nodes.append(cur)
    from forceplan.planner.sequence.min_regrasp import compress

    seq = compress(np.array(nodes), pairs)
    return StableSequence(
        seq,
        count_moves(seq),
        checks,
        len(pairs),
        None,
        {"stable_sequence": clock() + problem.setup_s},
        exhaustive=exhaustive,
        candidates=problem.candidate_count(),
    )


__all__ = ["GreedyOptions", "plan_greedy", "SelectedConfiguration"]
