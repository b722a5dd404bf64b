"""The layered DP against Dijkstra on the full graph, and small graphs with exact costs."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from forceplan.planner.sequence.search import move_cost, search_layers


def dijkstra(stable, keys, weights):
    return dijkstra_cost(stable, lambda a, b: move_cost(keys, weights, a, b))


def test_exact_costs_on_a_hand_made_graph():
    # configs: (L, R) = (0,0), (0,1), (1,1), (2,2)
    keys = np.array([[0, 0], [0, 1], [1, 1], [2, 2]])
    stable = np.array(
        [
            [1, 1, 0, 0],  # (0,0) resists f0, f1
            [0, 1, 1, 0],  # (0,1) resists f1, f2
            [0, 0, 1, 1],  # (1,1) resists f2, f3
            [1, 1, 1, 1],  # (2,2) resists all
        ],
        dtype=bool,
    )
    p = search_layers(stable, keys, np.array([1.0, 1.0]))
    assert p.cost == 0 and list(p.nodes) == [3, 3, 3, 3]
    stable[3] = False
    p = search_layers(stable, keys, np.array([1.0, 1.0]))
    # (0,0) -> (1,1) moves both grippers (2), as does (0,0) -> (0,1) -> (1,1) (1 + 1)
    assert p.cost == 2 and p.nodes[0] == 0 and p.nodes[-1] == 2
    # make (1,1) resist only f3: the cheapest is still 2, and f2 needs (0,1) or (1,1)
    stable[2, 2] = False
    p = search_layers(stable, keys, np.array([1.0, 1.0]))
    assert p.cost == 2 and list(p.nodes) in ([0, 1, 1, 2], [0, 0, 1, 2])
    # weights: a right move costs 5, left 1 -> every path needs one right move and one left
    p = search_layers(stable, keys, np.array([1.0, 5.0]))
    assert p.cost == 6


def test_infeasible_returns_none():
    stable = np.array([[1, 0], [1, 0]], dtype=bool)
    assert search_layers(stable, np.array([[0, 0], [1, 1]]), np.array([1.0, 1.0])) is None


@pytest.mark.parametrize("seed", range(8))
def test_matches_dijkstra_on_random_graphs(seed):
    rng = np.random.default_rng(seed)
    N, m = 25, 7
    keys = np.unique(rng.integers(0, 5, size=(N, 2)), axis=0)
    N = len(keys)
    stable = rng.random((N, m)) < 0.3
    stable[rng.integers(N, size=m), np.arange(m)] = True
    w = np.array([1.0, 1.0]) if seed % 2 == 0 else np.array([1.0, 2.5])
    p = search_layers(stable, keys, w)
    assert p is not None
    assert p.cost == pytest.approx(dijkstra(stable, keys, w))
    # the path is valid and its cost adds up
    assert all(stable[c, i] for i, c in enumerate(p.nodes))
    assert sum(
        move_cost(keys, w, a, b) for a, b in zip(p.nodes[:-1], p.nodes[1:], strict=True)
    ) == pytest.approx(p.cost)


def release_cost(keys, holdable, p, a, b, lc=None, ec=None):
    """Link cost with the direct-release penalty (and leave / enter costs), case by case."""
    moved = keys[a] != keys[b]
    nh = p * (~holdable).astype(float)
    lc = np.zeros(keys.shape) if lc is None else lc
    ec = np.zeros(keys.shape) if ec is None else ec
    if not moved.any():
        return 0.0
    if moved.all():  # both: hold with 0 of a then 1 of b, or 1 of a then 0 of b
        extra = lc[a].sum() + ec[b].sum()
        return 2.0 + min(nh[a, 0] + nh[b, 1], nh[a, 1] + nh[b, 0]) + extra
    k = int(np.flatnonzero(~moved)[0])  # the gripper that holds
    j = 1 - k  # the one that moves
    return 1.0 + nh[a, k] + lc[a, j] + ec[b, j]


def dijkstra_cost(stable, cost):
    N, m = stable.shape
    dist = {}
    pq = [(0.0, 0, c) for c in range(N) if stable[c, 0]]
    heapq.heapify(pq)
    while pq:
        d, i, c = heapq.heappop(pq)
        if (i, c) in dist:
            continue
        dist[(i, c)] = d
        if i == m - 1:
            return d
        for b in range(N):
            if stable[b, i + 1] and (i + 1, b) not in dist:
                heapq.heappush(pq, (d + cost(c, b), i + 1, b))
    return None


def _random_layers(rng, n, m, n_states, p_stable):
    """Distinct two-gripper keys (arm states < n_states) and a stability matrix in which
    every force has at least one stable configuration."""
    keys = np.unique(rng.integers(0, n_states, size=(n, 2)), axis=0)
    stable = rng.random((len(keys), m)) < p_stable
    stable[rng.integers(len(keys), size=m), np.arange(m)] = True
    return keys, stable


def _per_state(keys, per_arm_state):
    """A per-configuration (N, 2) table from a per-arm-state (2, n_states) one."""
    return np.stack([per_arm_state[0][keys[:, 0]], per_arm_state[1][keys[:, 1]]], axis=1)


def test_release_penalty_prefers_the_direct_regrasp():
    # f0 needs (0,0); f1 needs (1,0) or (0,1): one move either way. Only the right
    # gripper's state 0 holds alone, so releasing the left (right holds) is direct.
    keys = np.array([[0, 0], [1, 0], [0, 1]])
    stable = np.array([[1, 0], [0, 1], [0, 1]], dtype=bool)
    holdable = np.array([[False, True], [False, True], [False, False]])
    p = search_layers(stable, keys, np.array([1.0, 1.0]), holdable=holdable, release_penalty=0.1)
    assert list(p.nodes) == [0, 1] and p.cost == pytest.approx(1.0)
    # nobody holds alone: still one move, now with one penalised release
    p = search_layers(
        stable, keys, np.array([1.0, 1.0]), holdable=np.zeros((3, 2), bool), release_penalty=0.1
    )
    assert p.cost == pytest.approx(1.1)
    # the penalty never buys an extra move: (0,0) -> (1,1) directly costs 2 + penalties
    keys = np.array([[0, 0], [1, 1]])
    stable = np.array([[1, 0], [0, 1]], dtype=bool)
    holdable = np.array([[True, False], [False, True]])  # left of a, right of b
    p = search_layers(stable, keys, np.array([1.0, 1.0]), holdable=holdable, release_penalty=0.1)
    assert p.cost == pytest.approx(2.0)  # hold with left (state 0), then with right (state 1)
    holdable = np.array([[False, True], [False, True]])  # right of a and of b: one order is direct
    p = search_layers(stable, keys, np.array([1.0, 1.0]), holdable=holdable, release_penalty=0.1)
    assert p.cost == pytest.approx(2.1)


@pytest.mark.parametrize("seed", range(8))
def test_release_penalty_matches_dijkstra_on_random_graphs(seed):
    rng = np.random.default_rng(100 + seed)
    m = 7
    keys, stable = _random_layers(rng, 25, m, 5, 0.3)
    # holdability belongs to an arm state (a key), not to a configuration
    holdable = _per_state(keys, rng.random((2, 5)) < 0.4)
    pen = 1.0 / (2 * m + 1)
    p = search_layers(stable, keys, np.array([1.0, 1.0]), holdable=holdable, release_penalty=pen)
    want = dijkstra_cost(stable, lambda a, b: release_cost(keys, holdable, pen, a, b))
    assert p.cost == pytest.approx(want)
    # same number of moves as without the penalty
    plain = search_layers(stable, keys, np.array([1.0, 1.0]))
    assert np.floor(p.cost + 1e-9) == plain.cost
    got = sum(
        release_cost(keys, holdable, pen, a, b)
        for a, b in zip(p.nodes[:-1], p.nodes[1:], strict=True)
    )
    assert got == pytest.approx(p.cost)


@pytest.mark.parametrize("seed", range(6))
def test_leave_and_enter_costs_match_dijkstra(seed):
    rng = np.random.default_rng(200 + seed)
    m = 6
    keys, stable = _random_layers(rng, 20, m, 4, 0.35)
    # per arm state, like holdability
    h_state = rng.random((2, 4)) < 0.5
    bad = rng.random((2, 4)) < 0.4
    holdable = _per_state(keys, h_state)
    lc = 0.7 * _per_state(keys, bad)
    ec = 0.3 * _per_state(keys, bad)
    p = search_layers(
        stable,
        keys,
        np.array([1.0, 1.0]),
        holdable=holdable,
        release_penalty=1.01,
        leave_cost=lc,
        enter_cost=ec,
    )
    want = dijkstra_cost(stable, lambda a, b: release_cost(keys, holdable, 1.01, a, b, lc, ec))
    assert p.cost == pytest.approx(want)
    got = sum(
        release_cost(keys, holdable, 1.01, a, b, lc, ec)
        for a, b in zip(p.nodes[:-1], p.nodes[1:], strict=True)
    )
    assert got == pytest.approx(p.cost)


def test_leave_cost_steers_away_from_a_blocked_retreat():
    # f0: (0,0); f1: (1,0) or (0,1). Both holders hold alone, but the left state 0 cannot
    # retreat straight: moving the right (left holds) is the cheaper regrasp.
    keys = np.array([[0, 0], [1, 0], [0, 1]])
    stable = np.array([[1, 0], [0, 1], [0, 1]], dtype=bool)
    holdable = np.ones((3, 2), bool)
    lc = np.array([[1.01, 0.0], [0.0, 0.0], [1.01, 0.0]])
    p = search_layers(
        stable, keys, np.array([1.0, 1.0]), holdable=holdable, release_penalty=1.01, leave_cost=lc
    )
    assert list(p.nodes) == [0, 2] and p.cost == pytest.approx(1.0)


def hold_link_cost(keys, w, hc, a, b, lc=None, ec=None):
    """Link cost with graded hold costs, every way the link can be made, the cheapest.

    Keeping gripper k (its state in a and b is the same) while the other, j, moves costs
    w_j + hc[b, k] (the holder's cost) + leave / enter costs of j; moving both costs Σw +
    the cheaper of the two release orders (hold with 0 of a then 1 of b, or the reverse).
    """
    if a == b:
        return 0.0
    lc = np.zeros(keys.shape) if lc is None else lc
    ec = np.zeros(keys.shape) if ec is None else ec
    options = [w.sum() + lc[a].sum() + ec[b].sum() + min(hc[a, 0] + hc[b, 1], hc[a, 1] + hc[b, 0])]
    for k in range(2):
        if keys[a, k] == keys[b, k]:
            j = 1 - k
            options.append(w[j] + hc[b, k] + lc[a, j] + ec[b, j])
    return min(options)


def test_hold_cost_exact_costs_on_a_hand_made_graph():
    w = np.array([1.0, 1.0])
    # f0 needs (0,0); f1 needs (1,0) (the left moves, the right holds in its state 0) or
    # (0,1) (the right moves, the left holds in its state 0)
    keys = np.array([[0, 0], [1, 0], [0, 1]])
    stable = np.array([[1, 0], [0, 1], [0, 1]], dtype=bool)
    # per arm state: [left state 0, 1], [right state 0, 1]
    p = search_layers(stable, keys, w, hold_cost=_per_state(keys, np.array([[0.5, 0], [0.2, 0]])))
    assert list(p.nodes) == [0, 1] and p.cost == pytest.approx(1.2)  # the right holds: 0.2
    p = search_layers(stable, keys, w, hold_cost=_per_state(keys, np.array([[0.1, 0], [0.2, 0]])))
    assert list(p.nodes) == [0, 2] and p.cost == pytest.approx(1.1)  # the left holds: 0.1
    # graded: a holder at half the penalty beats one at the full penalty
    p = search_layers(stable, keys, w, hold_cost=_per_state(keys, np.array([[1.0, 0], [0.5, 0]])))
    assert list(p.nodes) == [0, 1] and p.cost == pytest.approx(1.5)
    # all zero: a plain minimum-move search
    p = search_layers(stable, keys, w, hold_cost=np.zeros((3, 2)))
    assert p.cost == 1.0
    # both grippers move: the cheaper release order, (right of a, then left of b) here
    keys = np.array([[0, 0], [1, 1]])
    stable = np.array([[1, 0], [0, 1]], dtype=bool)
    hc = np.array([[0.5, 0.1], [0.0, 0.3]])  # (left, right) holders of a and of b
    p = search_layers(stable, keys, w, hold_cost=hc)
    assert list(p.nodes) == [0, 1] and p.cost == pytest.approx(2.0 + min(0.5 + 0.3, 0.1 + 0.0))
    # among the minimum-move sequences, the one with the cheaper holders
    keys = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    stable = np.array([[1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1]], dtype=bool)
    hc = _per_state(keys, np.array([[0.3, 0.0], [0.1, 0.4]]))
    p = search_layers(stable, keys, w, hold_cost=hc)
    # (0,0) -> (1,0) -> (1,1): right 0 holds (0.1), then left 1 (0.0); via (0,1): 0.3 + 0.4
    assert list(p.nodes) == [0, 1, 3] and p.cost == pytest.approx(2.1)
    with pytest.raises(ValueError, match="hold_cost"):
        search_layers(stable, keys, w, hold_cost=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="hold_cost"):
        search_layers(stable, keys[:, :1], np.array([1.0]), hold_cost=np.zeros((4, 2)))


@pytest.mark.parametrize("seed", range(6))
def test_hold_cost_matches_dijkstra_on_random_graphs(seed):
    rng = np.random.default_rng(300 + seed)
    m = 6
    keys, stable = _random_layers(rng, 22, m, 4, 0.35)
    w = np.array([1.0, 1.0]) if seed % 2 == 0 else np.array([1.0, 2.0])
    # graded per arm state as the outer loop makes them (0, half or all of a penalty), and
    # on odd seeds costs above a move, where moving both can beat keeping one
    pen = 0.1 if seed % 2 == 0 else 1.7
    hc = _per_state(keys, pen * rng.choice([0.0, 0.5, 1.0], size=(2, 4)))
    lc = 0.4 * _per_state(keys, rng.random((2, 4)) < 0.3)
    ec = 0.2 * _per_state(keys, rng.random((2, 4)) < 0.3)
    p = search_layers(stable, keys, w, hold_cost=hc, leave_cost=lc, enter_cost=ec)
    want = dijkstra_cost(stable, lambda a, b: hold_link_cost(keys, w, hc, a, b, lc, ec))
    assert p.cost == pytest.approx(want)
    assert all(stable[c, i] for i, c in enumerate(p.nodes))
    got = sum(
        hold_link_cost(keys, w, hc, a, b, lc, ec)
        for a, b in zip(p.nodes[:-1], p.nodes[1:], strict=True)
    )
    assert got == pytest.approx(p.cost)


def test_both_cost_splits_a_two_gripper_regrasp_when_moves_tie():
    w = np.array([1.0, 1.0])
    # f0 needs (0,0), f2 needs (1,1); f1 is resisted by (0,0), by (1,0) and by (1,1).
    # Two moves either way: both grippers at once (0,0) -> (1,1), or the left first,
    # (0,0) -> (1,0), then the right, (1,0) -> (1,1).
    keys = np.array([[0, 0], [1, 0], [1, 1]])
    stable = np.array([[1, 1, 0], [0, 1, 0], [0, 1, 1]], dtype=bool)
    hc = np.zeros((3, 2))
    p = search_layers(stable, keys, w, hold_cost=hc)
    assert p.cost == pytest.approx(2.0)
    # with the two-gripper link's own cost, the split sequence is the cheaper one
    p = search_layers(stable, keys, w, hold_cost=hc, both_cost=0.5)
    assert list(p.nodes) == [0, 1, 2] and p.cost == pytest.approx(2.0)
    # without the intermediate configuration the regrasp must move both: 2 + 0.5
    p = search_layers(stable[[0, 2]], keys[[0, 2]], w, hold_cost=hc[[0, 2]], both_cost=0.5)
    assert p.nodes[0] == 0 and p.nodes[-1] == 1 and p.cost == pytest.approx(2.5)
    with pytest.raises(ValueError, match="both_cost"):
        search_layers(stable, keys, w, both_cost=-0.1)
    with pytest.raises(ValueError, match="both_cost"):
        search_layers(stable, keys[:, :1], np.array([1.0]), both_cost=0.5)


@pytest.mark.parametrize("seed", range(6))
def test_both_cost_matches_dijkstra_on_random_graphs(seed):
    rng = np.random.default_rng(500 + seed)
    keys, stable = _random_layers(rng, 22, 6, 4, 0.35)
    w = np.array([1.0, 1.0]) if seed % 2 == 0 else np.array([1.0, 2.0])
    hc = _per_state(keys, 0.3 * rng.choice([0.0, 0.5, 1.0], size=(2, 4)))
    lc = 0.4 * _per_state(keys, rng.random((2, 4)) < 0.3)
    both = [0.25, 0.9, 2.5][seed % 3]

    def link(a, b):
        c = hold_link_cost(keys, w, hc, a, b, lc)
        moves_both = a != b and all(keys[a] != keys[b])
        return c + both if moves_both else c

    p = search_layers(stable, keys, w, hold_cost=hc, leave_cost=lc, both_cost=both)
    assert p.cost == pytest.approx(dijkstra_cost(stable, link))
    got = sum(link(a, b) for a, b in zip(p.nodes[:-1], p.nodes[1:], strict=True))
    assert got == pytest.approx(p.cost)


def test_allowed_exact_costs_on_a_hand_made_graph():
    keys = np.array([[0, 0], [0, 1], [1, 1], [2, 2]])
    stable = np.array([[1, 1, 0, 0], [0, 1, 1, 0], [0, 0, 1, 1], [1, 1, 1, 1]], dtype=bool)
    w = np.array([1.0, 1.0])
    ones = np.ones(4, dtype=bool)
    assert search_layers(stable, keys, w, allowed=ones).cost == 0
    # dropping (2,2), which resists everything: (0,0) -> (0,1) -> (1,1) or straight to (1,1)
    p = search_layers(stable, keys, w, allowed=np.array([1, 1, 1, 0], dtype=bool))
    assert p.cost == 2 and p.nodes[0] == 0 and p.nodes[-1] == 2 and 3 not in p.nodes
    # also dropping (1,1): nothing resists f3
    assert search_layers(stable, keys, w, allowed=np.array([1, 1, 0, 0], dtype=bool)) is None
    # dropping (0,0): f0 is resisted by (2,2) only, then f3 too: stay there
    p = search_layers(stable, keys, w, allowed=np.array([0, 1, 1, 1], dtype=bool))
    assert p.cost == 0 and list(p.nodes) == [3, 3, 3, 3]
    # the mask does not modify the caller's matrix
    assert stable[3].all()
    # with hold costs (as the outer loop calls it): via (0,1), keeping the left (state 0,
    # cost 0.3) then the right (state 1, cost 0.2), costs 2.5; moving both from (0,0) to
    # (1,1) costs 2 + min(0.3 + 0.2, 0.1 + 0.1) = 2.2 (hold with the right of (0,0) first)
    hc = _per_state(keys, np.array([[0.3, 0.1, 0.0], [0.1, 0.2, 0.0]]))
    p = search_layers(stable, keys, w, allowed=np.array([1, 1, 1, 0], dtype=bool), hold_cost=hc)
    assert list(p.nodes) == [0, 0, 2, 2] and p.cost == pytest.approx(2.2)


@pytest.mark.parametrize("seed", range(6))
def test_allowed_matches_dijkstra_on_the_remaining_graph(seed):
    rng = np.random.default_rng(400 + seed)
    m = 6
    keys, stable = _random_layers(rng, 25, m, 5, 0.35)
    allowed = rng.random(len(keys)) < 0.7
    w = np.array([1.0, 1.0]) if seed % 2 == 0 else np.array([1.0, 2.5])
    sub = stable & allowed[:, None]
    p = search_layers(stable, keys, w, allowed=allowed)
    want = dijkstra(sub, keys, w) if sub.any(axis=0).all() else None
    if want is None:
        assert p is None
        return
    assert p.cost == pytest.approx(want)
    assert allowed[p.nodes].all() and all(stable[c, i] for i, c in enumerate(p.nodes))
    # the same as removing the nodes' stability outright
    assert search_layers(sub, keys, w).cost == pytest.approx(p.cost)
