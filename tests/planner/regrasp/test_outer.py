"""The outer loop: layer 1's minimum over its own samples, and the moves-first search."""

from __future__ import annotations

import time

import numpy as np
import pytest

from forceplan.planner.errors import RegraspFailedError
from forceplan.planner.regrasp.outer import MotionSequencePlanner
from forceplan.planner.regrasp.types import BlamedRegrasp, RegraspFailure, RegraspOptions
from forceplan.planner.sequence.min_regrasp import compress, lazy_search
from forceplan.planner.sequence.problem import (
    Layer1Problem,
    SelectedConfiguration,
    StableSequence,
    count_moves,
)
from forceplan.planner.sequence.search import search_layers
from forceplan.planner.taskgen import generate_tasks


def test_layer1_minimum_is_min_regrasp_on_the_same_samples() -> None:
    """The bound the moves with motion are compared with: layer 1's own lazy exact search
    (``lazy_search``, from its own table) over the same pairs gives the same minimum, and a
    sequence with it exists among those pairs."""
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
    mp.options = RegraspOptions.defaults(moves_first=True, moves_first_failures=3)
    mp.failures = np.array([0, 2, 0])
    w = mp._move_weight(zero, zero)
    first = search_layers(S, pairs, np.array([w, w]), hold_cost=hold)
    assert first is not None and count_moves(compress(first.nodes, pairs)) == 1
    assert list(first.nodes) == [0, 1]
    # after moves_first_failures failed regrasps the penalties count at face value again
    mp.failures = np.array([0, 2, 1])
    assert mp._move_weight(zero, zero) == 1.0
    mp.options = RegraspOptions.defaults(moves_first=True, moves_first_failures=None)
    assert mp._move_weight(zero, zero) == w
    mp.options = RegraspOptions.defaults(moves_first=False)
    assert mp._move_weight(zero, zero) == 1.0
    mp.options = RegraspOptions.defaults(moves_first=True, moves_first_failures=None)
    # a tie among minimum-move sequences still goes to the cheaper preference
    S2 = np.array([[True, False], [False, True], [False, True], [False, True]])
    pairs2 = np.vstack([pairs, [[0, 4]]])  # D: the right gripper moves, held by A's left
    hold2 = np.vstack([hold, [[0.0, 0.0]]])
    mp.S, mp.hold_cost = S2, hold2
    w = mp._move_weight(np.zeros((4, 2)), np.zeros((4, 2)))
    tie = search_layers(S2, pairs2, np.array([w, w]), hold_cost=hold2)
    assert tie is not None and list(tie.nodes) == [0, 3]


def test_both_move_penalty_splits_a_regrasp_only_among_the_fewest_moves() -> None:
    """A = (0,0) resists f0, C = (1,1) resists f1-f3, B = (2,0) f1, D = (2,1) f2. Every
    two-move sequence moves both grippers at once (A -> C, or A -> B -> C); the only one
    without such a regrasp, A -> B -> D -> C, has three moves. At face value a two-gripper
    cost of 5 buys it; with ``moves_first`` the fewest moves stay."""
    pairs = np.array([[0, 0], [1, 1], [2, 0], [2, 1]])
    S = np.array(
        [[1, 0, 0, 0], [0, 1, 1, 1], [0, 1, 0, 0], [0, 0, 1, 0]],
        dtype=bool,
    )
    hold = np.zeros((4, 2))
    zero = np.zeros((4, 2))
    face = search_layers(S, pairs, np.array([1.0, 1.0]), hold_cost=hold, both_cost=5.0)
    assert face is not None and list(face.nodes) == [0, 2, 3, 1]
    assert count_moves(compress(face.nodes, pairs)) == 3
    mp = MotionSequencePlanner.__new__(MotionSequencePlanner)
    mp.S, mp.hold_cost = S, hold
    mp.options = RegraspOptions.defaults(
        moves_first=True, moves_first_failures=None, both_move_penalty=5.0
    )
    mp.failures = np.zeros(4, dtype=int)
    w = mp._move_weight(zero, zero)
    first = search_layers(S, pairs, np.array([w, w]), hold_cost=hold, both_cost=5.0)
    assert first is not None and count_moves(compress(first.nodes, pairs)) == 2
    # with D resisting f3 too, A -> B -> D (two one-gripper regrasps) ties with the
    # two-gripper sequences in moves and wins on the penalty
    S3 = S.copy()
    S3[3, 3] = True
    tie = search_layers(S3, pairs, np.array([w, w]), hold_cost=hold, both_cost=5.0)
    assert tie is not None and list(tie.nodes) == [0, 2, 3, 3]


def test_a_failed_first_release_makes_its_holder_dearer_in_every_pair_sharing_it() -> None:
    """Regrasp 1 -> 2 (the left gripper moves, the right, arm state 7, holds) fails at its
    first release: every sampled pair whose right arm state is 7 becomes a dearer holder for
    the right gripper, and only those; a failure of no particular holder adds nothing."""
    pairs = np.array([[0, 7], [1, 7], [2, 7], [0, 8], [3, 8]])
    mp = MotionSequencePlanner.__new__(MotionSequencePlanner)
    mp.options = RegraspOptions.defaults(
        failure_penalty=2.0, holder_failure_penalty=2.0, max_config_failures=3
    )
    mp.pairs, mp.S = pairs, np.ones((5, 3), dtype=bool)
    mp.row = {(int(a), int(b)): i for i, (a, b) in enumerate(pairs)}
    mp._reset_search()
    mp.allowed = np.ones(5, dtype=bool)
    mp.hold_cost = np.zeros((5, 2))
    confs = (
        SelectedConfiguration(0, 7, (0,)),
        SelectedConfiguration(1, 7, (1,)),
        SelectedConfiguration(3, 8, (2,)),
    )
    seq = StableSequence(confs, 2, 0, 5, None, {})
    fail = RegraspFailure("no motion in ('U', 'right', 59) from ('S',) to ('T',)", "right")
    mp._blame(BlamedRegrasp(1, 1, (1, 7), (1,), fail), seq, None)
    assert mp.hold_cost[:, 1].tolist() == [2.0, 2.0, 2.0, 0.0, 0.0]
    assert not mp.hold_cost[:, 0].any()
    assert mp.holder_fail == {(1, 7): 2.0}
    # the blamed end is penalised as before, and nothing is removed yet
    assert mp.fail_enter[1, 0] == 2.0 and mp.allowed.all()
    mp._blame(BlamedRegrasp(2, 2, (3, 8), (2,), RegraspFailure("budget")), seq, None)
    assert mp.hold_cost[:, 1].tolist() == [2.0, 2.0, 2.0, 0.0, 0.0]
    # with holder_failure_penalty 0 only the blamed end is penalised
    mp.options = RegraspOptions.defaults(holder_failure_penalty=0.0)
    mp._blame(BlamedRegrasp(1, 1, (1, 7), (1,), fail), seq, None)
    assert mp.hold_cost[:, 1].tolist() == [2.0, 2.0, 2.0, 0.0, 0.0]


def test_forces_the_samples_miss_are_covered_by_pairs_that_resist_them() -> None:
    """With few samples some force is resisted by none of them; pairs that resist it,
    collision-free and holding the board alone at x, are added from all pairs; with
    ``cover_samples=0`` the samples stay as drawn."""
    # a drill near a short edge of the heavy board, which few pairs resist
    task = generate_tasks("tick-drilling", 1, 100, mass="heavy")[0]
    mp = MotionSequencePlanner(task, seed=1, samples=200)
    mp.rng = np.random.default_rng(1)
    mp.problem = problem = Layer1Problem(task)
    pairs = problem.sample_pairs(800, mp.rng)
    pairs = pairs[problem.gravity_stability(pairs)][:200]
    S, checks = problem.stability(pairs)
    assert not S.any(axis=0).all()  # the case under test: a force no sample resists
    k = mp.options.cover_samples
    p2, S2, c2 = mp._cover_forces(pairs, S, checks)
    assert np.array_equal(p2[: len(pairs)], pairs) and np.array_equal(S2[: len(pairs)], S)
    extra = p2[len(pairs) :]
    assert len(extra) and len({tuple(p) for p in p2}) == len(p2)
    assert problem.reach.free_matrix()[extra[:, 0], extra[:, 1]].all()
    assert problem.gravity_stability(extra).all()
    assert np.array_equal(S2[len(pairs) :], problem.stability(extra)[0])
    missed = np.flatnonzero(~S.any(axis=0))
    assert S2[:, missed].any(axis=0).all()
    assert len(extra) <= k * len(missed) and c2 > checks
    mp.options = RegraspOptions.defaults(cover_samples=0)
    p0, S0, _ = mp._cover_forces(pairs, S, checks)
    assert p0 is pairs and S0 is S


def test_removals_that_leave_a_force_unresisted_bring_new_samples() -> None:
    """Removing every sample that resists force 0 (as failed regrasps do) would leave no
    stable sequence; the outer loop adds pairs that resist it (never a removed one, with
    their own costs) and the search finds a sequence; with ``cover_rounds=0`` it gives up
    as before."""
    task = generate_tasks("tick-drilling", 1, 3)[0]
    mp = MotionSequencePlanner(task, seed=2, samples=150)
    mp.deadline = time.perf_counter() + 120.0
    mp.rng = np.random.default_rng(2)
    mp.problem = Layer1Problem(task)
    mp._sample_configurations()
    mp.t_layer1 = 0.0
    mp._start()
    mp._regrasp_costs()
    mp._reset_search()
    n0 = len(mp.pairs)
    removed = {tuple(p) for p in mp.pairs[mp.S[:, 0]]}
    mp.allowed[mp.S[:, 0]] = False
    seq, nodes = mp._search_sequence()
    n1 = len(mp.pairs)
    assert mp.recovers == 1 and n1 > n0
    arrays = (mp.S, mp.allowed, mp.hold_cost, mp.leave_prior, mp.enter_prior, mp.fail_enter)
    assert all(len(a) == n1 for a in arrays) and len(mp.failures) == n1
    new = {tuple(p) for p in mp.pairs[n0:]}
    assert not new & removed and len(new) == n1 - n0
    assert all(mp.row[p] >= n0 for p in new)
    first = seq.configurations[0]
    assert 0 in first.forces and (first.left, first.right) in new
    assert np.array_equal(mp.S[n0:], mp.problem.stability(mp.pairs[n0:])[0])
    # without the rounds: the same removal is the end of the search
    mp.options = RegraspOptions.defaults(cover_rounds=0)
    mp.allowed[mp.S[:, 0]] = False
    with pytest.raises(RegraspFailedError, match="no stable sequence left"):
        mp._search_sequence()


@pytest.mark.parametrize("mass", ["light", "heavy"])
def test_the_first_pairs_that_hold_are_those_of_checking_every_pair(mass: str) -> None:
    """Layer 1's samples are the first n drawn pairs that hold the board against its weight
    alone: checked a block at a time they are the same pairs as checking all of them (the
    light board: nearly every pair holds, one block; the heavy: about a third, two)."""
    task = generate_tasks("tick-drilling", 1, 0, mass=mass)[0]
    mp = MotionSequencePlanner(task, seed=3)
    mp.problem = Layer1Problem(task)
    cand = mp.problem.sample_pairs(1200, np.random.default_rng(5))
    n = 300
    every = cand[mp.problem.gravity_stability(cand)][:n]
    got = mp._first_holding(cand, n)
    assert np.array_equal(got, every)
    assert len(got) == n
    # fewer holding pairs than asked for: all of them, in order
    assert np.array_equal(
        mp._first_holding(cand[:200], n), cand[:200][mp.problem.gravity_stability(cand[:200])]
    )


def _costs(task, weight: float) -> MotionSequencePlanner:
    mp = MotionSequencePlanner(
        task, seed=2, samples=100, options=RegraspOptions.defaults(success_weight=weight)
    )
    mp.deadline = time.perf_counter() + 120.0
    mp.rng = np.random.default_rng(2)
    mp.problem = Layer1Problem(task)
    mp._sample_configurations()
    mp.t_layer1 = 0.0
    mp._start()
    mp._regrasp_costs()
    return mp


def test_success_prior_replaces_the_hand_set_costs_only_where_no_grip_holds_alone() -> None:
    """Heavy board (no grip holds it alone at x): with ``success_weight`` the search's hold,
    leave and enter costs are the learned model's role costs of the same arm states; with 0
    they are the hand-set ones (p or p/2 per release, p per blocked corridor). The light
    board, where grips hold alone, keeps the hand-set costs whatever the weight."""
    from forceplan.planner.regrasp.pose_tables import (
        corridor_ok_at_pose,
        holdable_at_pose,
        swing_ok_at_pose,
    )
    from forceplan.planner.regrasp.success_model import (
        RegraspSuccessModel,
        arm_state_features,
        role_costs,
    )

    heavy = generate_tasks("random-drilling", 1, 5, mass="heavy")[0]
    hand = _costs(heavy, 0.0)
    p = hand.options.release_penalty
    assert set(np.unique(hand.hold_cost)) <= {p / 2, p}
    assert set(np.unique(hand.leave_prior)) <= {0.0, p}
    learned = _costs(heavy, 1.5)
    assert np.array_equal(learned.pairs, hand.pairs)
    h = holdable_at_pose(learned.problem, learned.X)
    sw = swing_ok_at_pose(learned.problem, learned.rp, learned.X, h)
    cor = corridor_ok_at_pose(learned.problem, learned.rp, learned.X)
    feats = arm_state_features(learned.problem, learned.rp, learned.X, h, sw, cor)
    want = role_costs(RegraspSuccessModel.load(), feats, learned.pairs, 1.5)
    np.testing.assert_allclose(learned.hold_cost, want["hold"])
    np.testing.assert_allclose(learned.leave_prior, want["leave"])
    np.testing.assert_allclose(learned.enter_prior, want["enter"])
    assert learned.hold_cost.max() > learned.hold_cost.min() >= 0.0
    light = generate_tasks("random-drilling", 1, 5, mass="light")[0]
    a, b = _costs(light, 0.0), _costs(light, 1.5)
    assert np.array_equal(a.hold_cost, b.hold_cost) and (a.hold_cost == 0).any()
    assert np.array_equal(a.leave_prior, b.leave_prior)
