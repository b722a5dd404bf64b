"""Time parameterisation of a plan's regrasp trajectories (TOPP-RA), post-processing.

Each segment of a trajectory (one set of holding grippers) is timed on its own, from rest
to rest: the robot stops while a gripper opens or closes, which takes
:attr:`TimingOptions.gripper_s` between two segments whose holders differ. Within a
segment the path is the natural cubic spline through the waypoints in joint space (all 14
arm joints), parameterised by the cumulative joint-space distance s [rad]; a straight
path stays straight (a natural spline reproduces linear data), so its time-optimal
profile is the trapezoid (or triangle) of the velocity and acceleration limits. The
spline passes through every waypoint; between two waypoints it departs from the straight
line by O(h² · curvature), h <= ``regrasp.max_joint_jump`` (0.1 rad).

1. TOPP-RA (``toppra``) finds the time-optimal path velocity under the URDF's joint
   velocity limits and the acceleration limits of configs/defaults.yaml ``timing``, on a
   grid of ``grid_refine`` points per waypoint interval (constant path acceleration
   between grid points).
2. While the board is held, its inertial wrench must stay inside what the grip holds. At
   every grid point the holding gripper's classical acceleration (pinocchio, from q, q̇,
   q̈ of the timed path) gives the board's centre-of-mass acceleration a_c, angular
   velocity ω and acceleration α; the grippers must then balance the weight plus the
   d'Alembert wrench [-m a_c; -(I α + ω × I ω)] (object frame, about its origin), checked
   with the LP of Eq. 1 (:class:`forceplan.planner.stability.gravity.GravityStability`,
   the same box and effort limits as the planner). If any grid point fails, the segment's
   time is scaled uniformly by k > 1 (velocities / k, accelerations / k²; the inertial
   wrench falls as 1/k²): the smallest passing k is found by doubling, then bisection to
   ``slowdown_tolerance``. Grid points where the weight alone is not held (the spline
   between two waypoints at the edge of the box) are logged and not counted against the
   speed: no slowdown helps there.

:func:`time_plan` returns the plan with each waypoint's ``t`` [s from the trajectory's
start], each trajectory's ``duration_s`` and ``slowdown`` (per segment), and the plan's
``execution_s`` (the sum of the durations: the time the robot spends regrasping).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import cross3, pose_to_se3
from forceplan.planner.model.robot import ARM_JOINTS, ARMS, Baxter, load_baxter
from forceplan.planner.plan_types import Plan, Segment, Trajectory
from forceplan.planner.stability.lp import Grip

log = logging.getLogger(__name__)

#: The 14 arm joints in the order of the joint vectors here (left arm, then right).
JOINTS: tuple[str, ...] = ARM_JOINTS["left"] + ARM_JOINTS["right"]


@dataclass(frozen=True)
class TimingOptions:
    """Options of the time parameterisation (configs/defaults.yaml ``timing``).

    Attributes:
        acceleration_limits: Joint acceleration limits s0 s1 e0 e1 w0 w1 w2 (both arms).
            Shape (7,) [rad/s²].
        gripper_s: Time of one gripper opening or closing between segments [s].
        grid_refine: TOPP-RA grid points per waypoint interval (>= 1).
        max_slowdown: Largest time scale tried to keep the board's wrench in the box.
        slowdown_tolerance: Relative precision of the smallest passing time scale.
        verify_tolerance: Relative slack of the finite-difference checks of
            :mod:`forceplan.planner.regrasp.timing_verify`.
    """

    acceleration_limits: tuple[float, ...]
    gripper_s: float
    grid_refine: int
    max_slowdown: float
    slowdown_tolerance: float
    verify_tolerance: float

    @staticmethod
    def defaults() -> TimingOptions:
        """The options of configs/defaults.yaml ``timing``."""
        from forceplan.planner.config import load_defaults

        return load_defaults().timing


def joint_limits(
    options: TimingOptions | None = None, robot: Baxter | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity (URDF) and acceleration (configs) limits of the 14 arm joints in
    :data:`JOINTS` order. Shapes (14,), (14,) [rad/s], [rad/s²]."""
    options = options or TimingOptions.defaults()
    robot = robot or load_baxter()
    v = np.concatenate([np.asarray(robot.arms[a].model.velocityLimit, dtype=float) for a in ARMS])
    a = np.tile(np.asarray(options.acceleration_limits, dtype=float), 2)
    return v, a


def board_inertia(board: Board) -> np.ndarray:
    """The board's rotational inertia about its centre of mass, object axes. Shape (3, 3)
    [kg·m²] (a uniform box or disc)."""
    m = board.mass
    if board.shape == "box":
        x, y, t = board.size
        d = m / 12.0 * np.array([y * y + t * t, x * x + t * t, x * x + y * y])
    else:
        r, t = board.size
        d = np.array([m / 12 * (3 * r * r + t * t), m / 12 * (3 * r * r + t * t), m * r * r / 2])
    return np.diag(d)


@dataclass(frozen=True)
class SegmentTiming:
    """The timing of one segment, from rest to rest.

    Attributes:
        t: Time of each waypoint from the segment's start. Shape (N,) [s].
        duration: The segment's duration [s] (``t[-1]``).
        time_optimal: The duration under the joint limits alone [s].
        slowdown: The time scale applied for the grip's wrench box (1: none).
        unheld: Grid points where the weight alone is not held (not counted).
    """

    t: np.ndarray
    duration: float
    time_optimal: float
    slowdown: float
    unheld: int = 0


@dataclass(frozen=True)
class _Profile:
    """A TOPP-RA solution on the grid: the spline, grid s (n,), path speed sd (n,) and path
    acceleration sdd (n - 1,) (constant on each grid interval), waypoint s (N,)."""

    path: object
    s: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    s_way: np.ndarray


def _grid_times(s: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """Times of the grid points under constant path acceleration per interval. Shape (n,)."""
    ds = np.diff(s)
    v = sd[:-1] + sd[1:]
    dt = np.where(v > 0, 2.0 * ds / np.maximum(v, 1e-300), np.inf)
    return np.concatenate([[0.0], np.cumsum(dt)])


#: toppra's joint velocity and acceleration constraints by their limits' bytes.
_CONSTRAINTS: dict[tuple[bytes, bytes], list] = {}


def _profile(q: np.ndarray, vlim: np.ndarray, alim: np.ndarray, refine: int) -> _Profile | None:
    """TOPP-RA along the natural spline through ``q`` (N, 14); None if the path has no length."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    step = np.linalg.norm(np.diff(q, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-12])
    qk = q[keep]
    s_way_k = np.concatenate([[0.0], np.cumsum(step[step > 1e-12])])
    if len(qk) < 2:
        return None
    path = ta.SplineInterpolator(s_way_k, qk, bc_type="natural")
    n = max(1, int(refine))
    grid = np.concatenate(
        [
            np.linspace(a, b, n, endpoint=False)
            for a, b in zip(s_way_k[:-1], s_way_k[1:], strict=True)
        ]
        + [s_way_k[-1:]]
    )
    key = (vlim.tobytes(), alim.tobytes())
    limits = _CONSTRAINTS.get(key)
    if limits is None:
        # built once per pair of limits: they hold the limits only, and toppra formats
        # every limit into a string as it builds them (a fifth of the timing of a plan)
        limits = _CONSTRAINTS[key] = [
            constraint.JointVelocityConstraint(np.stack([-vlim, vlim], axis=1)),
            constraint.JointAccelerationConstraint(np.stack([-alim, alim], axis=1)),
        ]
    inst = algo.TOPPRA(
        limits,
        path,
        gridpoints=grid,
        parametrizer="ParametrizeConstAccel",
    )
    sdd, sd = inst.compute_parameterization(0.0, 0.0)[:2]
    if sd is None:
        raise RuntimeError("TOPP-RA found no parameterisation of a segment")
    # the waypoint s of every waypoint, duplicates included
    s_way = np.concatenate([[0.0], np.cumsum(np.where(step > 1e-12, step, 0.0))])
    sd = np.nan_to_num(np.asarray(sd, dtype=float))
    return _Profile(path, grid, sd, np.asarray(sdd, dtype=float), s_way)


class _GripCheck:
    """The board's weight plus inertial wrench against the holding grips at grid points."""

    def __init__(
        self, robot: Baxter, board: Board, holding: Sequence[str], grasps: dict[str, pin.SE3]
    ) -> None:
        from forceplan.planner.config import load_defaults
        from forceplan.planner.stability.gravity import GravityStability

        self.robot = robot
        self.board = board
        self.holding = tuple(holding)
        self.grasps = grasps
        self.stab = GravityStability(robot, board, load_defaults().wrench_box)
        self.inertia = board_inertia(board)
        self.com = np.asarray(board.com, dtype=float)
        self._data = {a: robot.arms[a].model.createData() for a in ARMS}

    def _arm(self, x: np.ndarray, arm: str) -> np.ndarray:
        return x[:7] if arm == "left" else x[7:]

    def wrenches(
        self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
    ) -> tuple[list[list], np.ndarray, np.ndarray]:
        """Grips, weight wrenches (n, 6) and weight + inertial wrenches (n, 6) at n states.

        Args:
            q, qd, qdd: Joint positions, velocities, accelerations. Shape (n, 14).
        """
        a0 = self.holding[0]
        model = self.robot.arms[a0].model
        d = self._data[a0]
        fid = self.robot.arms[a0].gripper_frame_id
        Gi = self.grasps[a0].inverse()
        n = len(q)
        R = np.empty((n, 3, 3))  # board orientation in base
        r = np.empty((n, 3))  # gripper origin to the centre of mass, in base [m]
        lin, w, alpha = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        configs = []
        for k in range(n):
            pin.forwardKinematics(
                model, d, self._arm(q[k], a0), self._arm(qd[k], a0), self._arm(qdd[k], a0)
            )
            pin.updateFramePlacements(model, d)
            oMf = d.oMf[fid]
            vel = pin.getFrameVelocity(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
            acc = pin.getFrameClassicalAcceleration(model, d, fid, pin.LOCAL_WORLD_ALIGNED)
            oMb = oMf * Gi
            R[k] = oMb.rotation
            r[k] = oMb.act(self.com) - oMf.translation
            lin[k], w[k], alpha[k] = acc.linear, vel.angular, acc.angular
            configs.append(
                [
                    Grip(
                        self.grasps[a],
                        self.robot.gripper_jacobian(a, self._arm(q[k], a)),
                        self.robot.arms[a].effort,
                    )
                    for a in self.holding
                ]
            )
        # the d'Alembert wrench, all states at once (object frame, about its origin)
        a_c = lin + cross3(alpha, r) + cross3(w, cross3(w, r))
        Iw = R @ self.inertia @ R.transpose(0, 2, 1)
        RT = R.transpose(0, 2, 1)
        F = np.einsum("nij,nj->ni", RT, -self.board.mass * a_c)
        Iwa = np.einsum("nij,nj->ni", Iw, alpha)
        Iww = np.einsum("nij,nj->ni", Iw, w)
        M = np.einsum("nij,nj->ni", RT, -(Iwa + cross3(w, Iww))) + cross3(self.com, F)
        w0 = np.array([self.board.weight_wrench(Rk) for Rk in R]).reshape(n, 6)
        return configs, w0, w0 + np.concatenate([F, M], axis=1)

    def holds(self, configs: list[list], wrenches: np.ndarray) -> np.ndarray:
        """Whether each state's grips hold its wrench. Shape (n,) bool."""
        return self.stab.states(configs).holds(wrenches)


def _states(p: _Profile, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, q̇, q̈ (n, 14) at the grid points for time scale k (sdd of the interval ahead;
    the last point takes the last interval's)."""
    q = p.path(p.s)
    dq = p.path(p.s, 1)
    ddq = p.path(p.s, 2)
    sd = p.sd / k
    sdd = np.concatenate([p.sdd, p.sdd[-1:]]) / (k * k)
    return q, dq * sd[:, None], dq * sdd[:, None] + ddq * (sd * sd)[:, None]


def time_segment(
    q: np.ndarray,
    vlim: np.ndarray,
    alim: np.ndarray,
    options: TimingOptions,
    grip: _GripCheck | None = None,
) -> SegmentTiming:
    """Time one segment from rest to rest.

    Args:
        q: Waypoints. Shape (N, 14) [rad], :data:`JOINTS` order.
        vlim: Joint velocity limits. Shape (14,) [rad/s].
        alim: Joint acceleration limits. Shape (14,) [rad/s²].
        options: Grid and slowdown options.
        grip: The grip check while the board is held (None: not held).

    Returns:
        The waypoints' times (equal for repeated waypoints) and the slowdown applied.
    """
    q = np.asarray(q, dtype=float)
    p = _profile(q, vlim, alim, options.grid_refine)
    if p is None:
        return SegmentTiming(np.zeros(len(q)), 0.0, 0.0, 1.0)
    t_grid = _grid_times(p.s, p.sd)
    k = 1.0
    unheld = 0
    if grip is not None:
        # one kinematics pass: at time scale k the inertial wrench is (w1 - w0) / k²
        configs, w0, w1 = grip.wrenches(*_states(p, 1.0))
        checks = grip.stab.states(configs)
        held = checks.holds(w0)
        unheld = int(np.count_nonzero(~held))
        if unheld:
            log.info("%d of %d grid points: the weight alone is not held", unheld, len(held))
        dw = w1 - w0

        def passes(kk: float) -> bool:
            return bool(np.all(checks.holds(w0 + dw / (kk * kk)) | ~held))

        if not passes(1.0):
            lo, hi = 1.0, 2.0
            while not passes(hi):
                lo, hi = hi, 2.0 * hi
                if hi > options.max_slowdown:
                    log.warning("the grip fails even %.0f times slower: kept", options.max_slowdown)
                    hi = options.max_slowdown
                    break
            while hi / lo - 1.0 > options.slowdown_tolerance:
                mid = np.sqrt(lo * hi)
                lo, hi = (lo, mid) if passes(mid) else (mid, hi)
            k = hi
    t_way = np.interp(p.s_way, p.s, t_grid) * k
    return SegmentTiming(t_way, float(t_way[-1]), float(t_grid[-1]), float(k), unheld)


def _qmat(seg: Segment) -> np.ndarray:
    return np.array([[float(w.joint_positions[n]) for n in JOINTS] for w in seg.waypoints])


def time_trajectory(
    traj: Trajectory,
    board: Board,
    options: TimingOptions | None = None,
    robot: Baxter | None = None,
) -> Trajectory:
    """The trajectory with waypoint times ``t``, ``duration_s`` and per-segment
    ``slowdown`` (extra key); a gripper event of ``gripper_s`` between segments whose
    holders differ.

    Args:
        traj: An untimed (or timed: times are replaced) trajectory.
        board: The object (mass, centre of mass, size: the inertia).
        options: Timing options (default: configs').
        robot: The Baxter (default: the shared one).
    """
    options = options or TimingOptions.defaults()
    robot = robot or load_baxter()
    vlim, alim = joint_limits(options, robot)
    t0 = 0.0
    segs: list[Segment] = []
    slow: list[float] = []
    prev_holding: str | None = None
    for seg in traj.segments:
        if prev_holding is not None and seg.holding != prev_holding:
            t0 += options.gripper_s * _gripper_events(prev_holding, seg.holding)
        grip = None
        if seg.holding_arms and seg.grasps is not None:
            grip = _GripCheck(
                robot,
                board,
                seg.holding_arms,
                {
                    a: pose_to_se3(np.asarray(seg.grasps[a].pose_in_object))
                    for a in seg.holding_arms
                },
            )
        st = time_segment(_qmat(seg), vlim, alim, options, grip)
        ws = tuple(
            replace(w, t=round(float(t0 + tw), 6))
            for w, tw in zip(seg.waypoints, st.t, strict=True)
        )
        segs.append(replace(seg, waypoints=ws))
        slow.append(round(st.slowdown, 4))
        t0 += st.duration
        prev_holding = seg.holding
    extra = dict(traj.extra)
    extra["slowdown"] = slow
    return replace(traj, segments=tuple(segs), duration_s=round(t0, 6), extra=extra)


def _gripper_events(a: str, b: str) -> int:
    """Grippers that open or close between holding ``a`` and ``b`` (counted in sequence)."""

    def arms(h: str) -> set[str]:
        return {"none": set(), "both": set(ARMS)}.get(h, {h})

    return max(1, len(arms(a) ^ arms(b)))


def time_plan(plan: Plan, options: TimingOptions | None = None) -> Plan:
    """The plan with every trajectory timed (:func:`time_trajectory`) and ``execution_s``
    (the sum of the trajectories' durations [s]); a plan without motion is returned as is."""
    if plan.trajectories is None:
        return plan
    board = plan.task_model().board
    trajs = tuple(time_trajectory(t, board, options) for t in plan.trajectories)
    extra = dict(plan.extra)
    extra["execution_s"] = round(sum(t.duration_s or 0.0 for t in trajs), 6)
    return replace(plan, trajectories=trajs, extra=extra)


__all__ = [
    "JOINTS",
    "SegmentTiming",
    "TimingOptions",
    "board_inertia",
    "joint_limits",
    "time_plan",
    "time_segment",
    "time_trajectory",
]
