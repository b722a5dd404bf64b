"""The object: a box board or a disc board, with its grasp candidates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.model.geometry import pose_to_se3

GRAVITY = 9.81  # [m/s^2] along -z of `base`


@dataclass(frozen=True)
class Board:
    """A board; its frame sits at the centre, z along the board normal.

    Attributes:
        shape: ``box`` or ``disc``.
        size: box: (x, y, thickness); disc: (radius, thickness) [m].
        mass: [kg].
        com: Centre of mass in the object frame. Shape (3,) [m].
    """

    shape: str
    size: tuple[float, ...]
    mass: float
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def thickness(self) -> float:
        return float(self.size[-1])

    def contains(self, point: np.ndarray, tol: float = 1e-6) -> bool:
        """Whether an object-frame point (3,) [m] lies on or in the board."""
        p = np.asarray(point, dtype=float)
        if abs(p[2]) > self.thickness / 2 + tol:
            return False
        if self.shape == "box":
            return abs(p[0]) <= self.size[0] / 2 + tol and abs(p[1]) <= self.size[1] / 2 + tol
        return float(np.hypot(p[0], p[1])) <= self.size[0] + tol

    def inset(self, point_xy: np.ndarray, margin: float) -> bool:
        """Whether a planar point (2,) is at least ``margin`` [m] inside the edge."""
        x, y = float(point_xy[0]), float(point_xy[1])
        if self.shape == "box":
            return abs(x) <= self.size[0] / 2 - margin and abs(y) <= self.size[1] / 2 - margin
        return float(np.hypot(x, y)) <= self.size[0] - margin

    def gravity_wrench(self, pose: np.ndarray) -> np.ndarray:
        """The weight as a wrench [F; M] in the object frame about its origin.

        Args:
            pose: Object pose in ``base`` [x y z qx qy qz qw].

        Returns:
            Shape (6,) [N, N·m].
        """
        return self.weight_wrench(pose_to_se3(pose).rotation)

    def weight_wrench(self, rotation: np.ndarray) -> np.ndarray:
        """:meth:`gravity_wrench` from the board's orientation alone (the position does not
        matter), written out for the planner's inner loops.

        Args:
            rotation: Object orientation in ``base``. Shape (3, 3).

        Returns:
            Shape (6,) [N, N·m].
        """
        fx, fy, fz = rotation[2] * (-self.mass * GRAVITY)  # R.T @ [0, 0, -m g]
        cx, cy, cz = self.com
        return np.array([fx, fy, fz, cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx])

    def edge_points(self, spacing: float, corner_margin: float) -> tuple[np.ndarray, np.ndarray]:
        """Grasp points on the edge at mid-thickness with their inward normals.

        Box: along each of the 4 sides, ``spacing`` apart, at least
        ``corner_margin`` from the corners. Disc: along the rim, ``spacing`` apart
        (arc length).

        Returns:
            (points, inward) each of shape (k, 3).
        """
        pts: list[np.ndarray] = []
        nrm: list[np.ndarray] = []
        if self.shape == "box":
            hx, hy = self.size[0] / 2, self.size[1] / 2
            sides = [  # (start, direction, length, inward normal)
                (np.array([-hx, -hy]), np.array([1.0, 0.0]), 2 * hx, np.array([0.0, 1.0])),
                (np.array([hx, -hy]), np.array([0.0, 1.0]), 2 * hy, np.array([-1.0, 0.0])),
                (np.array([hx, hy]), np.array([-1.0, 0.0]), 2 * hx, np.array([0.0, -1.0])),
                (np.array([-hx, hy]), np.array([0.0, -1.0]), 2 * hy, np.array([1.0, 0.0])),
            ]
            for start, d, length, n in sides:
                usable = length - 2 * corner_margin
                if usable < 0:
                    continue
                k = int(np.floor(usable / spacing + 1e-9)) + 1
                offset = corner_margin + (usable - (k - 1) * spacing) / 2
                for i in range(k):
                    p = start + d * (offset + i * spacing)
                    pts.append(np.array([p[0], p[1], 0.0]))
                    nrm.append(np.array([n[0], n[1], 0.0]))
        elif self.shape == "disc":
            r = self.size[0]
            k = max(3, int(np.floor(2 * np.pi * r / spacing + 1e-9)))
            for i in range(k):
                a = 2 * np.pi * i / k
                pts.append(np.array([r * np.cos(a), r * np.sin(a), 0.0]))
                nrm.append(np.array([-np.cos(a), -np.sin(a), 0.0]))
        else:  # pragma: no cover - validated at the edge
            raise ValueError(f"unknown shape {self.shape}")
        return np.array(pts), np.array(nrm)
