"""``forceplan export``: the command line of :mod:`forceplan.planner.regrasp.export`
(kept apart so that building the parser imports nothing heavy)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers) -> None:
    """Add ``export`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "export",
        help="a timed plan's trajectories for a robot controller (ROS JointTrajectory, MCAP)",
        description="Write PLAN.json's timed trajectories as JSON shaped like ROS "
        "trajectory_msgs/JointTrajectory (--format joint-trajectory) or as an MCAP file "
        "of the ros2 profile (--format mcap), with the gripper open/close events.",
    )
    p.add_argument("plan", type=Path, metavar="PLAN.json")
    p.add_argument("--format", choices=("joint-trajectory", "mcap"), default="joint-trajectory")
    p.add_argument("--out", type=Path, required=True, metavar="FILE")
    p.set_defaults(func=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """``forceplan export PLAN.json --format joint-trajectory|mcap --out FILE``."""
    from forceplan.planner.errors import ForceplanError, TaskFileError
    from forceplan.planner.io import write_atomic
    from forceplan.planner.plan import load_plan
    from forceplan.planner.regrasp.export import _field, _reason, joint_trajectory_json, mcap_bytes

    plan = load_plan(args.plan)
    try:
        data: str | bytes = (
            mcap_bytes(plan)
            if args.format == "mcap"
            else joint_trajectory_json(plan, str(args.plan))
        )
    except ForceplanError as e:
        raise TaskFileError(str(args.plan), _field(str(e)), _reason(str(e))) from None
    write_atomic(args.out, data)
    n = len(plan.trajectories or ())
    print(f"wrote {args.out} ({n} trajectories, {args.format})")
    return 0


__all__ = ["cmd_export", "register"]
