"""Stability of a board held against its weight alone: the in-the-air regrasp's check.

While the robot regrasps, no external force acts; one or two grippers hold the board
against gravity. One grip has an exact closed form, two grips a least-norm certificate
before the exact LP of :mod:`forceplan.planner.stability.lp`.

:meth:`GravityStability.check` runs the same algorithm through the common interface
:class:`forceplan.planner.stability.base.StabilityCheck`, for any wrench.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import wrench_adjoint
from forceplan.planner.model.robot import Baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.base import Configuration, StabilityCheck
from forceplan.planner.stability.lp import ConfigurationCheck, Grip, is_stable_linprog


class GravityStability(StabilityCheck):
    """Gravity stability of a board held by one or two grippers (Eq. 1, weight only).

    One gripper: the exact closed form f = -W⁻¹w. Two grippers: the
    box-weighted least-norm solution of W f = -w as a certificate, else an exact
    LP (warm HiGHS via :class:`forceplan.planner.stability.lp.ConfigurationCheck`, or the
    ``linprog`` reference when ``reference`` is set). :meth:`stable` takes the board pose
    and arm joints (the regrasp planner's check), :meth:`check` grips and wrenches (the
    common interface).

    Args:
        robot: For the Jacobians and effort limits of :meth:`stable`.
        board: Mass and centre of mass (the weight :meth:`stable` checks).
        box: Grasp wrench box.
        reference: Use :func:`forceplan.planner.stability.lp.is_stable_linprog` for undecided cases.
    """

    def __init__(
        self, robot: Baxter, board: Board, box: WrenchBox, reference: bool = False
    ) -> None:
        self.robot = robot
        self.board = board
        self.box = box
        self.reference = reference
        self._lo = box.lower
        self._hi = box.upper
        tol = 1e-9
        # the box bounds with the tolerance, for one grip (6,) and two (12,)
        self._bounds = {k: (np.tile(self._lo, k) - tol, np.tile(self._hi, k) + tol) for k in (1, 2)}
        self._mid2 = np.tile((self._hi + self._lo) / 2, 2)
        # the same bounds and the effort limits (with the tolerance) as floats: the planner's
        # inner loops ask :meth:`stable` some 10,000 times a task, and on 6 to 12 values plain
        # Python compares several times faster than numpy
        self._ranges = {
            k: tuple(zip(lo.tolist(), hi.tolist(), strict=True))
            for k, (lo, hi) in self._bounds.items()
        }
        self._effort_tol = {a: (arm.effort + tol).tolist() for a, arm in robot.arms.items()}
        self._single_cache: dict[bytes, np.ndarray] = {}
        self._pair_cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def _single(self, grasp: pin.SE3) -> np.ndarray:
        """Inverse wrench adjoint of one grasp (cached: the grasp set is fixed). Shape (6, 6)."""
        key = grasp.homogeneous.tobytes()
        m = self._single_cache.get(key)
        if m is None:
            m = self._single_cache[key] = np.linalg.inv(wrench_adjoint(grasp))
        return m

    def _pair(self, grasps: list[pin.SE3]) -> tuple[np.ndarray, np.ndarray]:
        """(W, P) of a grasp pair, cached: the grasp map W (6, 12) and P = D Wᵀ (W D Wᵀ)⁻¹
        (12, 6) of the box-weighted least-norm solution, D the squared box half-widths."""
        key = b"".join(g.homogeneous.tobytes() for g in grasps)
        m = self._pair_cache.get(key)
        if m is None:
            W = np.hstack([wrench_adjoint(g) for g in grasps])
            D = np.diag(np.tile((self._hi - self._lo) / 2, len(grasps)) ** 2)
            m = self._pair_cache[key] = (W, D @ W.T @ np.linalg.inv(W @ D @ W.T))
        return m

    def box_ok(self, object_pose: pin.SE3, grasp: pin.SE3) -> bool:
        """One grip's wrench box alone against gravity (necessary for single-grip stability)."""
        f = -self._single(grasp) @ self.board.weight_wrench(object_pose.rotation)
        return bool(np.all(f >= self._lo - 1e-9) and np.all(f <= self._hi + 1e-9))

    def stable(self, object_pose: pin.SE3, grips: dict[str, tuple[pin.SE3, np.ndarray]]) -> bool:
        """Whether the holding grippers hold the board against gravity.

        Args:
            object_pose: Board pose in ``base``.
            grips: {arm: (object_T_gripper, arm joints (7,))} of each holding gripper.
        """
        w = self.board.weight_wrench(object_pose.rotation)
        arms = list(grips)
        if len(arms) == 1:
            a = arms[0]
            f = -self._single(grips[a][0]) @ w
            return self._in_box(f, 1) and self._efforts_ok(
                a, self.robot.gripper_jacobian(a, grips[a][1]), f
            )
        W, P = self._pair([grips[a][0] for a in arms])
        mid = self._mid2
        f = mid - P @ (w + W @ mid)
        Js: list[np.ndarray] = []
        if self._in_box(f, 2):
            Js = [self.robot.gripper_jacobian(a, grips[a][1]) for a in arms]
            if all(
                self._efforts_ok(a, J, f[6 * i : 6 * i + 6])
                for i, (J, a) in enumerate(zip(Js, arms, strict=True))
            ):
                return True
        Js = Js or [self.robot.gripper_jacobian(a, grips[a][1]) for a in arms]
        eff = [self.robot.arms[a].effort for a in arms]
        gl = [Grip(grips[a][0], J, e) for a, J, e in zip(arms, Js, eff, strict=True)]
        if self.reference:
            return is_stable_linprog(gl, w, self.box)
        return bool(ConfigurationCheck(gl, self.box, lp_only=True).lp(w))

    def _in_box(self, f: np.ndarray, k: int) -> bool:
        """Whether the wrenches f (6k,) of k grips lie in their boxes (tolerance included)."""
        return all(lo <= x <= hi for x, (lo, hi) in zip(f.tolist(), self._ranges[k], strict=True))

    def _efforts_ok(self, arm: str, J: np.ndarray, f: np.ndarray) -> bool:
        """Whether the arm's joint torques Jᵀ f for its gripper wrench f (6,) are within its
        effort limits (tolerance included); J (6, 7) is its gripper Jacobian."""
        return all(
            abs(t) <= e for t, e in zip((J.T @ f).tolist(), self._effort_tol[arm], strict=True)
        )

    def states(self, configs: list[list[Grip]]) -> StateChecks:
        """The verdicts of many states of the same grasps, vectorised (:class:`StateChecks`).

        Args:
            configs: Per state, its grips (one or two, the same grasps at every state).
        """
        return StateChecks(self, configs)

    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        """Verdicts of every configuration against every wrench, by :meth:`stable`'s algorithm.

        Any wrench, not only the board's weight: the closed form and the certificate do not
        depend on what the wrench is. The grips' Jacobians and effort limits are used (not
        the robot's), and the board's weight is not added (the wrenches include it; for the
        regrasp planner's check they are :meth:`Board.weight_wrench` alone).

        Args:
            configs: n configurations of one or two grips.
            wrenches: Shape (m, 6) [N, N·m], object frame about its origin, weight included.

        Returns:
            Shape (n, m) bool.
        """
        cs, w = self._prepare(configs, wrenches)
        out = np.zeros((len(cs), len(w)), dtype=bool)
        for i, c in enumerate(cs):
            for j, x in enumerate(w):
                out[i, j] = self._holds(c, x)
        return out

    def _holds(self, grips: tuple[Grip, ...], w: np.ndarray) -> bool:
        """:meth:`stable` for given grips against one wrench (weight included). Shape (6,)."""
        tol = 1e-9
        if len(grips) == 1:
            g = grips[0]
            f = -self._single(g.grasp) @ w
            return bool(
                np.all(f >= self._lo - tol)
                and np.all(f <= self._hi + tol)
                and np.all(np.abs(g.jacobian.T @ f) <= g.effort + tol)
            )
        n = len(grips)
        W, P = self._pair([g.grasp for g in grips])
        mid = np.tile((self._hi + self._lo) / 2, n)
        f = mid - P @ (w + W @ mid)
        lo, hi = np.tile(self._lo, n), np.tile(self._hi, n)
        if (
            np.all(f >= lo - tol)
            and np.all(f <= hi + tol)
            and all(
                np.all(np.abs(g.jacobian.T @ f[6 * i : 6 * i + 6]) <= g.effort + tol)
                for i, g in enumerate(grips)
            )
        ):
            return True
        if self.reference:
            return is_stable_linprog(list(grips), w, self.box)
        return bool(ConfigurationCheck(list(grips), self.box, lp_only=True).lp(w))


class StateChecks:
    """Eq. 1 for the grips of n states of one segment, against wrenches that change.

    The grasps are the same at every state; the Jacobians are each state's (a held
    segment of a trajectory, for its time parameterisation). :meth:`holds` runs
    :meth:`GravityStability.check`'s algorithm vectorised over the states (the closed form
    of one grip; the box-weighted least-norm certificate of two, then the exact LP of the
    states it leaves open, each state's LP model kept warm for the next wrenches).

    Args:
        stab: The gravity check (box, the grasp pair's factorisation, ``reference``).
        configs: Per state, its grips (one or two :class:`Grip`, the same grasps at every state).
    """

    def __init__(self, stab: GravityStability, configs: list[list[Grip]]) -> None:
        self.stab = stab
        self.configs = configs
        self.k = len(configs[0]) if configs else 0
        # Jᵀ per state and grip, shape (n, k, 7, 6); effort limits (k, 7)
        self.JT = np.array([[g.jacobian.T for g in c] for c in configs]).reshape(
            len(configs), self.k, 7, 6
        )
        self.effort = np.array([g.effort for g in configs[0]]) if configs else np.zeros((0, 7))
        self._lp: dict[int, ConfigurationCheck] = {}

    def holds(self, wrenches: np.ndarray) -> np.ndarray:
        """Verdicts of the n states against their wrenches. Shape (n, 6) -> (n,) bool."""
        w = np.asarray(wrenches, dtype=float).reshape(len(self.configs), 6)
        if not self.configs:
            return np.zeros(0, dtype=bool)
        st, tol = self.stab, 1e-9
        lo, hi = st._bounds[self.k]
        grasps = [g.grasp for g in self.configs[0]]
        if self.k == 1:
            f = -w @ st._single(grasps[0]).T
        else:
            W, P = st._pair(grasps)
            f = st._mid2 - (w + W @ st._mid2) @ P.T
        ok = np.all((f >= lo) & (f <= hi), axis=1)
        tau = np.einsum("nkij,nkj->nki", self.JT, f.reshape(len(w), self.k, 6))
        ok &= np.all(np.abs(tau) <= self.effort + tol, axis=(1, 2))
        if self.k == 1:  # the closed form is exact
            return ok
        for i in np.flatnonzero(~ok):
            ok[i] = self._exact(i, w[i])
        return ok

    def _exact(self, i: int, w: np.ndarray) -> bool:
        grips = list(self.configs[i])
        if self.stab.reference:
            return bool(is_stable_linprog(grips, w, self.stab.box))
        c = self._lp.get(i)
        if c is None:
            c = self._lp[i] = ConfigurationCheck(grips, self.stab.box, lp_only=True)
        return bool(c.lp(w))
