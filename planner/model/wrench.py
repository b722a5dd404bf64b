"""The grasp wrench space of one gripper (Sec. III-B, IV) and the grasp matrix."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from forceplan.planner.model.geometry import wrench_adjoint


@dataclass(frozen=True)
class WrenchBox:
    """Axis-aligned box on the wrench a gripper exerts on the object, gripper frame.

    Order [Fx, Fy, Fz, Mx, My, Mz] in N and N·m. Gripper z points from the palm
    into the object, so when a load pushes the object into the palm the gripper
    pushes back along +z, which the palm bears up to ``palm_push``; along -z
    (the load pulls the object out of the fingers) only friction holds, up to
    ``limits[2]``.

    The project's box is configs/defaults.yaml ``wrench_box``
    (``forceplan.planner.config.load_defaults().wrench_box``).

    Attributes:
        limits: Symmetric limits [Px, Py, Pz, Rx, Ry, Rz]. Shape (6,).
        palm_push: Upper limit of Fz [N].
    """

    limits: tuple[float, float, float, float, float, float]
    palm_push: float

    @property
    def lower(self) -> np.ndarray:
        """Shape (6,)."""
        return -np.asarray(self.limits, dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Shape (6,)."""
        u = np.asarray(self.limits, dtype=float).copy()
        u[2] = self.palm_push
        return u


def grasp_matrix(grasps_in_object: list[pin.SE3]) -> np.ndarray:
    """W: maps stacked gripper wrenches (each in its gripper frame) to the object wrench.

    Args:
        grasps_in_object: object_T_gripper of each holding gripper.

    Returns:
        Shape (6, 6k), the object-frame wrench about the object origin.
    """
    return np.hstack([wrench_adjoint(T) for T in grasps_in_object])
