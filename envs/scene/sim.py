"""Physics check of a configuration's stability in MuJoCo (the paper's virtual joints).

Each holding gripper is tied to the board through six *virtual joints* in the
gripper frame (slides along x, y, z, then hinges about x, y, z) and a weld.
Each virtual joint transmits at most its side of the grasp wrench box
(:class:`forceplan.planner.model.wrench.WrenchBox`): the joints are rigid-plastic, a MuJoCo
``frictionloss`` equal to the symmetric limit (|Fx| <= 13 N, |Fy| <= 40 N,
|Fz| <= 13 N, |Mx| <= 0.3, |My| <= 0.05, |Mz| <= 0.1 N·m); the palm, which
bears up to 100 N when the load pushes the board into it (+z of the gripper's
wrench on the board), adds a one-sided position servo on the z slide with
``forcerange = [0, palm_push - 13]``. A grip slips when its load leaves the
box.

The arm joints are torque-limited to the URDF effort (50 N·m s0..e1, 15 N·m
w0..w2). By default (``SimOptions.arm="friction"``) they are rigid-plastic
like the virtual joints (frictionloss = effort): rigid until the load needs
more than the effort, which is exactly the LP's model. ``arm="servo"`` uses
position servos with ``forcerange = ±effort`` instead; their compliance
decides how a two-handed load is shared, which the LP leaves free, so near
the boundary some LP-stable pairs slip 1 cm before the load redistributes
(measured: 92.5% agreement on 40 pairs against 97.5% rigid-plastic).
The robot's own weight is compensated (the LP of Eq. 1 bounds ``Jᵀ f`` only);
the board has its mass and gravity, and each task force acts at its point,
fixed in the object frame, through ``xfrc_applied``.

Verdict (the paper's failure criterion): the board stays within
``max_translation`` (1 cm) and ``max_rotation_deg`` (5°) of its start over
``horizon`` seconds.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from forceplan.envs.scene.model import (
    BOARD_BODY,
    SceneOptions,
    build_spec,
    grip_body,
    grip_weld,
    set_board_pose,
    set_joint_positions,
    virtual_joints,
)
from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.model.robot import ARM_JOINTS, ARMS, load_baxter
from forceplan.planner.model.wrench import WrenchBox

log = logging.getLogger(__name__)

#: solimp of the frictionloss constraints: impedance 0.9999 (nearly hard).
_SOLIMP_FRICTION = (0.9999, 0.9999, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class TaskForce:
    """An external force on the board, fixed in the object frame.

    Attributes:
        point: Application point, object frame. Shape (3,) [m].
        force: Force vector, object frame. Shape (3,) [N].
        torque: Pure torque, object frame. Shape (3,) [N·m].
    """

    point: tuple[float, float, float]
    force: tuple[float, float, float]
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @staticmethod
    def from_dict(d: dict) -> TaskForce:
        """From a task-file force ``{point, force[, torque]}``."""
        t = d.get("torque") or (0.0, 0.0, 0.0)
        return TaskForce(
            tuple(map(float, d["point"])), tuple(map(float, d["force"])), tuple(map(float, t))
        )


def _default_box() -> WrenchBox:
    """The configs' grasp wrench box (configs/defaults.yaml ``wrench_box``)."""
    from forceplan.planner.config import load_defaults

    return load_defaults().wrench_box


@dataclass(frozen=True)
class SimOptions:
    """Options of :func:`simulate_configuration`.

    Attributes:
        horizon: Simulated time [s].
        max_translation: Failure threshold on the board origin's displacement [m].
        max_rotation_deg: Failure threshold on the board's rotation [deg].
        arm: ``servo`` (position servos, torque-limited to the URDF effort) or
            ``friction`` (rigid-plastic joints, frictionloss = effort).
        arm_kp: Servo stiffness [N·m/rad].
        arm_kv: Servo damping [N·m·s/rad].
        palm_kp: Stiffness of the palm servo on the z slide [N/m].
        palm_kv: Its damping [N·s/m].
        slide_armature: Inertia added to each virtual slide [kg]; with the
            soft frictionloss constraint a held grip creeps at about
            1e-4 · load / (armature · b) (b = 2 / friction_timeconst), so this
            keeps creep far below the thresholds while slips stay fast.
        hinge_armature: Inertia added to each virtual hinge [kg·m²].
        friction_timeconst: solref time constant of the frictionloss constraints [s].
        box: Grasp wrench box.
        timestep: Integration step [s].
        stop_early: Stop as soon as a threshold is crossed.
        ramp: Task forces grow linearly from 0 over this time [s] (a drill or a
            cut builds up; a step load would add an impact the LP does not model).
    """

    horizon: float = 2.0
    max_translation: float = 0.01
    max_rotation_deg: float = 5.0
    arm: str = "friction"
    arm_kp: float = 4000.0
    arm_kv: float = 60.0
    palm_kp: float = 2.0e4
    palm_kv: float = 60.0
    slide_armature: float = 0.2
    hinge_armature: float = 0.01
    friction_timeconst: float = 0.004
    box: WrenchBox = field(default_factory=lambda: _default_box())
    timestep: float = 0.001
    stop_early: bool = True
    ramp: float = 0.5


@dataclass(frozen=True)
class SimResult:
    """Verdict of one simulated configuration under one load.

    Attributes:
        stable: The board stayed within both thresholds for the whole horizon.
        max_displacement: Largest displacement of the board origin [m].
        max_rotation_deg: Largest rotation of the board from its start [deg].
        time: Simulated time [s] (shorter than the horizon when stopped early).
    """

    stable: bool
    max_displacement: float
    max_rotation_deg: float
    time: float


def _board_inertia(board: Board) -> np.ndarray:
    m = board.mass
    if board.shape == "box":
        x, y, t = board.size
        return m / 12.0 * np.array([y * y + t * t, x * x + t * t, x * x + y * y])
    r, t = board.size
    return np.array([m / 12 * (3 * r * r + t * t), m / 12 * (3 * r * r + t * t), m * r * r / 2])


class _SimModel:
    """A compiled simulation model (actuators and joint limits set) and its ids."""

    def __init__(self, scene: SceneOptions, opts: SimOptions) -> None:
        spec = build_spec(scene)
        spec.option.timestep = opts.timestep
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        robot = load_baxter()
        box = opts.box
        limits = np.asarray(box.limits, dtype=float)
        for arm in ARMS:
            effort = robot.arms[arm].effort
            for name, tau in zip(ARM_JOINTS[arm], effort, strict=True):
                j = spec.joint(name)
                j.armature = 0.01
                if opts.arm == "friction":
                    j.frictionloss = float(tau)
                    j.solimp_friction = np.array(_SOLIMP_FRICTION)
                    j.solref_friction = np.array([opts.friction_timeconst, 1.0])
                elif opts.arm == "servo":
                    spec.add_actuator(
                        name=f"{name}_servo",
                        target=name,
                        trntype=mujoco.mjtTrn.mjTRN_JOINT,
                        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                        gainprm=[opts.arm_kp] + [0] * 9,
                        biasprm=[0, -opts.arm_kp, -opts.arm_kv] + [0] * 7,
                        forcelimited=True,
                        forcerange=[-float(tau), float(tau)],
                    )
                else:
                    raise ValueError(f"unknown arm model {opts.arm!r}")
            names = virtual_joints(arm)
            for i, name in enumerate(names):
                j = spec.joint(name)
                j.frictionloss = float(limits[i])
                j.armature = opts.slide_armature if i < 3 else opts.hinge_armature
                j.solimp_friction = np.array(_SOLIMP_FRICTION)
                j.solref_friction = np.array([opts.friction_timeconst, 1.0])
            spec.add_actuator(
                name=f"{arm}_palm",
                target=names[2],
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                gainprm=[opts.palm_kp] + [0] * 9,
                biasprm=[0, -opts.palm_kp, -opts.palm_kv] + [0] * 7,
                forcelimited=True,
                forcerange=[0.0, max(0.0, float(box.upper[2] - limits[2]))],
            )
        self.model = spec.compile()
        m = self.model
        self.board_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BOARD_BODY)
        self.grip_id = {
            a: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, grip_body(a)) for a in ARMS
        }
        self.weld_id = {
            a: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, grip_weld(a)) for a in ARMS
        }
        self.arm_actuators = {
            a: [
                mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_servo")
                for n in ARM_JOINTS[a]
            ]
            for a in ARMS
        }
        self.arm_qadr = {
            a: [
                int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)])
                for n in ARM_JOINTS[a]
            ]
            for a in ARMS
        }


_SIM_MODELS: dict[tuple[SceneOptions, SimOptions], _SimModel] = {}


def _sim_model(scene: SceneOptions, opts: SimOptions) -> _SimModel:
    key = (scene, opts)
    sm = _SIM_MODELS.get(key)
    if sm is None:
        sm = _SimModel(scene, opts)
        _SIM_MODELS[key] = sm
    return sm


def _rotation_deg(R0: np.ndarray, R: np.ndarray) -> float:
    c = (np.trace(R0.T @ R) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def board_sim_model(board: Board, options: SimOptions):
    """The physics scene of a board (compiled once per geometry and options), with the
    board's mass, centre of mass and inertia set on its body."""
    scene = SceneOptions(
        board_shape=board.shape,
        board_size=tuple(float(s) for s in board.size),
        timestep=options.timestep,
    )
    sm = _sim_model(scene, options)
    m, b = sm.model, sm.board_id
    m.body_mass[b] = board.mass
    m.body_ipos[b] = np.asarray(board.com, dtype=float)
    m.body_iquat[b] = [1, 0, 0, 0]
    m.body_inertia[b] = _board_inertia(board)
    return sm


def simulate_configuration(
    board: Board,
    object_pose: Sequence[float],
    joint_positions: dict[str, float],
    holding: Sequence[str],
    forces: Sequence[TaskForce] = (),
    options: SimOptions = SimOptions(),
) -> SimResult:
    """Replay one configuration under gravity and task forces; did the board stay put?

    The grips are welded to the board where the gripper frames actually are
    (forward kinematics of ``joint_positions``), so a configuration computed by
    IK to 1e-4 starts without a jerk. Arms not in ``holding`` are left free of
    the board (their servos hold them still).

    Args:
        board: The object (shape, size, mass, centre of mass).
        object_pose: Board pose in ``base`` [x y z qx qy qz qw].
        joint_positions: Arm joint angles {name: rad}; missing joints are 0.
        holding: Arms gripping the board: ``("left",)``, ``("right",)`` or both.
        forces: Task forces applied together (all at once) besides gravity.
        options: Horizon, thresholds, servo gains, wrench box.

    Returns:
        The verdict with the largest displacement [m] and rotation [deg] seen.

    Raises:
        ValueError: No holding arm, or an unknown arm or joint name.
    """
    holding = tuple(holding)
    if not holding or any(a not in ARMS for a in holding):
        raise ValueError(f"holding must name 'left' and/or 'right', got {holding!r}")
    sm = board_sim_model(board, options)
    m = sm.model
    b = sm.board_id
    d = mujoco.MjData(m)
    set_joint_positions(m, d, joint_positions)
    set_board_pose(m, d, object_pose)
    mujoco.mj_kinematics(m, d)
    # welds at the actual gripper poses: relpose = grip_T_board
    X_board = pin.SE3(d.xmat[b].reshape(3, 3).copy(), d.xpos[b].copy())
    for arm in ARMS:
        e = sm.weld_id[arm]
        g = sm.grip_id[arm]
        X_grip = pin.SE3(d.xmat[g].reshape(3, 3).copy(), d.xpos[g].copy())
        rel = X_grip.inverse() * X_board
        q = pin.Quaternion(rel.rotation)
        m.eq_data[e, 0:3] = 0.0  # anchor: the grip origin
        m.eq_data[e, 3:6] = rel.translation
        m.eq_data[e, 6:10] = [q.w, q.x, q.y, q.z]
        d.eq_active[e] = 1 if arm in holding else 0
    for arm in ARMS:
        for act, adr in zip(sm.arm_actuators[arm], sm.arm_qadr[arm], strict=True):
            if act >= 0:
                d.ctrl[act] = d.qpos[adr]
    mujoco.mj_forward(m, d)
    p0 = d.xpos[b].copy()
    R0 = d.xmat[b].reshape(3, 3).copy()
    pts = np.array([f.point for f in forces], dtype=float).reshape(-1, 3)
    fs = np.array([f.force for f in forces], dtype=float).reshape(-1, 3)
    ts = np.array([f.torque for f in forces], dtype=float).reshape(-1, 3)
    steps = int(round(options.horizon / m.opt.timestep))
    max_d = 0.0
    max_r = 0.0
    for k in range(steps):
        if len(fs):
            scale = min(1.0, (k + 1) * m.opt.timestep / options.ramp) if options.ramp > 0 else 1.0
            R = d.xmat[b].reshape(3, 3)
            fw = scale * fs @ R.T
            pw = d.xpos[b] + pts @ R.T
            d.xfrc_applied[b, :3] = fw.sum(axis=0)
            d.xfrc_applied[b, 3:] = (np.cross(pw - d.xipos[b], fw) + scale * ts @ R.T).sum(axis=0)
        mujoco.mj_step(m, d)
        if not np.all(np.isfinite(d.qpos)):
            log.warning("simulation diverged at t=%.3f s", d.time)
            return SimResult(False, float("inf"), float("inf"), float(d.time))
        max_d = max(max_d, float(np.linalg.norm(d.xpos[b] - p0)))
        max_r = max(max_r, _rotation_deg(R0, d.xmat[b].reshape(3, 3)))
        failed = max_d > options.max_translation or max_r > options.max_rotation_deg
        if failed and options.stop_early:
            break
    stable = max_d <= options.max_translation and max_r <= options.max_rotation_deg
    return SimResult(bool(stable), max_d, max_r, float(d.time))


def object_pose_se3(pose: Sequence[float]) -> pin.SE3:
    """[x y z qx qy qz qw] to SE3 (re-exported for callers of this module)."""
    return pose_to_se3(np.asarray(pose, dtype=float))


__all__ = [
    "SimOptions",
    "SimResult",
    "TaskForce",
    "simulate_configuration",
]
