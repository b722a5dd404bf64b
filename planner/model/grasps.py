"""Grasp candidates on the board's edge."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceplan.planner.model.board import Board


@dataclass(frozen=True)
class Grasp:
    """One gripper pose on the object.

    Attributes:
        index: Index in its :class:`GraspSet`.
        point_index: Index of the edge point (two grasps at one point differ by flip/yaw).
        position: Gripper origin in the object frame. Shape (3,) [m].
        rotation: Gripper orientation in the object frame (columns x, y, z). Shape (3, 3).
        flip: +1 if gripper y is along the board normal, -1 if against it.
        yaw: Approach yaw within the board plane about gripper y [rad].
    """

    index: int
    point_index: int
    position: np.ndarray
    rotation: np.ndarray
    flip: int
    yaw: float

    @property
    def se3(self) -> pin.SE3:
        """Object-frame pose of the gripper frame, object_T_gripper."""
        return pin.SE3(self.rotation, self.position)


def grasp_rotation(inward: np.ndarray, flip: int, yaw: float) -> np.ndarray:
    """Gripper orientation for an edge point: z into the board, y = flip · board normal.

    Args:
        inward: Inward normal of the edge in the board plane. Shape (3,).
        flip: +1 or -1.
        yaw: Rotation of the approach about gripper y [rad].

    Returns:
        Rotation matrix with columns (x, y, z). Shape (3, 3).
    """
    f = float(flip)
    y = np.array([0.0, 0.0, f])
    n = np.asarray(inward, dtype=float) / np.linalg.norm(inward)
    # rotate the approach about the gripper y axis by yaw (right-hand rule about y);
    # y × v = f·(-v_1, v_0, 0) for y = (0, 0, f), written out (np.cross costs more than
    # the whole grasp set's other work)
    c, s = np.cos(yaw), np.sin(yaw)
    z = c * n + s * f * np.array([-n[1], n[0], 0.0])
    x = f * np.array([-z[1], z[0], 0.0])
    return np.column_stack([x, y, z])


class GraspSet:
    """All grasp candidates of a board: edge points × flips × yaws.

    Attributes:
        grasps: The candidates, indexed by ``Grasp.index``.
        points: Edge points. Shape (k, 3) [m].
    """

    def __init__(
        self,
        board: Board,
        spacing: float,
        corner_margin: float,
        yaws_deg: tuple[float, ...],
        flips: tuple[int, ...],
        min_separation: float,
    ) -> None:
        self.board = board
        self.min_separation = float(min_separation)
        pts, inward = board.edge_points(spacing, corner_margin)
        self.points = pts
        grasps: list[Grasp] = []
        for pi, (p, n) in enumerate(zip(pts, inward, strict=True)):
            for flip in flips:
                for yd in yaws_deg:
                    R = grasp_rotation(n, int(flip), np.deg2rad(yd))
                    grasps.append(
                        Grasp(len(grasps), pi, p.copy(), R, int(flip), float(np.deg2rad(yd)))
                    )
        self.grasps = grasps
        self.point_of = np.array([g.point_index for g in grasps], dtype=int)
        d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
        self._point_ok = d >= self.min_separation

    def __len__(self) -> int:
        return len(self.grasps)

    def compatible(self, left: int, right: int) -> bool:
        """Whether two grasps may be held at once (points far enough apart)."""
        return bool(self._point_ok[self.point_of[left], self.point_of[right]])

    def find(self, position: np.ndarray, rotation: np.ndarray, tol: float = 1e-6) -> int | None:
        """Index of the grasp with this object-frame pose, or None."""
        for g in self.grasps:
            if np.allclose(g.position, position, atol=tol) and np.allclose(
                g.rotation, rotation, atol=1e-5
            ):
                return g.index
        return None
