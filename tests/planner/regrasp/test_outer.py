"""The outer loop: layer 1's minimum over its own samples, and the moves-first search."""

from __future__ import annotations

import numpy as np

from forceplan.planner.regrasp.outer import MotionSequencePlanner
from forceplan.planner.sequence.min_regrasp import compress, lazy_search
from forceplan.planner.sequence.problem import Layer1Problem, count_moves
from forceplan.planner.sequence.search import search_layers
from forceplan.planner.taskgen import generate_tasks


def test_layer1_minimum_is_min_regrasp_on_the_same_samples() -> None:
    """The bound the moves with motion are compared with: layer 1's lazy exact search
    (another code path, stability decided lazily) over the same pairs gives the same
    minimum, and a sequence with it exists among those pairs."""
    task = generate_tasks("random-drilling", 1, 0, mass="light")[0]
    mp = MotionSequencePlanner(task, seed=3, samples=300)
    mp.rng = np.random.default_rng(mp.seed)
    mp.problem = Layer1Problem(task)
    mp._sample_configurations()
    got = mp._layer1_minimum()
    _, _, path = lazy_search(mp.problem, mp.pairs)
    assert path is not None
    assert got == count_moves(compress(path.nodes, mp.pairs)) == round(path.cost)
    assert got > 0  # random drilling at 300 samples needs regrasps: the check has teeth


def test_moves_first_weight_keeps_the_fewest_moves_the_penalties_break_ties() -> None:
    """Configuration A resists force 0; B (one gripper moved from A, a release whose holder
    cannot hold alone: 1.01) and C (both moved, every release direct) resist force 1. At
    face value C is cheaper (2 moves against 1 + 1.01); with ``moves_first`` B wins."""
    pairs = np.array([[0, 0], [1, 0], [2, 3]])
    S = np.array([[True, False], [False, True], [False, True]])
    hold = np.array([[0.0, 1.01], [1.01, 1.01], [0.0, 0.0]])
    zero = np.zeros((3, 2))
    face = search_layers(S, pairs, np.array([1.0, 1.0]), hold_cost=hold)
    assert face is not None and count_moves(compress(face.nodes, pairs)) == 2
    mp = MotionSequencePlanner.__new__(MotionSequencePlanner)
    mp.S, mp.hold_cost = S, hold
    w = mp._move_weight(zero, zero)
    first = search_layers(S, pairs, np.array([w, w]), hold_cost=hold)
    assert first is not None and count_moves(compress(first.nodes, pairs)) == 1
    assert list(first.nodes) == [0, 1]
    # a tie among minimum-move sequences still goes to the cheaper preference
    S2 = np.array([[True, False], [False, True], [False, True], [False, True]])
    pairs2 = np.vstack([pairs, [[0, 4]]])  # D: the right gripper moves, held by A's left
    hold2 = np.vstack([hold, [[0.0, 0.0]]])
    mp.S, mp.hold_cost = S2, hold2
    w = mp._move_weight(np.zeros((4, 2)), np.zeros((4, 2)))
    tie = search_layers(S2, pairs2, np.array([w, w]), hold_cost=hold2)
    assert tie is not None and list(tie.nodes) == [0, 3]
