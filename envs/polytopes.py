"""Force-independent stable sets of slot pairs, restricted to the tasks' wrench families.

Eq. 1 for one configuration is feasible exactly for the wrenches w in a convex
polytope P = {w : W f = -w for some f in the box with |Jᵀ f| <= τ_max}: a
projection of the 12-D feasible set of gripper wrenches, independent of the
force. Its full 6-D description is large, but every task force of the
generators lies in a 3-D affine *wrench family* w = w0 + B u:

* a force normal to the board (drilling) at any point: w - w_g in span(e_Fz, e_Mx, e_My);
* a force in the board plane (cutting) applied on the plane z = h: w - w_g in
  span((1,0,0,0,h,0), (0,1,0,-h,0,0), e_Mz);

with w_g the weight. P restricted to a family is a 3-D polytope Q; this module
computes it once per (configuration, family) by support-function LPs and 3-D
hulls (:func:`family_polytope`): the hull of LP support points is an *inner*
polytope (every point is a convex combination of feasible wrenches: feasible)
and the LP support values along the hull's facet normals give an *outer* one;
refinement stops when they are within ``1e-6`` of Q's size along every facet.

A wrench strictly inside the inner polytope is stable, one strictly outside an
outer facet is unstable (both with a margin far above the LP tolerances); the
thin band between them, wrenches outside every family and configurations whose
polytope could not be built go to the exact check. So the verdicts are those
of the exact check, at a few small matrix products per force.

The polytopes depend only on (pose, slot pair, board weight, family) and are
cached per process and on disk (``$FORCEPLAN_CACHE/envmask``, default
``~/.cache/forceplan/envmask``; ``FORCEPLAN_NO_DISK_CACHE=1`` disables it),
content-addressed by the configurations' matrices; an entry that is damaged, of another
version or fails :func:`check_polytopes` is deleted with a warning and rebuilt.

:class:`PolytopeCheck` offers the polytopes as a bound through the common interface
:class:`forceplan.planner.stability.base.ConservativeCheck`.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import highspy
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from forceplan.planner.io import CacheEntryError, disk_cache_path, load_npz, save_npz
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.base import (
    Configuration,
    ConservativeCheck,
    Decisions,
    StabilityCheck,
    configuration_key,
)
from forceplan.planner.stability.lp import ConfigurationCheck, _new_highs

log = logging.getLogger(__name__)

CACHE_VERSION = 1
#: Refinement tolerance: outer and inner facets at most this far apart, relative to Q's size.
REFINE = 1e-6
#: Classification margin, relative to Q's size (LP tolerances are ~1e-7 absolute).
MARGIN = 1e-6
#: LPs per (configuration, family) before giving up (the exact check then decides).
MAX_LPS = 600
_INF = 1e30


@dataclass(frozen=True)
class WrenchFamily:
    """An affine set of wrenches w = offset + basis @ u.

    Attributes:
        offset: w0, e.g. the weight. Shape (6,) [N, N·m].
        basis: Orthonormal columns. Shape (6, d).
    """

    offset: np.ndarray
    basis: np.ndarray

    def coords(self, wrenches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Family coordinates of wrenches and whether each lies in the family.

        Args:
            wrenches: Shape (m, 6) [N, N·m].

        Returns:
            u: Shape (m, d). member: Shape (m,) bool (residual below 1e-9 of the wrench size).
        """
        d = np.atleast_2d(wrenches) - self.offset
        u = d @ self.basis
        r = np.linalg.norm(d - u @ self.basis.T, axis=1)
        member = r <= 1e-9 * (1.0 + np.linalg.norm(wrenches, axis=1))
        return u, member

    def key(self) -> bytes:
        return np.round(np.concatenate([self.offset, self.basis.ravel()]), 12).tobytes()


def board_families(gravity: np.ndarray, height: float) -> tuple[WrenchFamily, WrenchFamily]:
    """The drilling and cutting families of a board (see the module docstring).

    Args:
        gravity: The weight as an object-frame wrench. Shape (6,) [N, N·m].
        height: z of the face the cutting forces act on (object frame) [m].
    """
    e = np.eye(6)
    drill = e[:, [2, 3, 4]]
    cut = np.stack([e[0] + height * e[4], e[1] - height * e[3], e[5]], axis=1)
    cut = cut / np.linalg.norm(cut, axis=0)
    g = np.asarray(gravity, dtype=float)
    return WrenchFamily(g.copy(), drill), WrenchFamily(g.copy(), cut)


@dataclass(frozen=True)
class FamilyPolytopes:
    """Inner and outer polytopes of C configurations' stable sets in one family.

    Row k of configuration c: inner facet ``normals[c, k] · u <= inner[c, k]`` and the
    valid outer cut ``normals[c, k] · u <= outer[c, k]``; padding rows have zero normals
    and infinite offsets.

    Attributes:
        normals: Unit facet normals. Shape (C, F, d).
        inner: Inner-hull offsets. Shape (C, F).
        outer: LP support values (outer offsets). Shape (C, F).
        margin: Classification margin per configuration (MARGIN times Q's size). Shape (C,).
        known: Configurations whose polytopes were built. Shape (C,) bool.
    """

    normals: np.ndarray
    inner: np.ndarray
    outer: np.ndarray
    margin: np.ndarray
    known: np.ndarray

    def classify(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Certain verdicts of every configuration for family coordinates u.

        Args:
            u: Shape (m, d).

        Returns:
            stable, unstable: Shape (C, m) bool each; neither where undecided.
        """
        s = self.normals @ u.T  # (C, F, m)
        mg = self.margin[:, None, None]
        stable = np.all(s <= self.inner[:, :, None] - mg, axis=1)
        unstable = np.any(s > self.outer[:, :, None] + mg, axis=1)
        stable &= self.known[:, None]
        unstable &= self.known[:, None]
        return stable, unstable


def _lp(
    W: np.ndarray, A: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray, fam: WrenchFamily
) -> highspy.Highs:
    """HiGHS model over [f (12); u (d)]: W f + B u = -w0, |A f| <= t, lo <= f <= hi."""
    B = fam.basis
    d = B.shape[1]
    n = W.shape[1] + d
    M = np.zeros((6 + A.shape[0], n))
    M[:6, : W.shape[1]] = W
    M[:6, W.shape[1] :] = B
    M[6:, : W.shape[1]] = A
    lp = highspy.HighsLp()
    lp.num_col_ = n
    lp.num_row_ = M.shape[0]
    lp.col_cost_ = np.zeros(n)
    lp.col_lower_ = np.concatenate([lo, np.full(d, -_INF)])
    lp.col_upper_ = np.concatenate([hi, np.full(d, _INF)])
    lp.row_lower_ = np.concatenate([-fam.offset, -t])
    lp.row_upper_ = np.concatenate([-fam.offset, t])
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    cols = [np.flatnonzero(M[:, j]) for j in range(n)]
    lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum([len(c) for c in cols])]).astype(np.int32)
    lp.a_matrix_.index_ = np.concatenate(cols).astype(np.int32)
    lp.a_matrix_.value_ = np.concatenate([M[c, j] for j, c in enumerate(cols)])
    h = _new_highs()
    h.passModel(lp)
    return h


def family_polytope(
    W: np.ndarray,
    A: np.ndarray,
    t: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    fam: WrenchFamily,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """Inner and outer polytopes of one configuration's stable set within a family.

    Args:
        W: Grasp matrix. Shape (6, 12).
        A: Block-diagonal Jᵀ of both arms. Shape (14, 12).
        t: Joint effort limits. Shape (14,) [N·m].
        lo, hi: Gripper wrench box bounds. Shape (12,) each.
        fam: The wrench family (d = 3).

    Returns:
        (normals (F, d), inner (F,), outer (F,), size) or None when an LP ends
        otherwise than optimal, the set is flat, or the LP budget runs out.
    """
    h = _lp(W, A, t, lo, hi, fam)
    d = fam.basis.shape[1]
    ucols = np.arange(W.shape[1], W.shape[1] + d, dtype=np.int32)
    n_lp = 0

    def support(v: np.ndarray) -> tuple[np.ndarray, float] | None:
        nonlocal n_lp
        n_lp += 1
        h.changeColsCost(d, ucols, -v)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return None
        x = np.asarray(h.getSolution().col_value)
        f = x[: W.shape[1]]
        u = -(W @ f + fam.offset) @ fam.basis  # the wrench f balances, in family coordinates
        return u, float(v @ u)

    eye = np.eye(d)
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * d)).reshape(d, -1).T
    start = np.concatenate([eye, -eye, corners / np.sqrt(d)])
    pts = []
    for v in start:
        r = support(v)
        if r is None:
            return None
        pts.append(r[0])
    size = float(np.ptp(np.array(pts), axis=0).max())
    if not size > 0:
        return None
    verified: dict[bytes, tuple[np.ndarray, float, float]] = {}
    while True:
        P = np.array(pts)
        try:
            hull = ConvexHull(P)
        except QhullError:
            return None
        rows: dict[bytes, tuple[np.ndarray, float, float]] = {}
        new = False
        for eq in hull.equations:
            nrm, b = eq[:d], -float(eq[d])
            k = np.round(eq, 9).tobytes()
            got = verified.get(k)
            if got is None:
                if n_lp >= MAX_LPS:
                    return None
                r = support(nrm)
                if r is None:
                    return None
                u, s = r
                if s > b + REFINE * size:
                    pts.append(u)
                    new = True
                    continue
                got = (nrm, b, s)
                verified[k] = got
            rows[k] = got
        if not new:
            break
    rows_ = list(rows.values())
    normals = np.array([r[0] for r in rows_])
    inner = np.array([r[1] for r in rows_])
    outer = np.maximum(np.array([r[2] for r in rows_]), inner)
    return normals, inner, outer, size


def _cache_path(key: bytes) -> Path | None:
    return disk_cache_path("envmask", key)


#: The arrays of an envmask cache entry (C configurations, F facet rows, family dimension d).
_SCHEMA = {
    "normals": ("f", ("C", "F", "d")),
    "inner": ("f", ("C", "F")),
    "outer": ("f", ("C", "F")),
    "margin": ("f", ("C",)),
    "known": ("b", ("C",)),
}


def check_polytopes(z: dict[str, np.ndarray]) -> None:
    """Raise :class:`forceplan.planner.io.CacheEntryError` unless the arrays are stacked polytopes as
    :func:`build_polytopes` writes them: per configuration, facet rows with unit normals and
    finite offsets (outer >= inner) first, then padding rows (zero normals, infinite
    offsets); a built configuration has at least d + 1 facets and a positive finite margin,
    one not built only padding rows and margin 0.

    Args:
        z: ``normals`` (C, F, d), ``inner`` and ``outer`` (C, F), ``margin`` (C,), ``known``
            (C,) bool (shapes checked already).
    """
    normals, inner, outer, margin, known = (
        z[k] for k in ("normals", "inner", "outer", "margin", "known")
    )
    C, F, d = normals.shape
    if F < 1:
        raise CacheEntryError("no facet rows")
    if not np.isfinite(normals).all() or not np.isfinite(margin).all():
        raise CacheEntryError("normals or margins not finite")
    norm = np.linalg.norm(normals, axis=2)  # (C, F)
    real = np.abs(norm - 1.0) <= 1e-6
    pad = norm == 0.0
    if not (real | pad).all():
        raise CacheEntryError("facet normals neither unit nor zero")
    if (real[:, 1:] & ~real[:, :-1]).any():
        raise CacheEntryError("padding rows before facet rows")
    if not (np.isfinite(inner[real]).all() and np.isfinite(outer[real]).all()):
        raise CacheEntryError("facet offsets not finite")
    if (outer[real] < inner[real]).any():
        raise CacheEntryError("outer offsets below inner ones")
    if not (np.isposinf(inner[pad]).all() and np.isposinf(outer[pad]).all()):
        raise CacheEntryError("padding offsets not infinite")
    nreal = real.sum(axis=1)
    if (known & ((nreal < d + 1) | ~(margin > 0))).any():
        raise CacheEntryError("a built configuration without a polytope")
    if (~known & ((nreal > 0) | (margin != 0))).any():
        raise CacheEntryError("a configuration not built with facets")


def build_polytopes(
    W: np.ndarray,
    A: np.ndarray,
    t: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    fam: WrenchFamily,
) -> FamilyPolytopes:
    """:func:`family_polytope` of C configurations, stacked and padded (disk cached).

    Args:
        W: Grasp matrices. Shape (C, 6, 12).
        A: Block-diagonal Jᵀ. Shape (C, 14, 12).
        t: Effort limits. Shape (C, 14) [N·m].
        lo, hi: Box bounds. Shape (12,) each.
        fam: The family.
    """
    h = hashlib.sha256(repr(("envmask", CACHE_VERSION, REFINE, MAX_LPS)).encode())
    for a in (W, A, t, lo, hi):
        h.update(np.round(np.asarray(a, dtype=float), 12).tobytes())
    h.update(fam.key())
    path = _cache_path(h.digest())
    C, d = len(W), fam.basis.shape[1]
    z = load_npz(
        path,
        version=CACHE_VERSION,
        schema=_SCHEMA,
        dims={"C": C, "d": d},
        check=check_polytopes,
    )
    if z is not None:
        return FamilyPolytopes(z["normals"], z["inner"], z["outer"], z["margin"], z["known"])
    res = [family_polytope(W[c], A[c], t[c], lo, hi, fam) for c in range(C)]
    F = max([len(r[0]) for r in res if r is not None], default=1)
    normals = np.zeros((C, F, d))
    inner = np.full((C, F), np.inf)
    outer = np.full((C, F), np.inf)
    margin = np.zeros(C)
    known = np.zeros(C, dtype=bool)
    for c, r in enumerate(res):
        if r is None:
            continue
        n = len(r[0])
        normals[c, :n], inner[c, :n], outer[c, :n] = r[0], r[1], r[2]
        margin[c] = MARGIN * r[3]
        known[c] = True
    out = FamilyPolytopes(normals, inner, outer, margin, known)
    log.info("family polytopes: %d configurations, %d built, up to %d facets", C, known.sum(), F)
    if path is not None:
        arrays = dict(normals=normals, inner=inner, outer=outer, margin=margin, known=known)
        # a read-only home is not an error
        if not save_npz(path, arrays, version=CACHE_VERSION):
            log.debug("envmask cache not written: %s", path)
    return out


def stack_polytopes(parts: Sequence[FamilyPolytopes]) -> FamilyPolytopes:
    """Configurations' polytopes (of one family) stacked, padded to the most facet rows.

    Args:
        parts: Polytopes of C_k configurations each, of the same family dimension d.

    Returns:
        The polytopes of the sum of C_k configurations, in order.
    """
    F = max(p.normals.shape[1] for p in parts)
    d = parts[0].normals.shape[2]
    C = sum(len(p.known) for p in parts)
    normals = np.zeros((C, F, d))
    inner = np.full((C, F), np.inf)
    outer = np.full((C, F), np.inf)
    c = 0
    for p in parts:
        n, f = p.normals.shape[:2]
        normals[c : c + n, :f], inner[c : c + n, :f], outer[c : c + n, :f] = (
            p.normals,
            p.inner,
            p.outer,
        )
        c += n
    margin = np.concatenate([p.margin for p in parts])
    known = np.concatenate([p.known for p in parts])
    return FamilyPolytopes(normals, inner, outer, margin, known)


class PolytopeCheck(ConservativeCheck):
    """The family polytopes of bimanual configurations as a bound, an exact check for the rest.

    A wrench in one of ``families`` (the first that holds it) is stable strictly inside a
    configuration's inner polytope and unstable strictly outside an outer facet, as
    :meth:`FamilyPolytopes.classify` says; wrenches in no family, the band between the
    polytopes and configurations whose polytope could not be built are undecided. The
    polytopes are built (:func:`build_polytopes`, disk cached) per configuration and
    family at first use and kept.

    Args:
        box: Grasp wrench box.
        families: The wrench families, e.g. :func:`board_families`.
        exact: The exact check of the undecided cases (default HiGHS).
    """

    grip_counts = frozenset({2})

    def __init__(
        self,
        box: WrenchBox,
        families: Sequence[WrenchFamily],
        exact: StabilityCheck | None = None,
    ) -> None:
        super().__init__(box, exact)
        self.families = tuple(families)
        self._poly: dict[tuple[bytes, bytes], FamilyPolytopes] = {}

    def polytopes(self, configs: Sequence[Configuration], fam: WrenchFamily) -> FamilyPolytopes:
        """The polytopes of ``configs`` in family ``fam`` (built where missing)."""
        fk = fam.key()
        keys = [(configuration_key(c), fk) for c in configs]
        missing = [i for i, k in enumerate(keys) if k not in self._poly]
        if missing:
            mats = [ConfigurationCheck(list(configs[i]), self.box, lp_only=True) for i in missing]
            p = build_polytopes(
                np.array([m.W for m in mats]),
                np.array([m.A for m in mats]),
                np.array([m.t for m in mats]),
                mats[0].lo,
                mats[0].hi,
                fam,
            )
            for r, i in enumerate(missing):
                self._poly[keys[i]] = FamilyPolytopes(
                    p.normals[r : r + 1],
                    p.inner[r : r + 1],
                    p.outer[r : r + 1],
                    p.margin[r : r + 1],
                    p.known[r : r + 1],
                )
        return stack_polytopes([self._poly[k] for k in keys])

    def decide(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> Decisions:
        cs, w = self._prepare(configs, wrenches)
        stable = np.zeros((len(cs), len(w)), dtype=bool)
        unstable = np.zeros_like(stable)
        if not cs:
            return Decisions(stable, unstable)
        member_any = np.zeros(len(w), dtype=bool)
        for fam in self.families:
            u, member = fam.coords(w)
            cols = np.flatnonzero(member & ~member_any)
            member_any |= member
            if cols.size:
                st, un = self.polytopes(cs, fam).classify(u[cols])
                stable[:, cols], unstable[:, cols] = st, un
        return Decisions(stable, unstable)


__all__ = [
    "FamilyPolytopes",
    "PolytopeCheck",
    "WrenchFamily",
    "board_families",
    "build_polytopes",
    "family_polytope",
    "stack_polytopes",
]
