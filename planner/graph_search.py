"""Exact search of the layered stable-configuration graph (Sec. III-A, Fig. 2b).

Column i holds the sampled configurations stable against force i; every node
of column i links to every node of column i+1 with the number of gripper
moves between them as weight. With K grippers the weight of a link a -> b is
Σ_k w_k·[key_k(a) ≠ key_k(b)], where key_k identifies what gripper k does
(its arm state). Instead of materialising the N² links per column, the
dynamic programme takes for each node b the best of: staying (0), keeping
gripper k (group minimum over nodes sharing key_k(b), plus the others'
weights), or moving all (global minimum plus Σw). This is exact (it equals
Dijkstra on the full graph, which the tests check) and O(N·K) per column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INF = np.inf


@dataclass(frozen=True)
class LayeredPath:
    """The optimal path through the layers.

    Attributes:
        nodes: Configuration index chosen for each force. Shape (m,).
        cost: Total weight (gripper moves).
    """

    nodes: np.ndarray
    cost: float


def _group_min(keys: np.ndarray, values: np.ndarray, n_keys: int) -> tuple[np.ndarray, np.ndarray]:
    """Per key: minimum value and the smallest node index attaining it."""
    best = np.full(n_keys, INF)
    np.minimum.at(best, keys, values)
    arg = np.full(n_keys, -1, dtype=int)
    hit = np.flatnonzero(np.isfinite(values) & (values == best[keys]))
    # smallest index attaining the minimum (deterministic tie-break)
    for i in hit[::-1]:
        arg[keys[i]] = i
    return best, arg


def search_layers(
    stable: np.ndarray, keys: np.ndarray, weights: np.ndarray, allowed: np.ndarray | None = None
) -> LayeredPath | None:
    """Minimum-weight path visiting, for each force in order, a node stable against it.

    Args:
        stable: stable[c, i] is True where configuration c resists force i. Shape (N, m).
        keys: Per-gripper identity of each configuration (e.g. arm-state index). Shape (N, K), ints >= 0.
            Distinct configurations must differ in at least one key.
        weights: Cost of changing each gripper. Shape (K,).
        allowed: Optional mask of removed links as a callable-free form: allowed[c] False drops
            node c entirely. Shape (N,).

    Returns:
        The path, or None when some force has no stable node.
    """
    N, m = stable.shape
    K = keys.shape[1]
    w = np.asarray(weights, dtype=float)
    if allowed is not None:
        stable = stable & allowed[:, None]
    n_keys = [int(keys[:, k].max()) + 1 if N else 0 for k in range(K)]
    D = np.where(stable[:, 0], 0.0, INF)
    back = np.full((m, N), -1, dtype=int)
    for i in range(1, m):
        if not np.isfinite(D).any():
            return None
        cand = np.where(stable[:, i], D, INF)  # stay: same node, weight 0
        arg = np.where(np.isfinite(cand), np.arange(N), -1)
        # move everything: the best node overall
        g = int(np.argmin(D))
        c_all = D[g] + w.sum()
        better = c_all < cand
        cand = np.where(better, c_all, cand)
        arg = np.where(better, g, arg)
        for k in range(K):
            best, barg = _group_min(keys[:, k], D, n_keys[k])
            c_k = best[keys[:, k]] + (w.sum() - w[k])
            better = c_k < cand
            cand = np.where(better, c_k, cand)
            arg = np.where(better, barg[keys[:, k]], arg)
        D = np.where(stable[:, i], cand, INF)
        back[i] = np.where(stable[:, i], arg, -1)
    if not np.isfinite(D).any():
        return None
    end = int(np.argmin(D))
    nodes = np.empty(m, dtype=int)
    nodes[-1] = end
    for i in range(m - 1, 0, -1):
        nodes[i - 1] = back[i, nodes[i]]
    return LayeredPath(nodes, float(D[end]))


def move_cost(keys: np.ndarray, weights: np.ndarray, a: int, b: int) -> float:
    """Weight of the link a -> b."""
    return float(np.sum(np.asarray(weights) * (keys[a] != keys[b])))
