"""The stability check of Eq. 1.

A configuration is stable against an external wrench w (object frame, about
the object origin, weight included) if gripper wrenches f exist with

    W f = -w,   lower <= f <= upper (each gripper's box),   |Jᵀ f| <= τ_max.

:func:`is_stable_linprog` is the plain ``scipy.optimize.linprog`` formulation,
kept as the reference. :class:`ConfigurationCheck` gives the same verdicts,
much faster, for many wrenches against one configuration:

* one gripper: W is invertible, so f = -W⁻¹w is the only candidate and the
  check is exact arithmetic (no LP);
* two grippers, cheap exact acceptance: a candidate f (the box-weighted
  least-norm solution of W f = -w, an affine map of w precomputed per
  configuration) that satisfies every bound is a feasibility certificate;
* two grippers, cheap exact rejection: the wrenches the boxes alone can
  balance form the zonotope W(box); its facet normals are precomputed per
  configuration (one per 5-subset of the 12 generators), and w outside it is
  infeasible whatever the joint torques;
* what remains goes to HiGHS, one model per configuration kept warm (only the
  six equality bounds change between wrenches).

:class:`LinprogCheck` and :class:`HighsCheck` offer both through the common interface
:class:`forceplan.planner.stability.base.StabilityCheck` (many configurations).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import highspy
import numpy as np
import pinocchio as pin
from scipy.optimize import linprog

from forceplan.planner.model.wrench import WrenchBox, grasp_matrix
from forceplan.planner.stability.base import Configuration, StabilityCheck

log = logging.getLogger(__name__)

#: Feasibility tolerance of the cheap tests, relative to the bound scale.
TOL = 1e-9


@dataclass(frozen=True)
class Grip:
    """One holding gripper at a configuration.

    Attributes:
        grasp: object_T_gripper.
        jacobian: Gripper Jacobian in the gripper frame (LOCAL). Shape (6, 7).
        effort: Joint effort limits. Shape (7,) [N·m].
    """

    grasp: pin.SE3
    jacobian: np.ndarray
    effort: np.ndarray


def _stack(grips: list[Grip], box: WrenchBox):
    W = grasp_matrix([g.grasp for g in grips])
    k = len(grips)
    A = np.zeros((7 * k, 6 * k))
    for i, g in enumerate(grips):
        A[7 * i : 7 * i + 7, 6 * i : 6 * i + 6] = g.jacobian.T
    t = np.concatenate([g.effort for g in grips])
    lo = np.tile(box.lower, k)
    hi = np.tile(box.upper, k)
    return W, A, t, lo, hi


def is_stable_linprog(grips: list[Grip], wrench: np.ndarray, box: WrenchBox) -> bool:
    """Eq. 1 as written, solved by ``scipy.optimize.linprog`` (the reference).

    Variables [f; τ]; equalities W f = -w and Jᵀ f - τ = 0; bounds on f and τ.

    Args:
        grips: Holding grippers (1 or 2).
        wrench: External wrench including the weight. Shape (6,) [N, N·m].
        box: Grasp wrench box.
    """
    return is_stable_linprog_matrices(*_stack(grips, box), np.asarray(wrench, dtype=float))


@dataclass
class CheckCounters:
    """How verdicts were reached (for benchmarks and the random baseline's count)."""

    closed_form: int = 0
    accepted_by_certificate: int = 0
    rejected_by_zonotope: int = 0
    lp: int = 0

    @property
    def total(self) -> int:
        return self.closed_form + self.accepted_by_certificate + self.rejected_by_zonotope + self.lp


class ConfigurationCheck:
    """Eq. 1 for one configuration, factorised once and reused for many wrenches.

    Args:
        grips: The holding grippers (1 or 2).
        box: Grasp wrench box.
        lp_only: Skip the cheap tests' factorisation (the caller has done them).
    """

    def __init__(self, grips: list[Grip], box: WrenchBox, lp_only: bool = False) -> None:
        if len(grips) not in (1, 2):
            raise ValueError("one or two grips")
        self.k = len(grips)
        W, A, t, lo, hi = _stack(grips, box)
        self.W, self.A, self.t, self.lo, self.hi = W, A, t, lo, hi
        self.counters = CheckCounters()
        self._highs: highspy.Highs | None = None
        self._geom = None
        self._facets = None
        if self.k == 1:
            self._Winv = np.linalg.inv(W)
        elif not lp_only:
            from forceplan.planner.stability.zonotope import pair_geometry

            self._geom = pair_geometry(grips[0].grasp, grips[1].grasp, box)

    def __getstate__(self) -> dict:
        """Picklable state: without the warm HiGHS model (rebuilt by :meth:`lp` when needed)."""
        state = self.__dict__.copy()
        state["_highs"] = None
        return state

    def _torque_ok(self, f: np.ndarray) -> np.ndarray:
        tau = f @ self.A.T
        return np.all(np.abs(tau) <= self.t * (1 + TOL) + TOL, axis=-1)

    def _box_ok(self, f: np.ndarray) -> np.ndarray:
        scale = np.maximum(np.abs(self.lo), np.abs(self.hi))
        return np.all((f >= self.lo - TOL * scale) & (f <= self.hi + TOL * scale), axis=-1)

    def check(self, wrenches: np.ndarray) -> np.ndarray:
        """Verdicts for many external wrenches (weight included).

        Args:
            wrenches: Shape (n, 6) [N, N·m], object frame about the object origin.

        Returns:
            Shape (n,) bool, True where the configuration is stable.
        """
        w = np.atleast_2d(np.asarray(wrenches, dtype=float))
        n = w.shape[0]
        if self.k == 1:
            f = -w @ self._Winv.T
            self.counters.closed_form += n
            return self._box_ok(f) & self._torque_ok(f)
        if self._geom is None:
            self.counters.lp += n
            return np.array([self.lp(x) for x in w], dtype=bool)
        g = self._geom
        if self._facets is None:
            from forceplan.planner.stability.zonotope import pair_facets

            self._facets = pair_facets([g])[0]
        fc = self._facets
        out = np.zeros(n, dtype=bool)
        f = g.f0 + w @ g.K.T
        acc = self._box_ok(f) & self._torque_ok(f)
        out[acc] = True
        self.counters.accepted_by_certificate += int(acc.sum())
        rest = np.flatnonzero(~acc)
        if rest.size == 0:
            return out
        d = np.abs(-w[rest] @ fc.normals.T - fc.center)
        outside = np.any(d > fc.halfwidth * (1 + 1e-7) + 1e-7, axis=1)
        self.counters.rejected_by_zonotope += int(outside.sum())
        for i in rest[~outside]:
            self.counters.lp += 1
            out[i] = self.lp(w[i])
        return out

    def lp(self, w: np.ndarray) -> bool:
        """Eq. 1 for one wrench by a warm HiGHS solve (no cheap tests). Shape (6,)."""
        h = self._highs
        if h is None:
            h = _new_highs()
            lp = highspy.HighsLp()
            n = self.W.shape[1]
            lp.num_col_ = n
            lp.num_row_ = 6 + self.A.shape[0]
            lp.col_cost_ = np.zeros(n)
            lp.col_lower_ = self.lo
            lp.col_upper_ = self.hi
            M = np.vstack([self.W, self.A])
            lp.row_lower_ = np.concatenate([-w, -self.t])
            lp.row_upper_ = np.concatenate([-w, self.t])
            lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
            cols = [np.flatnonzero(M[:, j]) for j in range(n)]
            lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum([len(c) for c in cols])]).astype(
                np.int32
            )
            lp.a_matrix_.index_ = np.concatenate(cols).astype(np.int32)
            lp.a_matrix_.value_ = np.concatenate([M[c, j] for j, c in enumerate(cols)])
            h.passModel(lp)
            self._highs = h
        else:
            idx = np.arange(6, dtype=np.int32)
            h.changeRowsBounds(6, idx, -w, -w)
        h.run()
        st = h.getModelStatus()
        if st == highspy.HighsModelStatus.kOptimal:
            return True
        if st in (
            highspy.HighsModelStatus.kInfeasible,
            highspy.HighsModelStatus.kUnboundedOrInfeasible,
        ):
            return False
        log.debug("warm HiGHS ended %s; solving cold", st)
        return is_stable_linprog_matrices(self.W, self.A, self.t, self.lo, self.hi, w)


_HIGHS_STARTED = False


def _new_highs() -> highspy.Highs:
    """A silent HiGHS instance (the first one per process prints a banner on fd 1)."""
    global _HIGHS_STARTED
    if not _HIGHS_STARTED:
        import os
        import sys

        sys.stdout.flush()
        saved = os.dup(1)
        devnull = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(devnull, 1)
            h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)
        _HIGHS_STARTED = True
    else:
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h


def is_stable_linprog_matrices(W, A, t, lo, hi, w) -> bool:
    """linprog on stacked matrices (used when a warm HiGHS solve ends undecided)."""
    n, m = W.shape[1], A.shape[0]
    A_eq = np.block([[W, np.zeros((6, m))], [A, -np.eye(m)]])
    b_eq = np.concatenate([-w, np.zeros(m)])
    bounds = [(lo[i], hi[i]) for i in range(n)] + [(-t[i], t[i]) for i in range(m)]
    res = linprog(np.zeros(n + m), A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    return bool(res.status == 0)


class LinprogCheck(StabilityCheck):
    """:func:`is_stable_linprog` for every (configuration, wrench): the reference.

    Args:
        box: Grasp wrench box.
    """

    def __init__(self, box: WrenchBox) -> None:
        self.box = box

    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        cs, w = self._prepare(configs, wrenches)
        out = np.zeros((len(cs), len(w)), dtype=bool)
        for i, c in enumerate(cs):
            out[i] = [is_stable_linprog(list(c), x, self.box) for x in w]
        return out


class HighsCheck(StabilityCheck):
    """:class:`ConfigurationCheck` of every configuration against all the wrenches.

    Args:
        box: Grasp wrench box.
        lp_only: Decide every case by the warm HiGHS model (:meth:`ConfigurationCheck.lp`),
            without the closed form and the cheap tests.
    """

    def __init__(self, box: WrenchBox, lp_only: bool = False) -> None:
        self.box = box
        self.lp_only = lp_only

    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        cs, w = self._prepare(configs, wrenches)
        out = np.zeros((len(cs), len(w)), dtype=bool)
        for i, c in enumerate(cs):
            chk = ConfigurationCheck(list(c), self.box, lp_only=self.lp_only)
            out[i] = [chk.lp(x) for x in w] if self.lp_only else chk.check(w)
        return out


def force_wrench(
    point: np.ndarray, force: np.ndarray, torque: np.ndarray | None = None
) -> np.ndarray:
    """Wrench [f; p × f + torque] of a force at an object-frame point. Shape (6,)."""
    p = np.asarray(point, dtype=float)
    f = np.asarray(force, dtype=float)
    t = np.zeros(3) if torque is None else np.asarray(torque, dtype=float)
    return np.concatenate([f, np.cross(p, f) + t])


__all__ = [
    "CheckCounters",
    "ConfigurationCheck",
    "Grip",
    "HighsCheck",
    "LinprogCheck",
    "force_wrench",
    "is_stable_linprog",
]
