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


def facet_normals(G: np.ndarray) -> np.ndarray:
    """Normals of the hyperplanes spanned by each 5-subset of 12 generators in R^6.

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


def pair_facets(geoms: list[PairGeometry]) -> list[Facets]:
    """The zonotope facets of several grasp pairs at once."""
    if not geoms:
        return []
    G = np.array([g.G for g in geoms])
    N = facet_normals(G)
    norm = np.linalg.norm(N, axis=2)
    scale = np.maximum(norm.max(axis=1, keepdims=True), 1e-300)
    good = norm > 1e-12 * scale
    N = np.where(good[:, :, None], N / np.where(good, norm, 1.0)[:, :, None], 0.0)
    center = np.einsum("bfj,bj->bf", N, np.array([g.Wc for g in geoms]))
    half = np.abs(np.einsum("bfj,bjk->bfk", N, G)).sum(axis=2)
    half = np.where(good, half, np.inf)  # no facet: no constraint
    return [Facets(N[i], center[i], half[i]) for i in range(len(geoms))]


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
