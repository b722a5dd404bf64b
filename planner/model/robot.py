"""The Baxter model: both 7-DOF arms, gripper frames, limits, collision model.

The model is the URDF shipped by the PyPI package ``example-robot-data``,
loaded with pinocchio. Each arm is also available as a reduced 7-DOF model
(every other joint locked at zero) so that forward kinematics and Jacobians of
one arm cost one small chain.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

log = logging.getLogger(__name__)

ARMS: tuple[str, str] = ("left", "right")
ARM_JOINTS: dict[str, tuple[str, ...]] = {
    arm: tuple(f"{arm}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")) for arm in ARMS
}
GRIPPER_FRAME: dict[str, str] = {"left": "left_gripper", "right": "right_gripper"}


def share_dir() -> Path:
    """The ``share`` folder that holds ``example-robot-data/robots`` (a cmeel prefix)."""
    import site
    import sys

    roots = [*sys.path, *site.getsitepackages(), site.getusersitepackages(), sys.prefix]
    for p in roots:
        for c in (Path(p) / "cmeel.prefix" / "share", Path(p) / "share"):
            if (c / "example-robot-data" / "robots" / "baxter_description").is_dir():
                return c
    raise FileNotFoundError(
        "example-robot-data's baxter_description was not found; pip install example-robot-data"
    )


def baxter_paths() -> tuple[Path, Path, Path]:
    """Paths of (share folder, URDF, SRDF) of the Baxter model."""
    share = share_dir()
    root = share / "example-robot-data" / "robots" / "baxter_description"
    return share, root / "urdf" / "baxter.urdf", root / "srdf" / "baxter_manipulation.srdf"


@dataclass(frozen=True)
class ArmModel:
    """One reduced 7-DOF arm.

    Attributes:
        name: ``left`` or ``right``.
        model: Reduced pinocchio model (7 joints).
        gripper_frame_id: Frame id of the gripper frame in ``model``.
        joint_names: The 7 joint names in order.
        lower: Joint lower limits. Shape (7,) [rad].
        upper: Joint upper limits. Shape (7,) [rad].
        effort: Joint effort limits. Shape (7,) [N·m].
    """

    name: str
    model: pin.Model
    gripper_frame_id: int
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    effort: np.ndarray


class Baxter:
    """The bimanual Baxter with per-arm reduced models and the full model.

    Use :func:`load_baxter` to get the shared instance.
    """

    def __init__(self) -> None:
        share, urdf, srdf = baxter_paths()
        self.urdf_path = urdf
        self.srdf_path = srdf
        self.share = share
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.arms: dict[str, ArmModel] = {}
        for arm in ARMS:
            keep = set(ARM_JOINTS[arm])
            lock = [self.model.getJointId(n) for n in self.model.names[1:] if n not in keep]
            red = pin.buildReducedModel(self.model, lock, pin.neutral(self.model))
            names = tuple(red.names[1:])
            assert names == ARM_JOINTS[arm], names
            self.arms[arm] = ArmModel(
                name=arm,
                model=red,
                gripper_frame_id=red.getFrameId(GRIPPER_FRAME[arm]),
                joint_names=names,
                lower=np.array(red.lowerPositionLimit, dtype=float),
                upper=np.array(red.upperPositionLimit, dtype=float),
                effort=np.array(red.effortLimit, dtype=float),
            )
        self._data = {arm: self.arms[arm].model.createData() for arm in ARMS}

    def gripper_pose(self, arm: str, q: np.ndarray) -> pin.SE3:
        """Pose of the arm's gripper frame in ``base`` for arm joints ``q`` (7,) [rad]."""
        a = self.arms[arm]
        d = self._data[arm]
        pin.framesForwardKinematics(a.model, d, np.asarray(q, dtype=float))
        return pin.SE3(d.oMf[a.gripper_frame_id])

    def gripper_jacobian(self, arm: str, q: np.ndarray) -> np.ndarray:
        """Jacobian of the gripper frame, expressed in the gripper frame (pinocchio LOCAL).

        Maps joint velocities [rad/s] to the gripper twist [v; ω] in its own frame,
        so joint torques for a gripper wrench f (gripper frame) are ``J.T @ f``.

        Returns:
            Shape (6, 7).
        """
        a = self.arms[arm]
        d = self._data[arm]
        q = np.asarray(q, dtype=float)
        pin.computeJointJacobians(a.model, d, q)
        pin.updateFramePlacements(a.model, d)
        return np.array(pin.getFrameJacobian(a.model, d, a.gripper_frame_id, pin.LOCAL))

    def full_configuration(self, joints: dict[str, float]) -> np.ndarray:
        """Full-model configuration (nq,) from a {joint_name: angle} mapping (others zero)."""
        q = pin.neutral(self.model)
        for name, val in joints.items():
            jid = self.model.getJointId(name)
            if jid >= self.model.njoints:
                raise KeyError(name)
            q[self.model.joints[jid].idx_q] = float(val)
        return q


@functools.lru_cache(maxsize=1)
def load_baxter() -> Baxter:
    """The Baxter model, loaded once per process."""
    log.debug("loading Baxter from %s", baxter_paths()[1])
    return Baxter()
