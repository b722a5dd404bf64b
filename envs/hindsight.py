"""Expected gripper moves of each choice over sampled futures (hindsight optimisation).

An online agent does not know the forces still to come, but it knows what forces tasks
of the same kind bring. For each stable candidate pair ``j`` of the revealed force this
module estimates the gripper moves from now to the task's end:

    Q(j) = moves(held, j) + (1/N) sum_s min_k [moves(j, k) + V_s(k)],

where ``V_s(k)`` is the exact fewest gripper moves over the sampled future ``s`` when pair
``k`` holds its first force (the backward dynamic programme of
:func:`forceplan.envs.baselines.cost_to_go`, over the future's verdicts). This is
hindsight optimisation (Chong, Givan and Chang, 2000; also called determinisation): each
future is solved as if it were known, and the choice that is best on average is taken. It
never looks at the episode's own future forces.

A sampled future is the revealed forces' predicted path
(:func:`forceplan.envs.lookahead.extrapolate_forces`, as far as it goes) followed by the rest of a *pool*
task: a training-split task with as many forces as the episode and the same force kinds
(drill or cut) revealed so far. The pool is drawn once from fixed training-split seeds
(:data:`POOL_SEED_START`), so random drill holes are sampled as random holes, a task whose
first drills could begin either random drilling or drilling & cutting is sampled as
either, and a cut not yet begun is sampled as a cut somewhere on the board.

The moves between pairs are Hamming distances on (left slot, right slot), so the minimum
over ``k`` needs no (P, P) matrix: it is the least of keeping ``j``, one move to the best
pair that shares ``j``'s left or right slot, and two moves to the best pair of all
(:func:`transition`), O(P) per force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.config import Defaults
from forceplan.planner.task import Task
from forceplan.planner.taskgen import CATEGORIES, generate_task

#: Pool task ``k`` of category ``c`` (its index in
#: :data:`forceplan.planner.taskgen.CATEGORIES`) is generated from seed
#: ``POOL_SEED_START + 1000 c + k``, k < :data:`MAX_POOL` (training split: below the test
#: split's seeds).
POOL_SEED_START = 999_000_000
#: Most pool tasks per category.
MAX_POOL = 1000


@dataclass(frozen=True)
class SlotGroups:
    """The pairs grouped by their left and by their right slot, for :func:`transition`.

    Attributes:
        left: Group of each pair's left slot. Shape (P,) int.
        right: Group of each pair's right slot. Shape (P,) int.
        left_order: Pairs sorted by left group. Shape (P,) int.
        left_starts: First position of each left group in ``left_order``. Shape (GL,) int.
        right_order: Pairs sorted by right group. Shape (P,) int.
        right_starts: Same for the right groups. Shape (GR,) int.
    """

    left: np.ndarray
    right: np.ndarray
    left_order: np.ndarray
    left_starts: np.ndarray
    right_order: np.ndarray
    right_starts: np.ndarray

    @classmethod
    def of(cls, slots: np.ndarray) -> SlotGroups:
        """Groups of the (left, right) slot pairs ``slots`` (P, 2)."""
        out = []
        for side in (0, 1):
            _, g = np.unique(slots[:, side], return_inverse=True)
            order = np.argsort(g, kind="stable")
            starts = np.flatnonzero(np.r_[True, np.diff(g[order]) != 0])
            out.append((g, order, starts))
        (gl, ol, sl), (gr, orr, sr) = out
        return cls(gl, gr, ol, sl, orr, sr)


def transition(V: np.ndarray, groups: SlotGroups) -> np.ndarray:
    """The fewest moves to come after holding each pair, one force before ``V``.

    ``W[s, j] = min_k moves(j, k) + V[s, k]`` with ``moves`` the Hamming distance of the
    (left, right) slots: keep ``j`` (0), change one gripper to a pair that keeps ``j``'s
    left or right slot (1), or change both (2).

    Args:
        V: Moves to come per sample and pair (``inf`` where a pair cannot go on). Shape (N, P).
        groups: The pairs' slot groups.

    Returns:
        W. Shape (N, P).
    """
    return _transition_t(np.ascontiguousarray(V.T), groups).T


def _transition_t(VT: np.ndarray, groups: SlotGroups) -> np.ndarray:
    """:func:`transition` on the transposed layout, pairs first: (P, N) -> (P, N).

    Pairs first, the group minima reduce runs of whole rows (numpy's ``reduceat`` along
    the first axis), several times faster than along the second.
    """
    minl = np.minimum.reduceat(VT[groups.left_order], groups.left_starts, axis=0)
    minr = np.minimum.reduceat(VT[groups.right_order], groups.right_starts, axis=0)
    W = np.minimum(VT, 1.0 + minl[groups.left])
    np.minimum(W, 1.0 + minr[groups.right], out=W)
    np.minimum(W, 2.0 + VT.min(axis=0, keepdims=True), out=W)
    return W


def moves_to_come(S: np.ndarray, groups: SlotGroups, allowed: np.ndarray) -> np.ndarray:
    """Exact fewest gripper moves over each sampled future, holding each pair at its first force.

    A force that no pair resists constrains nothing (as the environment's baselines drop
    it): its column is taken as ``allowed``.

    Args:
        S: Verdicts of every pair against each future's forces. Shape (N, P, n) bool, n >= 1.
        groups: The pairs' slot groups.
        allowed: Pairs an arm reaches. Shape (P,) bool.

    Returns:
        V. Shape (N, P): moves from the future's first force to its end, ``inf`` where
        the pair does not resist that force.
    """
    return _moves_to_come_t(np.transpose(S, (2, 1, 0)), groups, allowed).T


def _moves_to_come_t(ST: np.ndarray, groups: SlotGroups, allowed: np.ndarray) -> np.ndarray:
    """:func:`moves_to_come` on the layout (n, P, N) (force, pair, sample) -> (P, N)."""
    n = ST.shape[0]

    def column(i: int) -> np.ndarray:
        c = ST[i]
        free = ~c.any(axis=0)
        if free.any():
            c = c.copy()
            c[:, free] = allowed[:, None]
        return c

    V = np.where(column(n - 1), 0.0, np.inf)
    for i in range(n - 2, -1, -1):
        V = np.where(column(i), _transition_t(V, groups), np.inf)
    return V


def expected_moves(
    candidates: np.ndarray,
    move_cost: np.ndarray,
    futures: np.ndarray | None,
    groups: SlotGroups,
    allowed: np.ndarray,
) -> np.ndarray:
    """Q of each candidate: its move cost now plus the mean fewest moves to come.

    Args:
        candidates: Pair ids of the stable candidates. Shape (c,) int.
        move_cost: Gripper moves of choosing each now (0, 1 or 2). Shape (c,).
        futures: Verdicts of every pair against each sampled future. Shape (N, P, n), or
            None where no force is to come (or no future was sampled).
        groups: The pairs' slot groups.
        allowed: Pairs an arm reaches. Shape (P,) bool.

    Returns:
        Q. Shape (c,) float [gripper moves].
    """
    q = np.asarray(move_cost, dtype=float).copy()
    if futures is None or futures.shape[0] == 0 or futures.shape[2] == 0:
        return q
    W = _transition_t(_moves_to_come_t(np.transpose(futures, (2, 1, 0)), groups, allowed), groups)
    return q + W[candidates].mean(axis=1)


def pool_tasks(
    categories: tuple[str, ...], per_category: int, defaults: Defaults, mass: str | float | None
) -> list[Task]:
    """The futures' pool: ``per_category`` (<= :data:`MAX_POOL`) training-split tasks of each
    category, from fixed seeds."""
    out = []
    for cat in categories:
        c = CATEGORIES.index(cat)
        for k in range(per_category):
            rng = np.random.default_rng(POOL_SEED_START + 1000 * c + k)
            out.append(generate_task(cat, rng, defaults, mass=mass, name=f"pool-{cat}-{k}"))
    return out


__all__ = [
    "MAX_POOL",
    "POOL_SEED_START",
    "SlotGroups",
    "expected_moves",
    "moves_to_come",
    "pool_tasks",
    "transition",
]
