"""Batched stability checks: many configurations against many wrenches.

This is the planner's real workload (layer 1 checks every sampled
configuration against every force of the task). The per-configuration algebra
of :class:`forceplan.planner.stability.lp.ConfigurationCheck` is stacked into arrays so the
exact acceptance (a feasible candidate) and the exact rejection (outside the
zonotope W(box)) run as a few large numpy contractions; only the undecided
(configuration, wrench) pairs reach a warm HiGHS LP.

What depends only on the grasp pair (W, its least-norm map, the zonotope's
facets) is cached per grasp pair in :class:`GraspPairCache` and reused across
tasks; what depends on the arm posture (Jᵀ, τ_max) is per configuration.

:class:`TableCheck` offers the table through the common interface
:class:`forceplan.planner.stability.base.StabilityCheck`.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.base import Configuration, StabilityCheck, grasp_key
from forceplan.planner.stability.lp import TOL, CheckCounters, ConfigurationCheck, Grip
from forceplan.planner.stability.zonotope import (
    Facets,
    PairGeometry,
    pair_facets,
    pair_geometries,
    pair_geometry,
)

log = logging.getLogger(__name__)


class GraspPairCache:
    """Per grasp pair factorisations, keyed by (left grasp index, right grasp index).

    The zonotope facets are computed only for the pairs that need them (a
    wrench neither rejected by the grasp-line test nor accepted by a candidate).
    """

    #: Wrench sets whose grasp-only rejections are kept (:meth:`rejections`).
    REJECTION_SETS = 4

    def __init__(self, box: WrenchBox, n_grasps: int | None = None) -> None:
        self.box = box
        self.n_grasps = n_grasps
        self._d: dict[tuple[int, int], PairGeometry] = {}
        self._f: dict[tuple[int, int], Facets] = {}
        self._rej: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self._fc: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def rejections(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The grasp-only rejections of the wrenches ``w`` (m, 6) known so far, per grasp
        pair code ``left * n_grasps + right``: (known (n², ) bool, rejected (n², m) bool),
        both to be updated in place by the caller. They depend on the grasp pair and the
        wrenches in the object frame only, so poses of one orientation share them. The
        last :data:`REJECTION_SETS` wrench sets are kept; None without ``n_grasps``."""
        if self.n_grasps is None:
            return None
        key = np.ascontiguousarray(w, dtype=float).tobytes()
        r = self._rej.pop(key, None)
        if r is None:
            n2 = self.n_grasps**2
            r = (np.zeros(n2, dtype=bool), np.zeros((n2, len(w)), dtype=bool))
        self._rej[key] = r  # most recent last
        while len(self._rej) > self.REJECTION_SETS:
            self._rej.pop(next(iter(self._rej)))
        return r

    def get(self, key: tuple[int, int], gl: pin.SE3, gr: pin.SE3) -> PairGeometry:
        g = self._d.get(key)
        if g is None:
            g = pair_geometry(gl, gr, self.box)
            self._d[key] = g
        return g

    def get_many(
        self, keys: list[tuple[int, int]], gl: np.ndarray, gr: np.ndarray
    ) -> list[PairGeometry]:
        """:meth:`get` of many pairs; ``gl``, ``gr`` are their object_T_gripper, homogeneous,
        shape (len(keys), 4, 4)."""
        missing = [i for i, k in enumerate(keys) if k not in self._d]
        if missing:
            new = pair_geometries(gl[missing], gr[missing], self.box)
            for i, g in zip(missing, new, strict=True):
                self._d[keys[i]] = g
        return [self._d[k] for k in keys]

    def facets(self, keys: list[tuple[int, int]]) -> list[Facets]:
        missing = [k for k in dict.fromkeys(keys) if k not in self._f]
        for k, f in zip(missing, pair_facets([self._d[k] for k in missing]), strict=True):
            self._f[k] = f
        return [self._f[k] for k in keys]

    def compact_facets(
        self, keys: list[tuple[int, int]]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The facets of grasp pairs without repeats, padded to one shape.

        Of the 792 5-subsets of a pair's 12 generators most span no hyperplane (no facet)
        or the same one as another subset: a pair's zonotope has 12-20 distinct facet
        normals where both grippers' frames are parallel. Each distinct normal (up to sign,
        rounded to 1e-9) is kept once, with its largest half-width (so the test never
        rejects what a repeat of it would accept); padding rows bound nothing.

        Returns:
            normals (k, F, 6), center (k, F), halfwidth (k, F) (padding: 0, 0, inf).
        """
        missing = [k for k in dict.fromkeys(keys) if k not in self._fc]
        for s0 in range(0, len(missing), 512):
            part = missing[s0 : s0 + 512]
            # the full facets (792 rows, 50 kB a pair) are not kept
            full = [self._f.get(k) for k in part]
            todo = [k for k, f in zip(part, full, strict=True) if f is None]
            new = iter(pair_facets([self._d[k] for k in todo]))
            full = [f if f is not None else next(new) for f in full]
            self._fc.update(zip(part, _dedupe_facets(full), strict=True))
        parts = [self._fc[k] for k in keys]
        F = max((len(p[0]) for p in parts), default=0)
        N = np.zeros((len(parts), F, 6))
        C = np.zeros((len(parts), F))
        H = np.full((len(parts), F), np.inf)
        for i, (n, c, h) in enumerate(parts):
            N[i, : len(n)], C[i, : len(n)], H[i, : len(n)] = n, c, h
        return N, C, H

    #: Format of the disk entries of :meth:`load_compact` / :meth:`save_compact`.
    FACETS_VERSION = 1
    #: Pairs of a disk entry recomputed and compared when it is read.
    FACETS_SPOT_CHECKS = 8

    def has_compact(self, keys: list[tuple[int, int]]) -> bool:
        """Whether the compact facets of every grasp pair of ``keys`` are in memory."""
        return all(k in self._fc for k in keys)

    def load_compact(self, path: Path | None, keys: list[tuple[int, int]]) -> bool:
        """Read the compact facets of the grasp pairs ``keys`` from the disk entry
        ``path`` (:meth:`save_compact`); False when missing or not usable (then it is
        deleted with a warning). An entry is used only for exactly these pairs, with unit
        normals and finite non-negative half-widths, and when the facets of
        :data:`FACETS_SPOT_CHECKS` of its pairs, recomputed, match it."""
        from forceplan.planner.io import CacheEntryError, load_npz

        want = np.array(keys, dtype=np.int64).reshape(-1, 2)

        def check(a: dict[str, np.ndarray]) -> None:
            if not np.array_equal(a["keys"], want):
                raise CacheEntryError("not the grasp pairs of the pose")
            if a["counts"].min(initial=0) < 0 or int(a["counts"].sum()) != len(a["normals"]):
                raise CacheEntryError("facet counts do not add up")
            if not np.allclose(np.linalg.norm(a["normals"], axis=1), 1.0, atol=1e-9):
                raise CacheEntryError("a facet normal is not a unit vector")
            h = a["halfwidth"]
            if not (np.isfinite(h).all() and (h >= 0).all() and np.isfinite(a["center"]).all()):
                raise CacheEntryError("a facet is not finite")
            ends = np.concatenate([[0], np.cumsum(a["counts"])])
            spots = np.unique(np.linspace(0, len(want) - 1, self.FACETS_SPOT_CHECKS).astype(int))
            fresh = _dedupe_facets(pair_facets([self._d[keys[i]] for i in spots]))
            for i, (n, c, hw) in zip(spots, fresh, strict=True):
                sl = slice(ends[i], ends[i + 1])
                ok = len(n) == a["counts"][i] and all(
                    np.allclose(x, y, rtol=1e-9, atol=1e-12)
                    for x, y in ((n, a["normals"][sl]), (c, a["center"][sl]), (hw, h[sl]))
                )
                if not ok:
                    raise CacheEntryError(f"the facets of grasp pair {keys[i]} do not match")

        if not keys or path is None:
            return False
        z = load_npz(
            path,
            version=self.FACETS_VERSION,
            schema={
                "keys": ("iu", ("k", 2)),
                "counts": ("iu", ("k",)),
                "normals": ("f", ("n", 6)),
                "center": ("f", ("n",)),
                "halfwidth": ("f", ("n",)),
            },
            dims={"k": len(keys)},
            check=check,
        )
        if z is None:
            return False
        ends = np.concatenate([[0], np.cumsum(z["counts"])])
        for i, k in enumerate(keys):
            sl = slice(ends[i], ends[i + 1])
            self._fc[k] = (z["normals"][sl], z["center"][sl], z["halfwidth"][sl])
        return True

    def save_compact(self, path: Path | None, keys: list[tuple[int, int]]) -> None:
        """Compute (where not in memory) and write the compact facets of ``keys`` to the
        disk entry ``path``; an unwritable cache is not an error."""
        from forceplan.planner.io import save_npz

        self.compact_facets(keys)
        if path is None:
            return
        parts = [self._fc[k] for k in keys]
        arrays = {
            "keys": np.array(keys, dtype=np.int64).reshape(-1, 2),
            "counts": np.array([len(p[0]) for p in parts], dtype=np.int64),
            "normals": np.concatenate([p[0] for p in parts]).reshape(-1, 6),
            "center": np.concatenate([p[1] for p in parts]),
            "halfwidth": np.concatenate([p[2] for p in parts]),
        }
        if not save_npz(path, arrays, version=self.FACETS_VERSION):
            log.debug("facet cache not written: %s", path)

    def __len__(self) -> int:
        return len(self._d)


#: Weights hashing a rounded facet normal (6,) to one number (distinct normals collide
#: only on an exact linear coincidence; a collision merges two facets, which only keeps a
#: wrench from being rejected, never rejects one).
_NORMAL_HASH = np.array([1.0, np.pi, np.e, np.sqrt(2.0), np.sqrt(3.0), np.sqrt(5.0)])


def _dedupe_facets(fcs: list[Facets]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The distinct bounding facets of each of ``fcs`` (see
    :meth:`GraspPairCache.compact_facets`): per pair, normals (F, 6), center (F,),
    halfwidth (F,)."""
    if not fcs:
        return []
    N = np.stack([fc.normals for fc in fcs])  # (b, 792, 6)
    C = np.stack([fc.center for fc in fcs])
    H = np.stack([fc.halfwidth for fc in fcs])
    live = np.isfinite(H)
    lead = np.argmax(np.abs(N) > 1e-6, axis=2)
    sign = np.where(np.take_along_axis(N, lead[:, :, None], 2)[:, :, 0] < 0, -1.0, 1.0)
    N, C = N * sign[:, :, None], C * sign
    h = np.where(live, np.round(N, 9) @ _NORMAL_HASH, np.inf)
    order = np.lexsort((-np.where(live, H, 0.0), h), axis=-1)  # per hash, largest width first
    hs = np.take_along_axis(h, order, 1)
    first = np.concatenate([np.ones((len(fcs), 1), bool), hs[:, 1:] != hs[:, :-1]], axis=1)
    first &= np.isfinite(hs)
    out = []
    for i in range(len(fcs)):
        k = order[i][first[i]]
        out.append((N[i, k], C[i, k], H[i, k]))
    return out


class StabilityTable:
    """Eq. 1 for C bimanual configurations, batched.

    Args:
        geometries: One :class:`PairGeometry` per configuration.
        grips: The two :class:`Grip` of each configuration (for Jᵀ, τ_max and the LP).
        box: Grasp wrench box.
        chunk: Undecided (configuration, wrench) pairs handled per batch.
        keys: Grasp-pair key of each configuration, to share facets through ``cache``.
        cache: Per grasp-pair factorisations shared across tables.
        project_iterations: Sweeps of the projection certificate before the null-space one.
        pair_index: With it, ``geometries`` (and ``keys``) are one per distinct grasp pair and
            configuration c uses geometry ``pair_index[c]``. Shape (C,) int.
        A: Block-diagonal Jᵀ of each configuration, instead of reading ``grips``.
            Shape (C, 14, 12).
        effort: Joint effort limits of each configuration. Shape (C, 14) [N·m].
        states: With ``A``: the (left, right) arm-state index of each configuration;
            configurations sharing a left (right) index share the left (right) blocks of
            ``A``, ``effort`` and the grasp matrix, so the candidate map is factorised once
            per arm state. Shape (C, 2) int.

    ``grips`` may be any sequence (e.g. built on demand): only the configurations the LP
    decides are read from it when ``A`` and ``effort`` are given.
    """

    def __init__(
        self,
        geometries: list[PairGeometry],
        grips: list[list[Grip]],
        box: WrenchBox,
        chunk: int = 4096,
        keys: list[tuple[int, int]] | None = None,
        cache: GraspPairCache | None = None,
        project_iterations: int = 200,
        pair_index: np.ndarray | None = None,
        A: np.ndarray | None = None,
        effort: np.ndarray | None = None,
        states: np.ndarray | None = None,
        blocks: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self._states = None if states is None else np.asarray(states, dtype=int).reshape(-1, 2)
        if blocks is not None and self._states is None:
            raise ValueError("blocks need states")
        self._blocks = blocks
        self.project_iterations = project_iterations
        self.box = box
        self.grips = grips
        if pair_index is None:
            pair_index = np.arange(len(geometries))
        self._pair = np.asarray(pair_index, dtype=int)
        self._keys = keys
        self._cache = cache
        self.C = len(self._pair)
        self.chunk = chunk
        self._ugeoms = geometries
        U = len(geometries)
        f0u = np.array([g.f0 for g in geometries]).reshape(U, 12)
        Ku = np.array([g.K for g in geometries]).reshape(U, 12, 6)
        self._line_u = np.array([g.line_dir for g in geometries]).reshape(U, 6)
        self._limit_u = np.array([g.line_limit for g in geometries]).reshape(U)
        self._f0u, self._Ku = f0u, Ku
        if effort is not None and blocks is not None:
            A = None  # built from the blocks when read (:attr:`A`)
        elif A is None or effort is None:
            A = np.zeros((self.C, 14, 12))
            for i, gg in enumerate(grips):
                A[i, :7, :6] = gg[0].jacobian.T
                A[i, 7:, 6:] = gg[1].jacobian.T
            effort = np.array(
                [np.concatenate([gg[0].effort, gg[1].effort]) for gg in grips]
            ).reshape(self.C, 14)
        self._Afull = None if A is None else np.asarray(A, dtype=float)
        self.t = np.asarray(effort, dtype=float).reshape(self.C, 14)
        self.lo = np.tile(box.lower, 2)
        self.hi = np.tile(box.upper, 2)
        self._scale = np.maximum(np.abs(self.lo), np.abs(self.hi))
        self.counters = CheckCounters()
        self._lp: dict[int, ConfigurationCheck] = {}

    @property
    def pair_index(self) -> np.ndarray:
        """Distinct grasp pair (row of the per-pair arrays) of each configuration. Shape (C,)."""
        return self._pair

    @property
    def A(self) -> np.ndarray:
        """Block-diagonal Jᵀ of each configuration. Shape (C, 14, 12)."""
        if self._Afull is None:
            self._Afull = self._A_of(np.arange(self.C))
        return self._Afull

    def _A_of(self, c: np.ndarray) -> np.ndarray:
        """A of the configurations ``c`` (P,), from the arm-state blocks when the full
        array was not built. Shape (P, 14, 12)."""
        if self._Afull is not None:
            return self._Afull[c]
        AL, AR = self._state_blocks()
        out = np.zeros((len(c), 14, 12))
        out[:, :7, :6] = AL[self._states[c, 0]]  # type: ignore[index]
        out[:, 7:, 6:] = AR[self._states[c, 1]]  # type: ignore[index]
        return out

    # per-configuration views of the per-grasp-pair arrays, built only when read (the
    # checks index the per-pair arrays through ``_pair``)
    @functools.cached_property
    def f0(self) -> np.ndarray:
        """Least-norm grip wrenches at w = 0 of each configuration. Shape (C, 12)."""
        return self._f0u[self._pair]

    @functools.cached_property
    def K(self) -> np.ndarray:
        """Least-norm map w -> f of each configuration. Shape (C, 12, 6)."""
        return self._Ku[self._pair]

    @functools.cached_property
    def line_dir(self) -> np.ndarray:
        """Grasp-line direction (Plücker, [F; M]) of each configuration. Shape (C, 6)."""
        return self._line_u[self._pair]

    @functools.cached_property
    def line_limit(self) -> np.ndarray:
        """Moment the grippers bear about the grasp line [N·m]. Shape (C,)."""
        return self._limit_u[self._pair]

    @property
    def geoms(self) -> list[PairGeometry]:
        """The :class:`PairGeometry` of each configuration."""
        return [self._ugeoms[int(u)] for u in self._pair]

    def _candidates(self, configs: np.ndarray | None = None) -> None:
        """Torque-aware least-norm candidate map of the configurations ``configs`` (all when
        None), built once each, when first needed.

        Minimises (f-c)ᵀD⁻²(f-c) + fᵀAᵀT⁻²A f subject to W f = -w, which keeps both the
        grip wrenches and the joint torques small relative to their limits.
        """
        if not hasattr(self, "_K2"):
            U = len(self._ugeoms)
            self._Wu = np.array([g.W for g in self._ugeoms]).reshape(U, 6, 12)
            self._K2 = np.zeros((self.C, 12, 6))
            self._f02 = np.zeros((self.C, 12))
            self._k2_done = np.zeros(self.C, dtype=bool)
            self._facets: dict[int, Facets] = {}
            self._null_cache: dict[int, tuple[np.ndarray, ...]] = {}
        cs = np.arange(self.C) if configs is None else np.unique(np.asarray(configs, dtype=int))
        cs = cs[~self._k2_done[cs]]
        if not cs.size:
            return
        D2 = ((self.hi - self.lo) / 2) ** -2
        c = (self.hi + self.lo) / 2
        if self._states is not None:
            self._candidates_by_state(cs, D2, c)
        else:
            At = self.A[cs] / self.t[cs][:, :, None]
            H = np.einsum("cki,ckj->cij", At, At) + np.diag(D2)[None]
            Hinv = np.linalg.inv(H)
            W = self._Wu[self._pair[cs]]
            HW = Hinv @ W.transpose(0, 2, 1)  # (n,12,6)
            S = np.linalg.inv(W @ HW)  # (n,6,6)
            hb = Hinv @ (D2 * c)  # (n,12)
            # f = hb + HW S (-w - W hb)
            self._K2[cs] = -HW @ S
            self._f02[cs] = hb - np.einsum("cij,cj->ci", HW @ S, np.einsum("cij,cj->ci", W, hb))
        self._k2_done[cs] = True

    def _candidates_by_state(self, cs: np.ndarray, D2: np.ndarray, c: np.ndarray) -> None:
        """:meth:`_candidates` of configurations ``cs`` (n,) from per-arm-state factors.

        A and the weights D⁻² are block diagonal (one 7 x 6 block, one 6-vector per arm), so
        H = AᵀT⁻²A + D⁻² is too: H⁻¹Wᵀ = [H_L⁻¹G_Lᵀ; H_R⁻¹G_Rᵀ] with W = [G_L G_R], and
        W H⁻¹ Wᵀ = G_L H_L⁻¹ G_Lᵀ + G_R H_R⁻¹ G_Rᵀ: the 6 x 6 factors of each arm state once,
        one 6 x 6 inverse per configuration.
        """
        P, M, hb, whb, inv = [], [], [], [], []
        for k, (rows, cols) in enumerate(
            ((slice(0, 7), slice(0, 6)), (slice(7, 14), slice(6, 12)))
        ):
            st = self._states[cs, k]
            _, first, back = np.unique(st, return_index=True, return_inverse=True)
            rep = cs[first]
            At = self._state_blocks()[k][st[first]] / self.t[rep][:, rows][:, :, None]  # (u,7,6)
            Hinv = np.linalg.inv(np.einsum("cki,ckj->cij", At, At) + np.diag(D2[cols])[None])
            G = self._Wu[self._pair[rep]][:, :, cols]  # (u, 6, 6)
            Pk = Hinv @ G.transpose(0, 2, 1)  # (u, 6, 6)
            hk = Hinv @ (D2[cols] * c[cols])  # (u, 6)
            P.append(Pk)
            M.append(G @ Pk)
            hb.append(hk)
            whb.append(np.einsum("cij,cj->ci", G, hk))
            inv.append(back.reshape(-1))
        (il, ir) = inv
        S = np.linalg.inv(M[0][il] + M[1][ir])  # (n, 6, 6)
        K2 = -np.concatenate([P[0][il] @ S, P[1][ir] @ S], axis=1)  # (n, 12, 6)
        h = np.concatenate([hb[0][il], hb[1][ir]], axis=1)  # (n, 12)
        # f = hb + HW S (-w - W hb) = hb + K2 (w + W hb)
        self._K2[cs] = K2
        self._f02[cs] = h + np.einsum("cij,cj->ci", K2, whb[0][il] + whb[1][ir])

    def _outside_zonotope(self, c: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Whether -w lies outside W(box) for pairs (configuration c, wrench w).

        Grouped by configuration, so each one's (792, 6) facet matrix multiplies all
        its wrenches at once.

        Args:
            c: Configuration indices. Shape (P,).
            w: Wrenches. Shape (P, 6).

        Returns:
            Shape (P,) bool.
        """
        uniq, inv = np.unique(c, return_inverse=True)
        need = [int(k) for k in uniq if int(k) not in self._facets]
        if need:
            us = [int(self._pair[k]) for k in need]
            if self._cache is not None and self._keys is not None:
                fs = self._cache.facets([self._keys[u] for u in us])
            else:
                fs = pair_facets([self._ugeoms[u] for u in us])
            self._facets.update(zip(need, fs, strict=True))
        out = np.zeros(len(c), dtype=bool)
        order = np.argsort(inv, kind="stable")
        bounds = np.searchsorted(inv[order], np.arange(len(uniq) + 1))
        for u, k in enumerate(uniq):
            rows = order[bounds[u] : bounds[u + 1]]
            fc = self._facets[int(k)]
            d = np.abs(-w[rows] @ fc.normals.T - fc.center)
            out[rows] = np.any(d > fc.halfwidth * (1 + 1e-7) + 1e-7, axis=1)
        return out

    def _feasible(self, f: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Whether candidate gripper wrenches f (P,12) of configurations c (P,) satisfy every bound."""
        return self._box_ok(f) & self._torque_ok(f, c)

    def _box_ok(self, f: np.ndarray) -> np.ndarray:
        """Whether gripper wrenches f (..., 12) lie in the box (with the check's slack)."""
        return np.all(
            (f >= self.lo - TOL * self._scale) & (f <= self.hi + TOL * self._scale), axis=-1
        )

    def _torque_ok(self, f: np.ndarray, c: np.ndarray) -> np.ndarray:
        """Whether gripper wrenches f (P, 12) of configurations c (P,) keep every joint torque
        within its limit (with the check's slack). Shape (P,) bool."""
        if self._states is None:
            tau = np.einsum("pki,pi->pk", self.A[c], f)
        else:  # the two 7 x 6 blocks of each arm state: half the products of A[c]
            AL, AR = self._state_blocks()
            tau = np.concatenate(
                [
                    np.einsum("pki,pi->pk", AL[self._states[c, 0]], f[:, :6]),
                    np.einsum("pki,pi->pk", AR[self._states[c, 1]], f[:, 6:]),
                ],
                axis=1,
            )
        return np.all(np.abs(tau) <= self.t[c] * (1 + TOL) + TOL, axis=-1)

    def _state_blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """Jᵀ of each left and right arm state (``states``), the diagonal blocks of ``A``.

        Shapes (max left index + 1, 7, 6), (max right index + 1, 7, 6)."""
        b = getattr(self, "_blocks", None)
        if b is None:
            assert self._states is not None
            b = []
            for k, (rows, cols) in enumerate(
                ((slice(0, 7), slice(0, 6)), (slice(7, 14), slice(6, 12)))
            ):
                st = self._states[:, k]
                out = np.zeros((int(st.max()) + 1 if st.size else 0, 7, 6))
                out[st] = self.A[:, rows, cols]
                b.append(out)
            b = self._blocks = (b[0], b[1])
        return b

    def _project(self, c: np.ndarray, w: np.ndarray, iterations: int = 200) -> np.ndarray:
        """Try to find a feasible f for pairs (configuration c, wrench w) by projections.

        Cyclic projections onto the convex sets whose intersection is Eq. 1's
        feasible set: the box and the 14 joint-torque slabs, both shrunk by 1e-6 of
        their size, then the (box-weighted) affine set {W f = -w}. Iterates that
        converge do so towards the interior, so after finitely many steps the
        affine-projected point satisfies every bound: an exact certificate. Pairs
        not certified stay undecided (the LP decides them).

        Args:
            c: Configuration indices. Shape (P,).
            w: Wrenches. Shape (P, 6).
            iterations: Projection sweeps.

        Returns:
            Shape (P,) bool: a certificate was found (feasible); False: undecided.
        """
        margin = 1e-6 * (self.hi - self.lo)
        lo, hi = self.lo + margin, self.hi - margin
        K = self._Ku[self._pair[c]]
        W = self._Wu[self._pair[c]]
        A = self._A_of(c)  # (P, 14, 12)
        t = self.t[c] * (1 - 1e-6)  # (P, 14)
        an2 = np.maximum(np.einsum("pki,pki->pk", A, A), 1e-300)
        f = self._f0u[self._pair[c]] + np.einsum("pij,pj->pi", K, w)
        ok = np.zeros(len(c), dtype=bool)
        live = np.arange(len(c))
        for it in range(iterations):
            f = np.clip(f, lo, hi)
            tau = np.einsum("pki,pi->pk", A[live], f)
            excess = tau - np.clip(tau, -t[live], t[live])
            f = f - np.einsum("pk,pki->pi", excess / an2[live], A[live]) / 2.0
            f = f + np.einsum("pij,pj->pi", K[live], np.einsum("pij,pj->pi", W[live], f) + w[live])
            if it % 10 == 9 or it == iterations - 1:
                good = self._feasible(f, c[live])
                ok[live[good]] = True
                keep = ~good
                live, f = live[keep], f[keep]
                if live.size == 0:
                    break
        return ok

    def _nullspace_data(self, k: int) -> tuple[np.ndarray, ...]:
        """Per configuration: null-space basis of W, normalised bound rows M f <= b, G = M N."""
        d = self._null_cache.get(k)
        if d is None:
            N = np.linalg.svd(self._Wu[self._pair[k]])[2][6:, :].T  # (12, 6)
            eye = np.eye(12)
            Ak = self._A_of(np.array([k]))[0]
            M = np.concatenate([eye, -eye, Ak, -Ak], axis=0)  # (52, 12)
            norm = np.linalg.norm(M, axis=1, keepdims=True)
            norm = np.where(norm > 0, norm, 1.0)
            M = M / norm
            b = np.concatenate([self.hi, -self.lo, self.t[k], self.t[k]]) / norm[:, 0]
            G = M @ N
            L = float(np.linalg.eigvalsh(G.T @ G)[-1])
            d = (N, M, b, G, L)
            self._null_cache[k] = d
        return d

    def _nullspace(self, c: np.ndarray, w: np.ndarray, iterations: int = 240) -> np.ndarray:
        """Exact acceptance by a search in the null space of W. Shape (P,) bool.

        Accelerated gradient descent on the squared violations of the box and torque
        limits (tightened by a small margin) over z, with f = f_p(w) + N z, so that
        W f = -w holds by construction; a point satisfying every bound is verified
        by :meth:`_feasible` like every other certificate.
        """
        ok = np.zeros(len(c), dtype=bool)
        if not len(c):
            return ok
        data = [self._nullspace_data(int(k)) for k in c]
        N = np.array([d[0] for d in data])
        M = np.array([d[1] for d in data])
        b = np.array([d[2] for d in data])
        G = np.array([d[3] for d in data])
        L = np.array([d[4] for d in data])
        fp = self._f02[c] + np.einsum("pij,pj->pi", self._K2[c], w)
        h = (b - np.einsum("pki,pi->pk", M, fp) - 1e-6 * np.abs(b) - 1e-9)[:, :, None]
        step = (1.0 / L)[:, None, None]
        Gt = G.transpose(0, 2, 1)
        z = np.zeros((len(c), 6, 1))
        y = z.copy()
        live = np.arange(len(c))
        for it in range(iterations):
            zn = y - step * (Gt @ np.maximum(G @ y - h, 0.0))
            y = zn + (it / (it + 3)) * (zn - z)
            z = zn
            if it % 20 == 19:
                f = fp + (N @ z)[:, :, 0]
                good = self._feasible(f, c[live])
                if good.any():
                    ok[live[good]] = True
                    keep = ~good
                    live, fp, G, Gt, N, h, step, z, y = (
                        x[keep] for x in (live, fp, G, Gt, N, h, step, z, y)
                    )
                    if not live.size:
                        break
        return ok

    def check(self, wrenches: np.ndarray) -> np.ndarray:
        """Verdicts of every configuration against every wrench.

        Args:
            wrenches: Shape (m, 6) [N, N·m], weight included.

        Returns:
            Shape (C, m) bool.
        """
        stable, undecided = self.decide_cheap(wrenches)
        c, j = np.nonzero(undecided)
        stable[c, j] = self.resolve(c, j, wrenches)
        return stable

    def decide_cheap(
        self, wrenches: np.ndarray, columns: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The cheap exact stages of :meth:`check`: grasp-only rejections per grasp pair and
        acceptance by two closed-form candidates. What they leave is undecided
        (:meth:`resolve` decides it), so a search can resolve only what it needs.

        The verdicts of each wrench are computed once per table (a later call with the same
        wrenches reuses the columns already decided).

        Args:
            wrenches: Shape (m, 6) [N, N·m], weight included.
            columns: The wrenches to decide (indices into ``wrenches``); None: all.

        Returns:
            stable: Shape (C, k) bool, certified stable (k: len(columns), else m).
            undecided: Shape (C, k) bool, neither certified nor rejected.
        """
        self._candidates(np.zeros(0, dtype=int))
        w = np.atleast_2d(np.asarray(wrenches, dtype=float))
        m = w.shape[0]
        cols = np.arange(m) if columns is None else np.asarray(columns, dtype=int).reshape(-1)
        memo = getattr(self, "_cheap_memo", None)
        if memo is None or memo[0] != w.tobytes():
            memo = self._cheap_memo = (
                w.tobytes(),
                np.zeros((self.C, m), dtype=bool),
                np.zeros((self.C, m), dtype=bool),
                np.zeros(m, dtype=bool),
            )
        _, out, undecided, done = memo
        todo = np.unique(cols[~done[cols]])
        if todo.size:
            self._decide_columns(w, todo, out, undecided)
            done[todo] = True
        return out[:, cols].copy(), undecided[:, cols].copy()

    def _decide_columns(
        self, w: np.ndarray, todo: np.ndarray, out: np.ndarray, undecided: np.ndarray
    ) -> None:
        """:meth:`decide_cheap` of the wrenches ``todo`` (k,) of ``w`` (m, 6), written into
        the columns ``todo`` of ``out`` and ``undecided`` (C, m)."""
        # 1. exact rejections that depend on the grasp pair only, once per distinct pair
        rejected = self.reject_grasp_pairs(w)[:, todo][self._pair]  # (C, k)
        self.counters.rejected_by_zonotope += int(rejected.sum())
        ci_all, mj_all = np.nonzero(~rejected)
        mi_all = todo[mj_all]
        # the grasp-only candidate f0 + K w and its box test, once per (grasp pair, wrench)
        fu = self._grasp_candidates(w)[:, todo]  # (U, k, 12)
        box_u = self._box_ok(fu)  # (U, k)
        step = max(self.chunk, 1) * 16
        for s0 in range(0, ci_all.size, step):
            ci, mi = ci_all[s0 : s0 + step], mi_all[s0 : s0 + step]
            mj = mj_all[s0 : s0 + step]
            # 2. exact acceptance by two candidate solutions
            pu = self._pair[ci]
            acc = box_u[pu, mj]
            a = np.flatnonzero(acc)
            acc[a] = self._torque_ok(fu[pu[a], mj[a]], ci[a])
            r = ~acc
            self._candidates(ci[r])
            f2 = self._f02[ci[r]] + np.einsum("pij,pj->pi", self._K2[ci[r]], w[mi[r]])
            acc[np.flatnonzero(r)[self._feasible(f2, ci[r])]] = True
            out[ci[acc], mi[acc]] = True
            self.counters.accepted_by_certificate += int(acc.sum())
            undecided[ci[~acc], mi[~acc]] = True

    def resolve(self, c: np.ndarray, j: np.ndarray, wrenches: np.ndarray) -> np.ndarray:
        """Exact verdicts of pairs (configuration c, wrench j) inside the zonotope W(box)
        (those :meth:`decide_cheap` leaves undecided): projections, the null-space search,
        then the LP.

        Args:
            c: Configuration indices. Shape (P,) int.
            j: Wrench indices. Shape (P,) int.
            wrenches: Shape (m, 6).

        Returns:
            Shape (P,) bool.
        """
        c, j = np.asarray(c, dtype=int), np.asarray(j, dtype=int)
        self._candidates(c)
        w = np.atleast_2d(np.asarray(wrenches, dtype=float))
        res = np.zeros(c.size, dtype=bool)
        for s in range(0, c.size, self.chunk):
            idx = np.arange(s, min(s + self.chunk, c.size))
            cc, jj = c[idx], j[idx]
            # 3. exact acceptance by alternating projections (affine set <-> shrunken box)
            ok = self._project(cc, w[jj], self.project_iterations)
            ok[~ok] = self._nullspace(cc[~ok], w[jj][~ok])
            res[idx[ok]] = True
            self.counters.accepted_by_certificate += int(ok.sum())
            # 4. the LP for what remains
            for i in idx[~ok]:
                res[i] = self._lp_verdict(int(c[i]), w[j[i]])
        return res

    def _lp_verdict(self, k: int, wrench: np.ndarray) -> bool:
        """The exact LP of configuration ``k`` against one wrench (6,), its check kept warm."""
        chk = self._lp.get(k)
        if chk is None:
            chk = self._lp[k] = ConfigurationCheck(self.grips[k], self.box, lp_only=True)
        self.counters.lp += 1
        return bool(chk.lp(wrench))

    def reject_grasp_pairs(self, w: np.ndarray) -> np.ndarray:
        """Exact grasp-only rejections per distinct grasp pair: the moment about the grasp
        line beyond what the grippers' moments bear, or -w outside the zonotope W(box).

        The facets are needed only where the line test does not reject and the grasp-only
        least-norm candidate leaves the box (inside it, -w lies in W(box)).

        Args:
            w: Wrenches. Shape (m, 6).

        Returns:
            Shape (U, m) bool, U distinct grasp pairs.
        """
        w = np.atleast_2d(np.asarray(w, dtype=float))
        memo = getattr(self, "_rejected_memo", None)
        if memo is not None and memo[0] == w.tobytes():
            return memo[1].copy()
        shared = None
        if self._cache is not None and self._keys is not None:
            shared = self._cache.rejections(w)
        if shared is None:
            rejected = self._reject(np.arange(len(self._ugeoms)), w)
        else:
            known, rows = shared
            n = self._cache.n_grasps  # type: ignore[union-attr]
            k = np.array(self._keys, dtype=np.int64).reshape(-1, 2)
            codes = k[:, 0] * n + k[:, 1]
            todo = np.flatnonzero(~known[codes])
            if todo.size:
                rows[codes[todo]] = self._reject(todo, w)
                known[codes[todo]] = True
            rejected = rows[codes]
        self._rejected_memo = (w.tobytes(), rejected.copy())
        return rejected

    def _grasp_candidates(self, w: np.ndarray) -> np.ndarray:
        """The grasp-only least-norm candidate f0 + K w of every distinct grasp pair and
        wrench of ``w`` (m, 6), kept for the last ``w``. Shape (U, m, 12)."""
        memo = getattr(self, "_fu_memo", None)
        if memo is None or memo[0] != w.tobytes():
            fu = self._f0u[:, None, :] + (self._Ku @ w.T).transpose(0, 2, 1)
            memo = self._fu_memo = (w.tobytes(), fu)
        return memo[1]

    def _reject(self, us: np.ndarray, w: np.ndarray) -> np.ndarray:
        """:meth:`reject_grasp_pairs` of the distinct grasp pairs ``us`` (k,). Shape (k, m)."""
        line = np.abs(self._line_u[us] @ w.T) > self._limit_u[us, None] * (1 + 1e-7) + 1e-7
        fg = self._grasp_candidates(w)[us]  # (k, m, 12)
        inside = np.all((fg >= self.lo) & (fg <= self.hi), axis=-1)
        need = ~line & ~inside
        rejected = line.copy()
        ks = np.flatnonzero(need.any(axis=1))
        if ks.size:
            # the facet test of every wrench, a chunk of grasp pairs at a time (k, m, F)
            step = 4096
            for s0 in range(0, ks.size, step):
                k = ks[s0 : s0 + step]
                if self._cache is not None and self._keys is not None:
                    N, C, H = self._cache.compact_facets([self._keys[int(us[i])] for i in k])
                else:
                    fs = pair_facets([self._ugeoms[int(us[i])] for i in k])
                    N = np.array([fc.normals for fc in fs])
                    C = np.array([fc.center for fc in fs])
                    H = np.array([fc.halfwidth for fc in fs])
                d = np.abs((-w)[None] @ N.transpose(0, 2, 1) - C[:, None, :])
                out = np.any(d > H[:, None, :] * (1 + 1e-7) + 1e-7, axis=-1)  # (k, m)
                rejected[k] |= out & need[k]
        return rejected


class TableCheck(StabilityCheck):
    """A :class:`StabilityTable` of the given configurations (two grips each), per call.

    The grasp-pair geometries are kept between calls (keyed by the grasps); the table's
    own arguments are passed through where given.

    Args:
        box: Grasp wrench box.
        chunk: :class:`StabilityTable`'s ``chunk``.
        project_iterations: :class:`StabilityTable`'s ``project_iterations``.
    """

    grip_counts = frozenset({2})
    #: The table class built by :meth:`table`.
    table_type: type[StabilityTable] = StabilityTable

    def __init__(
        self, box: WrenchBox, chunk: int | None = None, project_iterations: int | None = None
    ) -> None:
        self.box = box
        self._kwargs = {
            k: v
            for k, v in (("chunk", chunk), ("project_iterations", project_iterations))
            if v is not None
        }
        self._geoms: dict[bytes, PairGeometry] = {}

    def table(self, configs: Sequence[Configuration]) -> StabilityTable:
        """The table of ``configs`` (each of two grips: left, right)."""
        geoms = []
        for c in configs:
            k = grasp_key(c)
            g = self._geoms.get(k)
            if g is None:
                g = self._geoms[k] = pair_geometry(c[0].grasp, c[1].grasp, self.box)
            geoms.append(g)
        return self.table_type(geoms, [list(c) for c in configs], self.box, **self._kwargs)

    def _run(self, table: StabilityTable, wrenches: np.ndarray) -> np.ndarray:
        """The table's verdicts (C, m)."""
        return table.check(wrenches)

    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        cs, w = self._prepare(configs, wrenches)
        if not cs or not len(w):
            return np.zeros((len(cs), len(w)), dtype=bool)
        return self._run(self.table(cs), w)
