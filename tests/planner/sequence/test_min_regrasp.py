"""min-regrasp over the whole candidate set: brute force on a tiny set, the lazy stability
decisions against the full matrix, exhaustive versus sampled candidate sets."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from forceplan.planner.plan import plan_dict
from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp, plan_stable_sequence
from forceplan.planner.sequence.min_regrasp import lazy_search
from forceplan.planner.sequence.problem import Layer1Problem, count_moves
from forceplan.planner.sequence.search import search_layers
from forceplan.planner.taskgen import generate_tasks


@pytest.fixture(scope="module")
def problem():
    task = generate_tasks("tick-drilling", 1, 3)[0]
    return Layer1Problem(replace(task, forces=task.forces[::8]))  # 5 forces


def brute_force(S, pairs):
    """Fewest gripper moves over every sequence of one stable configuration per force."""
    cols = [np.flatnonzero(S[:, i]) for i in range(S.shape[1])]
    best = None
    for seq in itertools.product(*cols):
        p = pairs[list(seq)]
        cost = int((p[1:] != p[:-1]).sum())
        best = cost if best is None else min(best, cost)
    return best


def test_lazy_search_on_a_tiny_candidate_set_equals_brute_force(problem):
    rng = np.random.default_rng(0)
    allp = problem.all_pairs()
    full = problem.table(allp).check(problem.wrenches)
    found = 0
    for _ in range(40):
        pick = allp[rng.choice(len(allp), 9, replace=False)]
        S = problem.table(pick).check(problem.wrenches)
        if not S.any(axis=0).all():
            continue
        found += 1
        stable, _, path = lazy_search(problem, pick)
        assert path is not None and path.cost == brute_force(S, pick)
        # the lazy path uses certified verdicts only, and they agree with the full check
        assert stable[path.nodes, np.arange(S.shape[1])].all()
        assert not (stable & ~S).any()
        if found == 5:
            break
    assert found >= 3
    # the whole set: the lazy optimum is the optimum of the full matrix
    _, _, lazy = lazy_search(problem, allp)
    assert lazy.cost == search_layers(full, allp, np.array([1.0, 1.0])).cost


def test_decide_cheap_and_resolve_equal_check(problem):
    pairs = problem.all_pairs()[::40]
    t = problem.table(pairs)
    stable, und = t.decide_cheap(problem.wrenches)
    c, j = np.nonzero(und)
    stable[c, j] = t.resolve(c, j, problem.wrenches)
    assert np.array_equal(stable, problem.table(pairs).check(problem.wrenches))


def test_exhaustive_when_small_enough_and_sampled_otherwise(problem):
    n = problem.candidate_count()
    assert n == len(problem.all_pairs()) > 100
    a = plan_min_regrasp(problem, np.random.default_rng(0), MinRegraspOptions(max_exhaustive=n))
    assert a.exhaustive and a.samples == n and a.candidates == n
    b = plan_min_regrasp(problem, np.random.default_rng(0), MinRegraspOptions(max_exhaustive=100))
    assert not b.exhaustive and b.samples <= problem.defaults.samples and b.candidates == n
    # the whole set's optimum is at most any sample's
    assert a.gripper_moves <= b.gripper_moves
    assert count_moves(a.configurations) == a.gripper_moves
    d = plan_dict(problem, a, "min-regrasp", 0)
    assert d["stats"]["exhaustive"] is True and d["stats"]["candidates"] == n


def test_explicit_samples_always_sample(problem):
    seq, _ = plan_stable_sequence(problem.task, "min-regrasp", 0, samples=200)
    assert not seq.exhaustive and seq.samples == 200
