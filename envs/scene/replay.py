"""Timed regrasps replayed in MuJoCo physics: how far does the board slip in each grip?

The scene is that of :mod:`forceplan.envs.scene.sim` (gravity on, the robot's own weight
compensated, each grip six rigid-plastic virtual joints limited by the grasp wrench box
plus the palm), with the arms under joint position control: servos of stiffness
``arm_kp`` and damping ``arm_kv`` whose torque is clipped to the URDF effort limits. The
reference is, per segment, the cubic spline through the plan's timed waypoints with zero
velocity at both ends (as a ROS joint-trajectory controller interpolates positions with
velocities); the servo target is ``q_ref + (kv / kp) q̇_ref`` so that its damping acts on
the velocity error. Between segments the robot stands still while a gripper opens or
closes: an opening gripper lets go when its segment ends, a closing one takes hold (its
weld is made where the gripper and the board then are) when the next segment starts.

A grip's slip is the displacement of its virtual joints (the board relative to the
gripper frame) since it took hold: translation [m] and rotation angle [deg]. A regrasp is
within the paper's failure rule when every grip stays within 1 cm and 5 degrees
(``max_translation``, ``max_rotation_deg`` of :class:`~forceplan.envs.scene.sim.SimOptions`)
over the trajectory and ``settle`` seconds after it. ``speed`` replays the plan's times
divided by it (0.5: twice as slow).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
import pinocchio as pin

from forceplan.envs.scene.model import (
    set_board_pose,
    set_joint_positions,
    virtual_joints,
)
from forceplan.envs.scene.sim import SimOptions, _rotation_deg, board_sim_model
from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import pose_to_se3, se3_to_pose
from forceplan.planner.model.robot import ARM_JOINTS, ARMS
from forceplan.planner.plan_types import Plan, Trajectory

log = logging.getLogger(__name__)

JOINTS: tuple[str, ...] = ARM_JOINTS["left"] + ARM_JOINTS["right"]


@dataclass(frozen=True)
class ReplayOptions:
    """Options of :func:`replay_trajectory`.

    Attributes:
        sim: The physics (servo gains, thresholds, wrench box, time step); ``arm`` is set
            to ``servo``.
        settle: Simulated time after the trajectory's end [s].
    """

    sim: SimOptions = field(default_factory=lambda: SimOptions(arm="servo"))
    settle: float = 0.5


@dataclass(frozen=True)
class RegraspReplay:
    """One trajectory replayed.

    Attributes:
        from_index: The trajectory's ``from``.
        to_index: Its ``to``.
        speed: The time scale replayed (1: the plan's times).
        duration_s: The simulated trajectory's duration [s] (plan's / speed).
        slip_m: arm -> largest slip of the board in that grip [m] (arms that held it).
        slip_deg: arm -> largest rotation of the board in that grip [deg].
        tracking_rad: Largest joint tracking error [rad].
        within_rule: Every grip within 1 cm and 5 degrees (and the simulation finite).
    """

    from_index: int
    to_index: int
    speed: float
    duration_s: float
    slip_m: dict[str, float]
    slip_deg: dict[str, float]
    tracking_rad: float
    within_rule: bool

    def to_dict(self) -> dict:
        """A JSON record."""
        return {
            "from": self.from_index,
            "to": self.to_index,
            "speed": self.speed,
            "duration_s": self.duration_s,
            "slip_m": self.slip_m,
            "slip_deg": self.slip_deg,
            "tracking_rad": self.tracking_rad,
            "within_rule": self.within_rule,
        }


def _holders(h: str) -> set[str]:
    return {"none": set(), "both": set(ARMS)}.get(h, {h})


def _reference(traj: Trajectory, speed: float):
    """Per segment (t0, t1, spline or constant q, holders), times divided by ``speed``."""
    from scipy.interpolate import CubicSpline

    out = []
    for si, seg in enumerate(traj.segments):
        if any(w.t is None for w in seg.waypoints):
            raise ValueError(f"segments[{si}]: waypoints without t (the plan is not timed)")
        t = np.array([float(w.t) for w in seg.waypoints]) / speed
        q = np.array([[float(w.joint_positions[n]) for n in JOINTS] for w in seg.waypoints])
        keep = np.concatenate([[True], np.diff(t) > 1e-9])
        t, q = t[keep], q[keep]
        spl = CubicSpline(t, q, bc_type="clamped", axis=0) if len(t) >= 2 else None
        out.append((float(t[0]), float(t[-1]), spl, q[0], _holders(seg.holding), seg))
    return out


def _sample_reference(ref: list, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference positions and velocities at ``times`` (n,): each segment's spline inside
    it, its end (at rest) after it until the next starts. Shapes (n, 14), (n, 14)."""
    q = np.empty((len(times), 14))
    v = np.zeros((len(times), 14))
    q[:] = ref[0][3]
    for t0, t1, spl, q0, _, _ in ref:
        after = times >= t0
        if spl is None:
            q[after] = q0
            continue
        inside = after & (times <= t1)
        q[inside] = spl(times[inside])
        v[inside] = spl(times[inside], 1)
        q[times > t1] = spl(t1)
    return q, v


def _grip_slip(d: mujoco.MjData, adr: np.ndarray) -> tuple[float, float]:
    """(translation [m], rotation [deg]) of one grip's virtual joints."""
    x = d.qpos[adr]
    R = pin.utils.rotate("x", x[3]) @ pin.utils.rotate("y", x[4]) @ pin.utils.rotate("z", x[5])
    return float(np.linalg.norm(x[:3])), _rotation_deg(np.eye(3), R)


def replay_trajectory(
    board: Board, traj: Trajectory, speed: float = 1.0, options: ReplayOptions | None = None
) -> RegraspReplay:
    """Drive the simulated Baxter along one timed trajectory and measure the grips' slip.

    Args:
        board: The object (shape, size, mass, centre of mass).
        traj: A timed trajectory (every waypoint has ``t``).
        speed: Replay speed (> 0): the plan's times are divided by it.
        options: Physics and settle time.

    Raises:
        ValueError: The trajectory is not timed, or ``speed`` is not positive.
    """
    if not speed > 0:
        raise ValueError(f"speed must be positive, got {speed}")
    options = options or ReplayOptions()
    so = replace(options.sim, arm="servo")
    ref = _reference(traj, speed)
    sm = board_sim_model(board, so)
    m = sm.model
    b = sm.board_id
    d = mujoco.MjData(m)
    act = np.array([sm.arm_actuators[a][i] for a in ARMS for i in range(7)])
    qadr = np.array([sm.arm_qadr[a][i] for a in ARMS for i in range(7)])
    vadr = {
        a: np.array(
            [
                m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                for n in virtual_joints(a)
            ]
        )
        for a in ARMS
    }
    dadr = {
        a: np.array(
            [
                m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]
                for n in virtual_joints(a)
            ]
        )
        for a in ARMS
    }
    seg0 = ref[0][5]
    set_joint_positions(m, d, dict(zip(JOINTS, ref[0][3], strict=True)))
    mujoco.mj_kinematics(m, d)
    holders = ref[0][4]
    if holders:
        a0 = sorted(holders)[0]
        g = sm.grip_id[a0]
        X_grip = pin.SE3(d.xmat[g].reshape(3, 3).copy(), d.xpos[g].copy())
        grasp = pose_to_se3(np.asarray(seg0.grasps[a0].pose_in_object))
        set_board_pose(m, d, np.asarray(se3_to_pose(X_grip * grasp.inverse())))
    else:
        set_board_pose(m, d, np.asarray(seg0.waypoints[0].object_pose))
    mujoco.mj_kinematics(m, d)

    def take_hold(arm: str) -> None:
        d.qpos[vadr[arm]] = 0.0
        d.qvel[dadr[arm]] = 0.0
        mujoco.mj_kinematics(m, d)
        e, g = sm.weld_id[arm], sm.grip_id[arm]
        X_board = pin.SE3(d.xmat[b].reshape(3, 3).copy(), d.xpos[b].copy())
        X_grip = pin.SE3(d.xmat[g].reshape(3, 3).copy(), d.xpos[g].copy())
        rel = X_grip.inverse() * X_board
        qr = pin.Quaternion(rel.rotation)
        m.eq_data[e, 0:3] = 0.0
        m.eq_data[e, 3:6] = rel.translation
        m.eq_data[e, 6:10] = [qr.w, qr.x, qr.y, qr.z]
        d.eq_active[e] = 1

    for arm in ARMS:
        d.eq_active[sm.weld_id[arm]] = 0
    for arm in sorted(holders):
        take_hold(arm)
    kff = so.arm_kv / so.arm_kp
    d.ctrl[act] = d.qpos[qadr]
    mujoco.mj_forward(m, d)
    slip_m = {a: 0.0 for a in holders}
    slip_deg = {a: 0.0 for a in holders}
    held = set(holders)
    t_end = ref[-1][1] + options.settle
    steps = int(round(t_end / so.timestep))
    q_ref, v_ref = _sample_reference(ref, (np.arange(steps) + 1) * so.timestep)
    k_seg = 0
    track = 0.0
    finite = True
    for k in range(steps):
        t = (k + 1) * so.timestep
        while k_seg + 1 < len(ref) and t >= ref[k_seg + 1][0]:
            k_seg += 1
        t0, t1, spl, q0, target, _ = ref[k_seg]
        if t > t1 and k_seg + 1 < len(ref):  # a gripper opens or closes: the common holders
            target = target & ref[k_seg + 1][4]
        for arm in sorted(held - target):
            d.eq_active[sm.weld_id[arm]] = 0
        for arm in sorted(target - held):
            take_hold(arm)
            slip_m.setdefault(arm, 0.0)
            slip_deg.setdefault(arm, 0.0)
        held = set(target)
        qr, vr = q_ref[k], v_ref[k]
        d.ctrl[act] = qr + kff * vr
        mujoco.mj_step(m, d)
        if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number or not np.all(np.isfinite(d.qpos)):
            log.warning("replay diverged at t=%.3f s (the board slipped away)", t)
            finite = False
            break
        track = max(track, float(np.max(np.abs(d.qpos[qadr] - qr))))
        for arm in held:
            s, r = _grip_slip(d, vadr[arm])
            slip_m[arm] = max(slip_m[arm], s)
            slip_deg[arm] = max(slip_deg[arm], r)
    ok = finite and all(
        slip_m[a] <= so.max_translation and slip_deg[a] <= so.max_rotation_deg for a in slip_m
    )
    return RegraspReplay(
        traj.from_index,
        traj.to_index,
        float(speed),
        float(ref[-1][1]),
        {a: round(v, 6) for a, v in sorted(slip_m.items())},
        {a: round(v, 4) for a, v in sorted(slip_deg.items())},
        round(track, 6),
        bool(ok),
    )


def replay_plan(
    plan: Plan, speed: float = 1.0, options: ReplayOptions | None = None
) -> list[RegraspReplay]:
    """:func:`replay_trajectory` of every trajectory of a timed plan."""
    board = plan.task_model().board
    return [replay_trajectory(board, t, speed, options) for t in plan.trajectories or ()]


def passing_speed(
    board: Board,
    traj: Trajectory,
    speeds: tuple[float, ...] = (0.5, 0.25, 0.125),
    options: ReplayOptions | None = None,
) -> float | None:
    """The fastest of ``speeds`` (tried in order) at which a trajectory is within the rule;
    None if none is."""
    for s in speeds:
        if replay_trajectory(board, traj, s, options).within_rule:
            return s
    return None


__all__ = [
    "RegraspReplay",
    "ReplayOptions",
    "passing_speed",
    "replay_plan",
    "replay_trajectory",
]
