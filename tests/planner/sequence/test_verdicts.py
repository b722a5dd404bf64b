"""Lazily decided verdicts: a hand-made case whose searches are known, and the real
stability table against its fully checked matrix."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.sequence.search import search_layers
from forceplan.planner.sequence.verdicts import LazyVerdicts
from forceplan.planner.taskgen import generate_tasks


class _Table:
    """A stand-in for the stability table: cheap stages give ``stable`` and ``undecided``;
    resolving a cell gives ``truth`` there and records it."""

    def __init__(self, stable: np.ndarray, undecided: np.ndarray, truth: np.ndarray) -> None:
        self.stable, self.und, self.truth = stable, undecided, truth
        self.asked: list[tuple[int, int]] = []

    def decide_cheap(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.stable.copy(), self.und.copy()

    def resolve(self, c: np.ndarray, j: np.ndarray, w: np.ndarray) -> np.ndarray:
        self.asked += list(zip(c.tolist(), j.tolist(), strict=True))
        return self.truth[c, j]


def test_an_unstable_undecided_cell_on_the_optimistic_path_is_resolved_and_avoided() -> None:
    """Configuration 0 (arm states 0, 0) is certified against force 0 and undecided, in
    truth unstable, against force 1; configuration 1 (states 1, 0: one gripper moved) is
    certified against force 1. Optimistically 0 holds both forces (0 moves); resolved, the
    optimum is 0 -> 1 (1 move). Configuration 2 (both states differ) is undecided against
    force 0: a path through it moves both grippers, so its cell is never needed."""
    pairs = np.array([[0, 0], [1, 0], [2, 2]])
    stable = np.array([[True, False], [False, True], [False, False]])
    und = np.array([[False, True], [False, False], [True, False]])
    truth = np.array([[True, False], [False, True], [True, False]])
    table = _Table(stable, und, truth)
    v = LazyVerdicts(table, np.zeros((2, 6)))  # type: ignore[arg-type]
    assert v.checks == 6 and v.resolved == 0  # six cells checked, two left open
    path = v.search(lambda S: search_layers(S, pairs, np.array([1.0, 1.0])))
    assert path is not None and list(path.nodes) == [0, 1] and path.cost == 1.0
    assert table.asked == [(0, 1)]  # the one cell the optimistic path used
    assert v.resolved == 1 and not v.optimistic[0, 1] and not v.undecided[0, 1]
    assert v.undecided[2, 0]


def test_prove_columns_makes_the_coverage_exact_over_the_rows_given() -> None:
    """Force 1 has a certified verdict (configuration 1) among all rows, none among rows
    {0, 2}: only there is column 1 resolved, and it shows no allowed row resists force 1."""
    stable = np.array([[True, False], [False, True], [False, False]])
    und = np.array([[False, True], [False, False], [False, True]])
    truth = np.array([[True, False], [False, True], [False, False]])
    table = _Table(stable, und, truth)
    v = LazyVerdicts(table, np.zeros((2, 6)))  # type: ignore[arg-type]
    v.prove_columns()
    assert table.asked == []  # every column has a certified stable verdict
    rows = np.array([True, False, True])
    assert v.optimistic[rows].any(axis=0).all()  # optimistically force 1 is covered
    v.prove_columns(rows)
    assert sorted(table.asked) == [(0, 1), (2, 1)]
    assert not v.optimistic[rows, 1].any()
    v.extend(np.array([[False, True]]))
    assert v.optimistic.shape == (4, 2) and not v.undecided[3].any()


@pytest.fixture(scope="module")
def problem() -> Layer1Problem:
    task = generate_tasks("random-drilling", 1, 5, mass="heavy")[0]
    return Layer1Problem(task)


def test_lazy_search_equals_the_search_over_the_fully_checked_matrix(
    problem: Layer1Problem,
) -> None:
    """Over 400 sampled pairs of a heavy random-drilling task: the lazy optimum costs what
    the optimum over ``check``'s full matrix costs, with regrasp-aware costs too; every
    verdict it resolved is the full check's, and it resolved fewer than were open."""
    rng = np.random.default_rng(7)
    pairs = problem.sample_pairs(400, rng)
    full = problem.table(pairs).check(problem.wrenches)
    v = LazyVerdicts(problem.table(pairs), problem.wrenches)
    open0 = v.undecided.copy()
    assert open0.sum() > 20  # the cheap stages leave work: the test has teeth
    hold = rng.uniform(0.0, 0.3, size=(len(pairs), 2))
    for kw in ({}, {"hold_cost": hold}):
        exact = search_layers(full, pairs, np.array([1.0, 1.0]), **kw)
        lazy = v.search(lambda S, kw=kw: search_layers(S, pairs, np.array([1.0, 1.0]), **kw))
        assert (exact is None) == (lazy is None)
        if exact is not None and lazy is not None:
            assert lazy.cost == pytest.approx(exact.cost)
            assert full[lazy.nodes, np.arange(full.shape[1])].all()
    done = open0 & ~v.undecided
    assert np.array_equal(v.optimistic[done], full[done])
    assert np.array_equal(v.optimistic & ~v.undecided, full & ~v.undecided)
    assert 0 < done.sum() < open0.sum()
    assert v.checks == full.size and v.resolved == done.sum()
    v.prove_columns()
    assert np.array_equal(v.optimistic.any(axis=0), full.any(axis=0))
