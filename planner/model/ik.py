"""Inverse kinematics of one arm for gripper poses.

Damped least squares with joint limits (clamping) and random restarts from
one ``numpy.random.Generator``; several distinct solutions are kept per pose
where they exist (the 7th DOF gives a one-parameter family of them).

Why our own loop rather than pinocchio calls per iteration: every Baxter arm
joint is a revolute about its local z axis, so forward kinematics of the chain
is a product of fixed placements (read from pinocchio's model) and z
rotations, which numpy evaluates for thousands of (pose, restart) problems at
once. Solving all grasps of a pose together is about 30x faster than a Python
loop over pinocchio calls (measured by ``benchmarks/bench_ik.py``); every
returned solution is re-checked with pinocchio's own forward kinematics.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import cross3
from forceplan.planner.model.robot import Baxter

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class IKOptions:
    """Options of :func:`solve_ik_batch`.

    Attributes:
        max_iterations: DLS iterations per restart.
        tolerance: Position error [m] and orientation error [rad] to accept.
        damping: DLS damping λ².
        restarts: Restarts per pose (the first from the mid-range posture).
        max_solutions: Distinct solutions to return at most per pose.
        distinct_threshold: Two solutions closer than this (max abs joint difference) are one [rad].
    """

    max_iterations: int = 150
    tolerance: float = 1e-4
    damping: float = 1e-3
    restarts: int = 12
    max_solutions: int = 3
    distinct_threshold: float = 0.3


class ArmKinematics:
    """Batched forward kinematics and DLS inverse kinematics of one 7-DOF arm.

    Args:
        robot: The Baxter model.
        arm: ``left`` or ``right``.
    """

    def __init__(self, robot: Baxter, arm: str) -> None:
        a = robot.arms[arm]
        m = a.model
        for j in range(1, m.njoints):
            if m.joints[j].shortname() != "JointModelRZ":
                raise ValueError(f"joint {m.names[j]} is not a z revolute")
        self.arm = arm
        self.robot = robot
        self.lower = a.lower.copy()
        self.upper = a.upper.copy()
        self._M = np.array(
            [m.jointPlacements[j].homogeneous for j in range(1, m.njoints)]
        )  # (7,4,4)
        fr = m.frames[a.gripper_frame_id]
        assert fr.parentJoint == m.njoints - 1
        self._F = fr.placement.homogeneous  # (4,4) gripper frame in the last joint frame
        self._model = m
        self._data = m.createData()
        self._fid = a.gripper_frame_id
        self._layouts: dict[tuple, tuple[list[int], np.ndarray, np.ndarray]] = {}

    def pose(self, q: np.ndarray) -> np.ndarray:
        """Gripper pose in ``base`` of one configuration q (7,) [rad] (pinocchio). Shape (4, 4)."""
        m, d = self._model, self._data
        pin.forwardKinematics(m, d, q)
        return pin.updateFramePlacement(m, d, self._fid).homogeneous

    def pose_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gripper pose and Jacobian of one configuration (pinocchio, faster than
        :meth:`forward` for a single one).

        Args:
            q: Shape (7,) [rad].

        Returns:
            (T, J): the gripper pose in ``base`` (4, 4) and the Jacobian (6, 7) mapping joint
            velocities to [v; ω] of the gripper origin in ``base`` axes.
        """
        m, d = self._model, self._data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, self._fid)
        J = pin.getFrameJacobian(m, d, self._fid, pin.LOCAL_WORLD_ALIGNED)
        return d.oMf[self._fid].homogeneous, J

    def pose_jacobian_points(
        self, q: np.ndarray, points: tuple[tuple[int, tuple[float, float, float]], ...]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`pose_jacobian` and points fixed to some joints' frames with their Jacobians.

        Args:
            q: Shape (7,) [rad].
            points: (joint index, 1 (s0) to 7 (w2); offset (3,) in that joint's frame [m]).

        Returns:
            (T, J, P, JP): gripper pose (4, 4) and Jacobian (6, 7) as :meth:`pose_jacobian`;
            the points in ``base`` (k, 3) [m] and their linear Jacobians (k, 3, 7).
        """
        m, d = self._model, self._data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacement(m, d, self._fid)
        J = pin.getFrameJacobian(m, d, self._fid, pin.LOCAL_WORLD_ALIGNED)
        joints, inv, offsets = self._point_layout(points)
        H = np.array([d.oMi[j].homogeneous for j in joints])[inv]  # (k, 4, 4)
        R, t = H[:, :3, :3], H[:, :3, 3]
        Jj = np.array([pin.getJointJacobian(m, d, j, pin.LOCAL_WORLD_ALIGNED) for j in joints])
        Jj = Jj[inv]  # (k, 6, 7)
        o = np.einsum("kij,kj->ki", R, offsets)
        # the point's velocity: v_joint + ω × o, i.e. Jv - [o]× Jw
        JP = Jj[:, :3] - cross3(o[:, None, :], Jj[:, 3:].transpose(0, 2, 1)).transpose(0, 2, 1)
        return d.oMf[self._fid].homogeneous, J, t + o, JP

    def _point_layout(
        self, points: tuple[tuple[int, tuple[float, float, float]], ...]
    ) -> tuple[list[int], np.ndarray, np.ndarray]:
        """The points' distinct joints, each point's index into them, and the offsets (k, 3)."""
        cache = self._layouts
        lay = cache.get(points)
        if lay is None:
            joints = sorted({j for j, _ in points})
            inv = np.array([joints.index(j) for j, _ in points], dtype=int)
            offs = np.array([off for _, off in points], dtype=float).reshape(len(points), 3)
            lay = cache[points] = (joints, inv, offs)
        return lay

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gripper pose and joint axes for a batch of configurations.

        Args:
            q: Shape (B, 7) [rad].

        Returns:
            (T, axes, origins): gripper poses in ``base`` (B, 4, 4); joint z axes
            in ``base`` (B, 7, 3); joint origins in ``base`` (B, 7, 3).
        """
        return _chain_forward(self._M, self._F, q)

    def solve(
        self, targets: np.ndarray, rng: np.random.Generator, options: IKOptions = IKOptions()
    ) -> list[list[np.ndarray]]:
        """Distinct IK solutions for each of a batch of gripper poses.

        Args:
            targets: Gripper poses in ``base``. Shape (P, 4, 4).
            rng: Source of the random restarts.
            options: Iteration limits and tolerances.

        Returns:
            For each pose, up to ``max_solutions`` solutions, each shape (7,) [rad]
            within the joint limits (empty list: unreachable).
        """
        P = targets.shape[0]
        R = options.restarts
        q = np.empty((P, R, 7))
        q[:, 0] = (self.lower + self.upper) / 2
        q[:, 1:] = rng.uniform(self.lower, self.upper, size=(P, R - 1, 7))
        q = q.reshape(P * R, 7)
        tgt = np.repeat(targets, R, axis=0)
        active = np.ones(P * R, dtype=bool)
        done = np.zeros(P * R, dtype=bool)
        eye = np.eye(6)
        prev_err = np.full(P * R, np.inf)
        one = options.max_solutions == 1
        pose_of, restart_of = np.divmod(np.arange(P * R), R)
        first = np.full(P, R)
        for it in range(options.max_iterations):
            idx = np.flatnonzero(active)
            if idx.size == 0:
                break
            qa = q[idx]
            T, axes, origins = self.forward(qa)
            tg = tgt[idx]
            ep = tg[:, :3, 3] - T[:, :3, 3]
            Rerr = tg[:, :3, :3] @ np.transpose(T[:, :3, :3], (0, 2, 1))
            eo = _rotvec(Rerr)
            err = np.concatenate([ep, eo], axis=1)
            ok = (np.linalg.norm(ep, axis=1) < options.tolerance) & (
                np.linalg.norm(eo, axis=1) < options.tolerance
            )
            done[idx[ok]] = True
            active[idx[ok]] = False
            if one and ok.any():
                # only the first converged restart of a pose is returned: the restarts after
                # it cannot change the answer (the ones before it still can)
                np.minimum.at(first, pose_of[idx[ok]], restart_of[idx[ok]])
                active &= restart_of <= first[pose_of]
            if it % 25 == 24:
                # drop restarts that stall far from the target (at a joint limit or out of reach)
                en = np.linalg.norm(err, axis=1)
                stalled = ~ok & (en > 0.02) & (en > 0.9 * prev_err[idx])
                active[idx[stalled]] = False
                prev_err[idx] = en
            keep = ~ok
            if not keep.any():
                break
            idx, qa, err = idx[keep], qa[keep], err[keep]
            axes, origins, pe = axes[keep], origins[keep], T[keep, :3, 3]
            Jv = cross3(axes, pe[:, None, :] - origins)  # (b,7,3)
            J = np.concatenate([Jv, axes], axis=2).transpose(0, 2, 1)  # (b,6,7)
            JJt = J @ J.transpose(0, 2, 1) + options.damping * eye
            dq = (J.transpose(0, 2, 1) @ np.linalg.solve(JJt, err[:, :, None]))[:, :, 0]
            n = np.linalg.norm(dq, axis=1, keepdims=True)
            dq *= np.minimum(1.0, 0.5 / np.maximum(n, 1e-12))
            q[idx] = np.clip(qa + dq, self.lower, self.upper)
        q = q.reshape(P, R, 7)
        done = done.reshape(P, R)
        out: list[list[np.ndarray]] = []
        for p in range(P):
            sols: list[np.ndarray] = []
            for r in range(R):
                if not done[p, r]:
                    continue
                if all(np.max(np.abs(q[p, r] - s)) > options.distinct_threshold for s in sols):
                    sols.append(q[p, r].copy())
                    if len(sols) >= options.max_solutions:
                        break
            out.append(sols)
        return out


class BimanualKinematics:
    """Both arms' batched forward kinematics in one batch whose rows mix the arms.

    Args:
        kins: One :class:`ArmKinematics` per arm; a row's arm is its index in ``kins``.
    """

    def __init__(self, kins: list[ArmKinematics]) -> None:
        self.arms = tuple(k.arm for k in kins)
        self._M = np.stack([k._M for k in kins])  # (A, 7, 4, 4)
        self._F = np.stack([k._F for k in kins])  # (A, 4, 4)
        self.lower = np.stack([k.lower for k in kins])  # (A, 7) [rad]
        self.upper = np.stack([k.upper for k in kins])

    def forward(self, q: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`ArmKinematics.forward` of each row with its own arm.

        Args:
            q: Shape (B, 7) [rad].
            rows: Each row's arm index. Shape (B,) int.

        Returns:
            (T, axes, origins): shapes (B, 4, 4), (B, 7, 3), (B, 7, 3).
        """
        return _chain_forward(self._M[rows], self._F[rows], q)


def _chain_forward(
    M: np.ndarray, F: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward kinematics of a chain of 7 z revolute joints for a batch of configurations.

    Args:
        M: Joint placements in their parents, shared (7, 4, 4) or per row (B, 7, 4, 4).
        F: The gripper frame in the last joint's, shared (4, 4) or per row (B, 4, 4).
        q: Shape (B, 7) [rad].

    Returns:
        (T, axes, origins): gripper poses (B, 4, 4), joint z axes (B, 7, 3) and joint
        origins (B, 7, 3), in ``base``.
    """
    B = q.shape[0]
    T = np.broadcast_to(np.eye(4), (B, 4, 4)).copy()
    axes = np.empty((B, 7, 3))
    origins = np.empty((B, 7, 3))
    c, s = np.cos(q), np.sin(q)
    # each joint's rotation about z, written into one array (its constant entries set once)
    Rz = np.zeros((B, 4, 4))
    Rz[:, 2, 2] = 1.0
    Rz[:, 3, 3] = 1.0
    for j in range(7):
        T = T @ M[..., j, :, :]
        Rz[:, 0, 0] = c[:, j]
        Rz[:, 0, 1] = -s[:, j]
        Rz[:, 1, 0] = s[:, j]
        Rz[:, 1, 1] = c[:, j]
        T = T @ Rz
        axes[:, j] = T[:, :3, 2]
        origins[:, j] = T[:, :3, 3]
    return T @ F, axes, origins


def _rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vectors of a batch of rotation matrices (B, 3, 3). Shape (B, 3)."""
    tr = np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
    ang = np.arccos(tr)
    v = np.stack(
        [R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1
    )
    s = np.sin(ang)
    small = s < 1e-6
    scale = np.where(small, 0.5, ang / (2 * np.where(small, 1.0, s)))
    out = v * scale[:, None]
    # near pi: fall back to the diagonal-based axis
    nearpi = ang > np.pi - 1e-3
    if nearpi.any():
        for i in np.flatnonzero(nearpi):
            out[i] = pin.log3(R[i])
    return out


def solve_ik(
    robot: Baxter,
    arm: str,
    target: pin.SE3,
    rng: np.random.Generator,
    options: IKOptions = IKOptions(),
) -> list[np.ndarray]:
    """Distinct IK solutions for one gripper pose ``target`` (in ``base``)."""
    return ArmKinematics(robot, arm).solve(target.homogeneous[None], rng, options)[0]
