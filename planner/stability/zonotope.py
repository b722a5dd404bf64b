"""Grasp-only factorisation of Eq. 1 for a bimanual grasp pair.

The wrenches two boxes can balance, ignoring joint torques, form the zonotope
W(box) (a linear image of a 12-D box). Its facets are spanned by 5 of the 12
generators; the unit normal of each rank-5 subset gives one facet pair, so the
792 subsets give the exact H-representation. A wrench outside it is unstable
whatever the arms can do: an exact, cheap rejection.

:class:`ZonotopeCheck` offers these bounds through the common interface
:class:`forceplan.planner.stability.base.ConservativeCheck`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from math import comb

import numpy as np
import pinocchio as pin

from forceplan.planner.model.wrench import WrenchBox, grasp_matrix
from forceplan.planner.stability.base import (
    Configuration,
    ConservativeCheck,
    Decisions,
    StabilityCheck,
    grasp_key,
)
from forceplan.planner.stability.lp import TOL

_SUBSETS5 = np.array(list(itertools.combinations(range(12), 5)), dtype=int)  # (792, 5)


@dataclass(frozen=True)
class PairGeometry:
    """What Eq. 1 needs of a bimanual grasp pair, independent of the arms' postures.

    Attributes:
        W: Grasp matrix. Shape (6, 12).
        f0: Least-norm candidate offset. Shape (12,).
        K: Least-norm candidate map, f = f0 + K w. Shape (12, 6).
        line_dir: Unit moment-about-the-grasp-line functional. Shape (6,).
        line_limit: Its bound [N·m].
        G: Zonotope generators (W scaled by the box half-widths). Shape (6, 12).
        Wc: Zonotope centre (W times the box centre). Shape (6,).
    """

    W: np.ndarray
    f0: np.ndarray
    K: np.ndarray
    line_dir: np.ndarray
    line_limit: float
    G: np.ndarray
    Wc: np.ndarray


@dataclass(frozen=True)
class Facets:
    """The H-representation of the zonotope W(box): |n·(y - Wc)| <= h for each normal n.

    Attributes:
        normals: Unit facet normals, one per 5-subset of generators. Shape (792, 6).
        center: normals @ Wc. Shape (792,).
        halfwidth: Zonotope half-width along each normal. Shape (792,).
    """

    normals: np.ndarray
    center: np.ndarray
    halfwidth: np.ndarray


def pair_geometry(gl: pin.SE3, gr: pin.SE3, box: WrenchBox) -> PairGeometry:
    """Factorise Eq. 1's grasp-only part for grasps (left, right), object_T_gripper."""
    W = grasp_matrix([gl, gr])
    lo = np.tile(box.lower, 2)
    hi = np.tile(box.upper, 2)
    c = (lo + hi) / 2
    half = (hi - lo) / 2
    d2 = half**2
    P = (d2[:, None] * W.T) @ np.linalg.inv(W @ (d2[:, None] * W.T))
    f0 = c - P @ (W @ c)
    # moment of w about the line through both grasp points: only gripper moments act on it
    u = gr.translation - gl.translation
    u = u / np.linalg.norm(u)
    p = gl.translation
    line = np.concatenate([np.cross(p, u), u])  # u·(M - p×F) = line·[F; M]
    lim = 0.0
    for T in (gl, gr):
        lim += float(np.abs(T.rotation.T @ u) @ np.asarray(box.limits[3:]))
    return PairGeometry(W, f0, -P, line, lim, W * half[None, :], W @ c)


def pair_geometries(gl: np.ndarray, gr: np.ndarray, box: WrenchBox) -> list[PairGeometry]:
    """:func:`pair_geometry` of many grasp pairs at once.

    Args:
        gl: object_T_gripper of each left grasp, homogeneous. Shape (B, 4, 4).
        gr: The same of each right grasp. Shape (B, 4, 4).
    """
    gl, gr = np.asarray(gl, dtype=float), np.asarray(gr, dtype=float)
    B = gl.shape[0]
    if B == 0:
        return []

    def adjoint(T: np.ndarray) -> np.ndarray:
        R, p = T[:, :3, :3], T[:, :3, 3]
        S = np.zeros((len(T), 3, 3))
        S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
        S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = p[:, 2], -p[:, 1], p[:, 0]
        A = np.zeros((len(T), 6, 6))
        A[:, :3, :3] = R
        A[:, 3:, 3:] = R
        A[:, 3:, :3] = S @ R
        return A

    W = np.concatenate([adjoint(gl), adjoint(gr)], axis=2)  # (B, 6, 12)
    lo, hi = np.tile(box.lower, 2), np.tile(box.upper, 2)
    c = (lo + hi) / 2
    half = (hi - lo) / 2
    d2 = half**2
    DWt = d2[None, :, None] * W.transpose(0, 2, 1)  # (B, 12, 6)
    P = DWt @ np.linalg.inv(W @ DWt)  # (B, 12, 6)
    Wc = W @ c  # (B, 6)
    f0 = c[None] - np.einsum("bij,bj->bi", P, Wc)
    u = gr[:, :3, 3] - gl[:, :3, 3]
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    line = np.concatenate([np.cross(gl[:, :3, 3], u), u], axis=1)
    rot = np.asarray(box.limits[3:], dtype=float)
    lim = np.abs(np.einsum("bji,bj->bi", gl[:, :3, :3], u)) @ rot
    lim = lim + np.abs(np.einsum("bji,bj->bi", gr[:, :3, :3], u)) @ rot
    G = W * half[None, None, :]
    return [PairGeometry(W[i], f0[i], -P[i], line[i], float(lim[i]), G[i], Wc[i]) for i in range(B)]


def _wedge_tables() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Index tables to build (k+1)-vectors from k-vectors and a vector in R^6."""
    tabs = []
    for k in range(1, 5):
        src = {S: i for i, S in enumerate(itertools.combinations(range(6), k))}
        outs = list(itertools.combinations(range(6), k + 1))
        idx = np.zeros((len(outs), k + 1), dtype=int)
        s = np.zeros((len(outs), k + 1), dtype=int)
        sg = np.zeros((len(outs), k + 1))
        for o, S in enumerate(outs):
            for t, e in enumerate(S):
                idx[o, t] = src[tuple(x for x in S if x != e)]
                s[o, t] = e
                sg[o, t] = (-1) ** (k - t)
        tabs.append((idx, s, sg))
    return tabs


_WEDGE = _wedge_tables()
_COMP = np.array(
    [next(c for c in range(6) if c not in S) for S in itertools.combinations(range(6), 5)]
)


def facet_normals_wedge(G: np.ndarray) -> np.ndarray:
    """Normals of the hyperplanes spanned by each 5-subset of 12 generators in R^6 (reference).

    The generalised cross product g1 ∧ … ∧ g5 (Hodge dual), built by successive
    wedge products with index tables, vectorised over pairs and subsets. For a
    rank-deficient subset it is zero (then that subset has no facet).

    Args:
        G: Generators. Shape (B, 6, 12).

    Returns:
        Unnormalised normals. Shape (B, 792, 6).
    """
    V = G[:, :, _SUBSETS5].transpose(0, 2, 3, 1)  # (B, 792, 5, 6)
    W = V[:, :, 0, :]
    for k, (idx, s, sg) in enumerate(_WEDGE):
        W = (W[:, :, idx] * V[:, :, k + 1, :][:, :, s] * sg).sum(-1)
    n = np.empty_like(W)
    n[:, :, _COMP] = W * ((-1.0) ** _COMP)
    return n


def _combos(n: int, r: int) -> dict[tuple[int, ...], int]:
    return {c: i for i, c in enumerate(itertools.combinations(range(n), r))}


def _minor_tables() -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Per size r = 1..5, index tables of the Laplace expansion of every r x r minor of a
    6 x 6 matrix along its first row: (first row, the other rows' index, column of each
    term, the other columns' index), shapes (nR,), (nR,), (nC, r), (nC, r)."""
    tabs = []
    for r in range(1, 6):
        prev = _combos(6, r - 1)
        rows = list(itertools.combinations(range(6), r))
        r0 = np.array([R[0] for R in rows])
        rest = np.array([prev[R[1:]] for R in rows])
        ct = np.array([[C[t] for t in range(r)] for C in rows])
        cm = np.array([[prev[C[:t] + C[t + 1 :]] for t in range(r)] for C in rows])
        tabs.append((r0, rest, ct, cm))
    return tabs


def _facet_gather() -> tuple[np.ndarray, np.ndarray]:
    """Where each component of each 5-subset's normal sits among the stacked minors of
    Q (see :func:`facet_normals`) and its sign; shapes (792, 6), the last slot is zero."""
    offsets = np.cumsum([0] + [comb(6, r) ** 2 for r in range(6)])
    idx = np.full((len(_SUBSETS5), 6), offsets[-1], dtype=int)
    sign = np.zeros((len(_SUBSETS5), 6))
    for s, S in enumerate(_SUBSETS5.tolist()):
        left = [e for e in S if e < 6]
        right = tuple(e - 6 for e in S if e >= 6)
        r = len(right)
        rc = [j for j in range(6) if j not in left]
        cols = _combos(6, r)[right]
        for pos, j in enumerate(rc):
            rows = _combos(6, r)[tuple(x for x in rc if x != j)]
            idx[s, j] = offsets[r] + rows * comb(6, r) + cols
            sign[s, j] = (-1.0) ** pos
    return idx, sign


_MINORS = _minor_tables()
_GATHER = _facet_gather()


def facet_normals(G: np.ndarray) -> np.ndarray:
    """Normals of the hyperplanes spanned by each 5-subset of 12 generators in R^6.

    With M the first six generators (invertible for a grasp pair: one gripper's wrench
    map), M⁻¹G = [I, Q]: the span of the unit vectors e_i (i in S_l) and columns q_c
    (c in S_r) has the normal n' with n'_i = 0 on S_l and, on the other rows R, the
    signed maximal minors of Q[R, S_r] (the generalised cross product); n = M⁻ᵀn'. All
    minors of Q come from one Laplace recursion, so a pair costs a few thousand
    products instead of the wedge products of each subset
    (:func:`facet_normals_wedge`, used where M is ill-conditioned). A rank-deficient
    subset gets a zero (or round-off) normal; any normal still bounds the zonotope.

    Args:
        G: Generators. Shape (B, 6, 12).

    Returns:
        Unnormalised normals. Shape (B, 792, 6).
    """
    G = np.asarray(G, dtype=float)
    B = G.shape[0]
    M = G[:, :, :6]
    cond = np.linalg.cond(M) if B else np.zeros(0)
    bad = ~(cond < 1e8)
    out = np.empty((B, len(_SUBSETS5), 6))
    if bad.any():
        out[bad] = facet_normals_wedge(G[bad])
    good = np.flatnonzero(~bad)
    if good.size:
        Minv = np.linalg.inv(M[good])
        Q = Minv @ G[good][:, :, 6:]
        minors = [np.ones((good.size, 1, 1))]
        for r0, rest, ct, cm in _MINORS:
            prev = minors[-1][:, rest]  # (b, nR, nC_prev)
            acc = np.zeros((good.size, len(r0), len(ct)))
            for t in range(ct.shape[1]):
                term = Q[:, r0][:, :, ct[:, t]] * prev[:, :, cm[:, t]]
                acc += term if t % 2 == 0 else -term
            minors.append(acc)
        flat = np.concatenate(
            [m.reshape(good.size, -1) for m in minors] + [np.zeros((good.size, 1))], axis=1
        )
        n1 = flat[:, _GATHER[0]] * _GATHER[1]  # (b, 792, 6)
        out[good] = n1 @ Minv
    return out


def pair_facets(geoms: list[PairGeometry], chunk: int = 256) -> list[Facets]:
    """The zonotope facets of several grasp pairs at once (in chunks of ``chunk`` pairs)."""
    out: list[Facets] = []
    for s in range(0, len(geoms), chunk):
        part = geoms[s : s + chunk]
        G = np.array([g.G for g in part])
        N = facet_normals(G)
        norm = np.sqrt(np.einsum("bfj,bfj->bf", N, N))
        scale = np.maximum(norm.max(axis=1, keepdims=True), 1e-300)
        good = norm > 1e-12 * scale
        N = np.where(good[:, :, None], N / np.where(good, norm, 1.0)[:, :, None], 0.0)
        center = (N @ np.array([g.Wc for g in part])[:, :, None])[:, :, 0]
        half = np.abs(N @ G).sum(axis=2)
        half = np.where(good, half, np.inf)  # no facet: no constraint
        out.extend(Facets(N[i], center[i], half[i]) for i in range(len(part)))
    return out


class ZonotopeCheck(ConservativeCheck):
    """The grasp-only bounds of a bimanual configuration, with an exact check for the rest.

    Unstable where -w lies outside the zonotope W(box) or the moment about the grasp
    line exceeds what the grippers' moments can bear (both ignore the arms: outer
    bounds); stable where the box-weighted least-norm candidate f = f0 + K w satisfies
    the boxes and the joint torque limits (a feasibility certificate). The tolerances
    are those of :class:`forceplan.planner.stability.lp.ConfigurationCheck`.

    Args:
        box: Grasp wrench box.
        exact: The exact check of the undecided cases (default HiGHS).
    """

    grip_counts = frozenset({2})

    def __init__(self, box: WrenchBox, exact: StabilityCheck | None = None) -> None:
        super().__init__(box, exact)
        self._pairs: dict[bytes, tuple[PairGeometry, Facets]] = {}

    def geometry(self, config: Configuration) -> tuple[PairGeometry, Facets]:
        """The (cached) geometry and facets of a configuration's grasp pair."""
        k = grasp_key(config)
        got = self._pairs.get(k)
        if got is None:
            g = pair_geometry(config[0].grasp, config[1].grasp, self.box)
            got = self._pairs[k] = (g, pair_facets([g])[0])
        return got

    def decide(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> Decisions:
        cs, w = self._prepare(configs, wrenches)
        stable = np.zeros((len(cs), len(w)), dtype=bool)
        unstable = np.zeros_like(stable)
        lo, hi = np.tile(self.box.lower, 2), np.tile(self.box.upper, 2)
        scale = np.maximum(np.abs(lo), np.abs(hi))
        for i, c in enumerate(cs):
            g, fc = self.geometry(c)
            d = np.abs(-w @ fc.normals.T - fc.center)
            outside = np.any(d > fc.halfwidth * (1 + 1e-7) + 1e-7, axis=1)
            outside |= np.abs(w @ g.line_dir) > g.line_limit * (1 + 1e-7) + 1e-7
            f = g.f0 + w @ g.K.T  # (m, 12)
            tau = np.concatenate([f[:, :6] @ c[0].jacobian, f[:, 6:] @ c[1].jacobian], axis=1)
            t = np.concatenate([c[0].effort, c[1].effort])
            ok = np.all((f >= lo - TOL * scale) & (f <= hi + TOL * scale), axis=1)
            ok &= np.all(np.abs(tau) <= t * (1 + TOL) + TOL, axis=1)
            stable[i] = ok
            unstable[i] = outside & ~ok
        return Decisions(stable, unstable)
