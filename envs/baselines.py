"""The environment's baselines: greedy and min-regrasp over the episode's slot pairs.

Both play the same task over the same candidate pairs (the environment's actions) with
the same exact verdicts, so an agent's gripper moves can be placed between them:

- ``greedy`` (Sec. III-A, as :func:`forceplan.planner.sequence.greedy.plan_greedy` defines it):
  keep the pair while it resists the revealed force, else a stable pair with the fewest
  gripper moves, ties broken at random.
- ``min-regrasp``: the offline optimum over the same pairs (it knows every force), the
  exact layered search :func:`forceplan.planner.sequence.search.search_layers`.

A force that no pair resists constrains neither (every choice is refused there, the
grasps stay as they were), so its column is dropped before either plays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.sequence.search import search_layers


@dataclass(frozen=True)
class Baselines:
    """Gripper moves of the two baselines on one task.

    Attributes:
        greedy: Moves of greedy.
        min_regrasp: Moves of the exact optimum over the pairs.
        infeasible_forces: Indices of forces that no reachable pair resists.
    """

    greedy: int
    min_regrasp: int
    infeasible_forces: tuple[int, ...] = ()

    def as_info(self) -> dict[str, int]:
        """``info["baseline"]``: {"greedy": int, "min_regrasp": int}."""
        return {"greedy": self.greedy, "min_regrasp": self.min_regrasp}


def pair_moves(a: np.ndarray, b: np.ndarray) -> int:
    """Gripper moves between two (left, right) slot pairs: each slot that changes counts one."""
    return int(a[0] != b[0]) + int(a[1] != b[1])


def count_moves(seq: list[int] | np.ndarray, slots: np.ndarray) -> int:
    """Gripper moves of a per-force pair sequence (indices into ``slots`` (P, 2))."""
    return sum(pair_moves(slots[a], slots[b]) for a, b in zip(seq[:-1], seq[1:], strict=True))


def greedy_select(
    S: np.ndarray, slots: np.ndarray, rng: np.random.Generator
) -> tuple[list[int], int]:
    """Greedy over a verdict matrix.

    Args:
        S: S[j, i] True where pair j resists force i. Shape (P, m); every column has a
            True.
        slots: (left, right) slots of each pair. Shape (P, 2).
        rng: Breaks ties.

    Returns:
        (pair per force, verdicts asked for: 1 per kept force, P per move).
    """
    cur, seq, checks = -1, [], 0
    for i in range(S.shape[1]):
        if cur >= 0:
            checks += 1
            if S[cur, i]:
                seq.append(cur)
                continue
        checks += S.shape[0]
        cand = np.flatnonzero(S[:, i])
        if cur < 0:
            cost = np.zeros(len(cand))
        else:
            cost = (slots[cand, 0] != slots[cur, 0]).astype(int) + (slots[cand, 1] != slots[cur, 1])
        best = cand[cost == cost.min()]
        cur = int(best[rng.integers(len(best))])
        seq.append(cur)
    return seq, checks


def min_regrasp_select(S: np.ndarray, slots: np.ndarray) -> list[int]:
    """The fewest-moves pair sequence over S (P, m) (exact). Returns the pair per force."""
    path = search_layers(S, slots, np.array([1.0, 1.0]))
    if path is None:  # pragma: no cover - excluded by the caller's feasibility filter
        raise ValueError("a force is resisted by no pair")
    return list(path.nodes)


def cost_to_go(S: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """The fewest gripper moves still to come after choosing each pair at each force (exact).

    ``V[j, i]`` is the minimum over pair sequences that hold pair j at force i and a
    stable pair at every later force of the moves from force i on; ``inf`` where pair j
    does not resist force i (or no continuation exists). The backward dynamic programme
    of :func:`min_regrasp_select`, kept for every pair: ``min_j V[j, 0]`` is min-regrasp's
    moves.

    Args:
        S: S[j, i] True where pair j resists force i. Shape (P, m).
        slots: (left, right) slots of each pair. Shape (P, 2).

    Returns:
        V. Shape (P, m) float (moves, or inf).
    """
    P, m = S.shape
    M = (slots[:, None, 0] != slots[None, :, 0]).astype(float) + (
        slots[:, None, 1] != slots[None, :, 1]
    )
    V = np.full((P, m), np.inf)
    if m == 0:
        return V
    V[S[:, m - 1], m - 1] = 0.0
    for i in range(m - 2, -1, -1):
        nxt = V[:, i + 1]
        V[:, i] = np.where(S[:, i], (M + nxt[None, :]).min(axis=1), np.inf)
    return V


def baselines(S: np.ndarray, slots: np.ndarray, reachable: np.ndarray, seed: int) -> Baselines:
    """Both baselines on one task.

    Args:
        S: Verdicts of every pair against every force. Shape (P, m).
        slots: Shape (P, 2).
        reachable: Pairs an arm reaches at the pose. Shape (P,) bool.
        seed: Seeds greedy's tie-breaks (the environment passes the task's seed, so the
            baseline of a task does not depend on the episode's other draws).
    """
    S = S & reachable[:, None]
    feasible = S.any(axis=0)
    bad = tuple(int(i) for i in np.flatnonzero(~feasible))
    S = S[:, feasible]
    if S.shape[1] == 0:
        return Baselines(0, 0, bad)
    seq, _ = greedy_select(S, slots, np.random.default_rng(seed))
    best = min_regrasp_select(S, slots)
    return Baselines(count_moves(seq, slots), count_moves(best, slots), bad)


def normalised_score(moves: int, avoidable_failures: int, base: Baselines) -> float:
    """The episode's score: 0 = greedy's moves, 1 = min-regrasp's.

    ``(greedy - moves') / max(greedy - min_regrasp, 1)`` with ``moves' = moves + 2 x
    avoidable_failures`` (a refused choice where a stable pair existed costs as much as
    the dearest step). Where greedy is already optimal the denominator is 1, so the score
    is 0 at greedy's moves and falls by 1 per extra move.
    """
    adjusted = moves + 2 * avoidable_failures
    return (base.greedy - adjusted) / max(base.greedy - base.min_regrasp, 1)


__all__ = [
    "Baselines",
    "baselines",
    "cost_to_go",
    "count_moves",
    "greedy_select",
    "min_regrasp_select",
    "normalised_score",
    "pair_moves",
]
