"""`forceplan export`: a timed plan's trajectories for a robot controller.

``joint-trajectory`` writes JSON shaped like ROS's ``trajectory_msgs/JointTrajectory``;
``mcap`` writes the same messages, CDR-encoded, to an MCAP file of the ``ros2`` profile
(``ros2 bag play`` and Foxglove read it). One JointTrajectory per plan trajectory (the
14 arm joints, left then right; points with positions [rad], velocities [rad/s] and
``time_from_start`` {sec, nanosec}), and the gripper events between its segments.

Velocities are the plan's motion differentiated: central differences of the waypoints'
positions over their stamps, zero at each segment's two ends (the robot is at rest while
a gripper opens or closes). A waypoint stamped like the one before it (a repeated state)
is written once.

The MCAP file has two topics: ``/forceplan/joint_trajectory``
(``trajectory_msgs/msg/JointTrajectory``, one message per trajectory, logged at its
start in the plan's execution time line, trajectories back to back from 0) and
``/forceplan/gripper`` (``std_msgs/msg/String``, ``"<arm> open"`` / ``"<arm> close"``,
logged when the gripper starts to move).
"""

from __future__ import annotations

import io
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.planner.errors import ForceplanError
from forceplan.planner.model.robot import ARM_JOINTS, ARMS
from forceplan.planner.plan_types import Plan, Trajectory

log = logging.getLogger(__name__)

JOINTS: tuple[str, ...] = ARM_JOINTS["left"] + ARM_JOINTS["right"]
FORMAT = "forceplan.joint_trajectory/1"
TOPIC_TRAJECTORY = "/forceplan/joint_trajectory"
TOPIC_GRIPPER = "/forceplan/gripper"

_SEP = "=" * 80 + "\n"
#: ROS 2 message definition of trajectory_msgs/msg/JointTrajectory with its dependencies.
JOINT_TRAJECTORY_MSGDEF = (
    "std_msgs/Header header\nstring[] joint_names\nJointTrajectoryPoint[] points\n"
    + _SEP
    + "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    + _SEP
    + "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
    + _SEP
    + "MSG: trajectory_msgs/JointTrajectoryPoint\nfloat64[] positions\nfloat64[] velocities\n"
    "float64[] accelerations\nfloat64[] effort\nbuiltin_interfaces/Duration time_from_start\n"
    + _SEP
    + "MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec\n"
)
STRING_MSGDEF = "string data\n"


def duration_msg(t: float) -> dict[str, int]:
    """``builtin_interfaces/Duration`` of ``t`` >= 0 [s]: {sec, nanosec}, rounded to 1 ns."""
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _holders(h: str) -> set[str]:
    return {"none": set(), "both": set(ARMS)}.get(h, {h})


def trajectory_message(traj: Trajectory, where: str = "trajectory") -> dict[str, Any]:
    """One timed trajectory as a JointTrajectory-shaped dict plus its gripper events.

    Returns:
        ``{"from", "to", "duration_s", "joint_trajectory": {header, joint_names, points},
        "gripper_events": [{"time_from_start", "gripper", "action"}]}``.

    Raises:
        ForceplanError: A waypoint without ``t`` (the plan is not timed).
    """
    points: list[dict[str, Any]] = []
    events: list[dict[str, Any]] = []
    t_last = -math.inf
    prev: str | None = None
    prev_end = 0.0
    for si, seg in enumerate(traj.segments):
        if any(w.t is None for w in seg.waypoints):
            raise ForceplanError(
                f"{where}.segments[{si}]: waypoints without t: the plan is not timed "
                "(plan it again with this version)"
            )
        q = np.array([[float(w.joint_positions[n]) for n in JOINTS] for w in seg.waypoints])
        t = np.array([float(w.t) for w in seg.waypoints])
        if prev is not None and seg.holding != prev:
            t_ev = prev_end
            for arm in ARMS:
                if arm in _holders(prev) - _holders(seg.holding):
                    events.append(_event(t_ev, arm, "open"))
            for arm in ARMS:
                if arm in _holders(seg.holding) - _holders(prev):
                    events.append(_event(t_ev, arm, "close"))
        v = np.zeros_like(q)
        if len(q) > 2:
            dt = t[2:] - t[:-2]
            ok = dt > 0
            v[1:-1][ok] = (q[2:] - q[:-2])[ok] / dt[ok, None]
        for k in range(len(q)):
            if t[k] <= t_last:
                continue
            points.append(
                {
                    "positions": [float(x) for x in q[k]],
                    "velocities": [float(x) for x in v[k]],
                    "accelerations": [],
                    "effort": [],
                    "time_from_start": duration_msg(float(t[k])),
                }
            )
            t_last = float(t[k])
        prev = seg.holding
        prev_end = float(t[-1])
    return {
        "from": traj.from_index,
        "to": traj.to_index,
        "duration_s": traj.duration_s,
        "joint_trajectory": {
            "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "base"},
            "joint_names": list(JOINTS),
            "points": points,
        },
        "gripper_events": events,
    }


def _event(t: float, arm: str, action: str) -> dict[str, Any]:
    return {"time_from_start": duration_msg(t), "gripper": arm, "action": action}


def export_messages(plan: Plan) -> list[dict[str, Any]]:
    """:func:`trajectory_message` of every trajectory of a plan.

    Raises:
        ForceplanError: The plan has no trajectories or is not timed.
    """
    if not plan.trajectories:
        raise ForceplanError("the plan has no trajectories to export (planned with --no-motion?)")
    return [trajectory_message(t, f"trajectories[{i}]") for i, t in enumerate(plan.trajectories)]


def joint_trajectory_json(plan: Plan, source: str = "") -> str:
    """The ``joint-trajectory`` export: ``{"format", "plan", "trajectories": [...]}``."""
    return (
        json.dumps(
            {"format": FORMAT, "plan": source, "trajectories": export_messages(plan)}, indent=1
        )
        + "\n"
    )


def mcap_bytes(plan: Plan) -> bytes:
    """The ``mcap`` export (ros2 profile, CDR) as bytes."""
    from mcap_ros2.writer import Writer

    msgs = export_messages(plan)
    buf = io.BytesIO()
    w = Writer(buf)
    jt = w.register_msgdef("trajectory_msgs/msg/JointTrajectory", JOINT_TRAJECTORY_MSGDEF)
    st = w.register_msgdef("std_msgs/msg/String", STRING_MSGDEF)
    t0 = 0
    records: list[tuple[int, str, Any, dict[str, Any]]] = []
    for m in msgs:
        records.append((t0, TOPIC_TRAJECTORY, jt, m["joint_trajectory"]))
        for e in m["gripper_events"]:
            d = e["time_from_start"]
            te = t0 + d["sec"] * 1_000_000_000 + d["nanosec"]
            records.append((te, TOPIC_GRIPPER, st, {"data": f"{e['gripper']} {e['action']}"}))
        t0 += int(round((m["duration_s"] or 0.0) * 1e9))
    for seq, (t, topic, schema, msg) in enumerate(sorted(records, key=lambda r: r[0])):
        w.write_message(topic, schema, msg, log_time=t, publish_time=t, sequence=seq)
    w.finish()
    return buf.getvalue()


def read_mcap(path: str | Path) -> list[tuple[str, int, Any]]:
    """The messages of an exported MCAP file: (topic, log time [ns], decoded message)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [
            (ch.topic, msg.log_time, ros)
            for _, ch, msg, ros in reader.iter_decoded_messages(log_time_order=True)
        ]


def _field(msg: str) -> str:
    return msg.split(":", 1)[0] if msg.startswith("trajectories[") else "trajectories"


def _reason(msg: str) -> str:
    return msg.split(": ", 1)[1] if msg.startswith("trajectories[") else msg


__all__ = [
    "FORMAT",
    "JOINT_TRAJECTORY_MSGDEF",
    "duration_msg",
    "export_messages",
    "joint_trajectory_json",
    "mcap_bytes",
    "read_mcap",
    "trajectory_message",
]
