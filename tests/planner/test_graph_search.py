"""The layered DP against Dijkstra on the full graph, and small graphs with exact costs."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from planner.graph_search import move_cost, search_layers


def dijkstra(stable, keys, weights):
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
                heapq.heappush(pq, (d + move_cost(keys, weights, c, b), i + 1, b))
    return None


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
    assert p.cost == 2 and list(p.nodes) == [0, 1, 1, 2] or list(p.nodes) == [0, 0, 1, 2]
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
