"""The environment's baselines on small verdict matrices whose answers are known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.envs.baselines import (
    Baselines,
    baselines,
    count_moves,
    greedy_select,
    min_regrasp_select,
    normalised_score,
)

# pairs A=(0,0), B=(0,1), D=(2,2); forces: f0 {A}, f1 {B, D}, f2 {D}
SLOTS = np.array([[0, 0], [0, 1], [2, 2]])
S = np.array(
    [
        [True, False, False],  # A
        [False, True, False],  # B
        [False, True, True],  # D
    ]
)


def test_greedy_takes_the_cheap_move_and_pays_later():
    # from A, B costs 1 and D costs 2: greedy takes B, then must move both grippers to D
    seq, checks = greedy_select(S, SLOTS, np.random.default_rng(0))
    assert seq == [0, 1, 2]
    assert count_moves(seq, SLOTS) == 3
    assert checks == 3 + (1 + 3) + (1 + 3)  # first force: all; then keep-check + all


def test_min_regrasp_looks_ahead():
    seq = min_regrasp_select(S, SLOTS)
    assert seq == [0, 2, 2]
    assert count_moves(seq, SLOTS) == 2


def test_baselines_drop_unreachable_pairs_and_unresisted_forces():
    b = baselines(S, SLOTS, np.array([True, True, True]), seed=0)
    assert b == Baselines(greedy=3, min_regrasp=2, infeasible_forces=())
    # D unreachable: f2 is resisted by nothing and drops out; A -> B costs 1 for both
    b = baselines(S, SLOTS, np.array([True, True, False]), seed=0)
    assert b == Baselines(greedy=1, min_regrasp=1, infeasible_forces=(2,))
    assert b.as_info() == {"greedy": 1, "min_regrasp": 1}


@pytest.mark.parametrize(
    ("moves", "failures", "score"),
    [(3, 0, 0.0), (2, 0, 1.0), (4, 0, -1.0), (2, 1, -1.0), (1, 0, 2.0)],
)
def test_normalised_score(moves, failures, score):
    assert normalised_score(moves, failures, Baselines(3, 2)) == pytest.approx(score)


def test_score_when_greedy_is_optimal_counts_moves():
    assert normalised_score(4, 0, Baselines(4, 4)) == 0.0
    assert normalised_score(5, 0, Baselines(4, 4)) == -1.0


def test_cost_to_go_on_a_hand_solved_chain():
    # three pairs; slots: A=(0,0), B=(0,1) (one move from A), C=(1,1) (two from A)
    from forceplan.envs.baselines import cost_to_go

    slots = np.array([[0, 0], [0, 1], [1, 1]])
    S = np.array(
        [
            [1, 1, 0, 1],  # A fails force 2
            [1, 0, 1, 1],  # B fails force 1
            [0, 1, 1, 1],  # C fails force 0
        ],
        dtype=bool,
    )
    V = cost_to_go(S, slots)
    inf = np.inf
    # at the last force every stable pair is done; force 2: B or C hold to the end (0);
    # force 1: A must move (to B: 1), C stays (0); force 0: A -> C at force 1 (2) or
    # A -> B at force 2 (1): 1; B -> A at 1, then A -> B at 2: 2, or B -> C at 1: 1
    assert np.array_equal(V[:, 3], [0, 0, 0])
    assert np.array_equal(V[:, 2], [inf, 0, 0])
    assert np.array_equal(V[:, 1], [1, inf, 0])
    assert np.array_equal(V[:, 0], [1, 1, inf])
    best = min_regrasp_select(S, slots)
    assert count_moves(best, slots) == V[:, 0].min() == 1
