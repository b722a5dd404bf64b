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
    hit = np.flatnonzero(np.isfinite(values) & (values == best[keys]))
    # smallest index attaining the minimum (deterministic tie-break)
    arg = np.full(n_keys, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(arg, keys[hit], hit)
    arg[arg == np.iinfo(np.int64).max] = -1
    return best, arg


def search_layers(
    stable: np.ndarray,
    keys: np.ndarray,
    weights: np.ndarray,
    allowed: np.ndarray | None = None,
    holdable: np.ndarray | None = None,
    release_penalty: float = 0.0,
    leave_cost: np.ndarray | None = None,
    enter_cost: np.ndarray | None = None,
    hold_cost: np.ndarray | None = None,
    both_cost: float = 0.0,
) -> LayeredPath | None:
    """Minimum-weight path visiting, for each force in order, a node stable against it.

    Args:
        stable: stable[c, i] is True where configuration c resists force i. Shape (N, m).
        keys: Per-gripper identity of each configuration (e.g. arm-state index). Shape (N, K), ints >= 0.
            Distinct configurations must differ in at least one key.
        weights: Cost of changing each gripper. Shape (K,).
        allowed: Optional mask of removed links as a callable-free form: allowed[c] False drops
            node c entirely. Shape (N,).
        holdable: Optional, two grippers only: holdable[c, k] is True where gripper k of
            configuration c holds the object alone at its pose (so the other gripper can be
            released there, a *direct* regrasp). Shape (N, 2). Each release whose holder is not
            holdable adds ``release_penalty`` to the link: a link moving gripper j costs
            w_j + p·[not holdable(holder)]; a link moving both costs Σw + p·(the fewer
            non-holdable holders of the two orders: first hold with gripper 0, then with the
            moved gripper 1, or the reverse).
        release_penalty: p above. With p·2m < min(w) the search stays a minimum-move search
            that, among the minimum-move sequences, prefers direct regrasps.
        leave_cost: Optional, with ``holdable``: leave_cost[c, k] is added when gripper k
            moves away from its state in c (e.g. its straight retreat is blocked). Shape (N, 2).
        enter_cost: Likewise when gripper k moves into its state in c (its approach). Shape (N, 2).
        hold_cost: Optional, instead of ``holdable``/``release_penalty``: the cost of each
            release held by gripper k of configuration c, graded (e.g. 0 where it holds
            alone at x, less where an intermediate pose is likely to be found). Shape (N, 2).
        both_cost: Two grippers only: added to every link that moves both grippers at once
            (one regrasp that releases twice), on top of their weights and release costs.

    Returns:
        The path, or None when some force has no stable node.
    """
    N, m = stable.shape
    K = keys.shape[1]
    w = np.asarray(weights, dtype=float)
    if allowed is not None:
        stable = stable & allowed[:, None]
    n_keys = [int(keys[:, k].max()) + 1 if N else 0 for k in range(K)]
    if hold_cost is not None:
        if K != 2 or np.shape(hold_cost) != (N, 2):
            raise ValueError("hold_cost needs two grippers: shape (N, 2)")
        nh = np.asarray(hold_cost, dtype=float)
        holdable = nh == 0.0
    elif holdable is not None:
        if K != 2 or holdable.shape != (N, 2):
            raise ValueError("holdable needs two grippers: shape (N, 2)")
        # nh[c, k]: penalty of holding with gripper k of configuration c
        nh = release_penalty * (~np.asarray(holdable, dtype=bool)).astype(float)
    else:
        if leave_cost is not None or enter_cost is not None:
            raise ValueError("leave_cost / enter_cost need holdable")
        nh = np.zeros((N, K))
    if both_cost < 0 or (both_cost and K != 2):
        raise ValueError(f"both_cost needs two grippers and a cost >= 0, got {both_cost!r}")
    lc = np.zeros((N, K)) if leave_cost is None else np.asarray(leave_cost, dtype=float)
    ec = np.zeros((N, K)) if enter_cost is None else np.asarray(enter_cost, dtype=float)
    D = np.where(stable[:, 0], 0.0, INF)
    back = np.full((m, N), -1, dtype=int)
    lc_sum, ec_sum, w_sum = lc.sum(axis=1), ec.sum(axis=1), w.sum()
    # moving every gripper: their weights, plus the two-gripper link's own cost (a node that
    # shares a key with the target is reached more cheaply by keeping that gripper, below)
    w_all = w_sum + float(both_cost)
    for i in range(1, m):
        # only the reached nodes of column i-1 (src) and the stable ones of column i (tgt)
        # take part: the rest are infinitely far (same minima and tie-breaks as over all N)
        src = np.flatnonzero(np.isfinite(D))
        if not src.size:
            return None
        tgt = np.flatnonzero(stable[:, i])
        Ds = D[src]
        cand = D[tgt]  # stay: same node, weight 0
        arg = np.where(np.isfinite(cand), tgt, -1)
        # move everything: the best node overall
        if holdable is None:
            g = int(src[np.argmin(Ds)])
            c_all = np.full(len(tgt), D[g] + w_all)
            g_all = np.full(len(tgt), g)
        else:
            # order 1: gripper 0 of a holds, then gripper 1 of b; order 2: the reverse
            out_a, in_b = Ds + lc_sum[src], ec_sum[tgt]
            g1 = int(np.argmin(out_a + nh[src, 0]))
            g2 = int(np.argmin(out_a + nh[src, 1]))
            c1 = out_a[g1] + nh[src[g1], 0] + nh[tgt, 1] + in_b + w_all
            c2 = out_a[g2] + nh[src[g2], 1] + nh[tgt, 0] + in_b + w_all
            c_all = np.minimum(c1, c2)
            g_all = np.where(c1 <= c2, src[g1], src[g2])
        better = c_all < cand
        cand = np.where(better, c_all, cand)
        arg = np.where(better, g_all, arg)
        for k in range(K):
            # gripper k keeps its state; with two grippers the other (j) leaves and enters
            j = 1 - k if K == 2 else k
            mv_out = lc[src, j] if K == 2 else 0.0
            mv_in = ec[tgt, j] if K == 2 else 0.0
            best, barg = _group_min(keys[src, k], Ds + mv_out, n_keys[k])
            kt = keys[tgt, k]
            c_k = best[kt] + (w_sum - w[k]) + nh[tgt, k] + mv_in
            better = c_k < cand
            cand = np.where(better, c_k, cand)
            ba = barg[kt]
            arg = np.where(better, np.where(ba >= 0, src[ba], -1), arg)
        D = np.full(N, INF)
        D[tgt] = cand
        back[i, tgt] = arg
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
