"""The plan file: building it from a stable sequence and reading it back.

The plan's types (:class:`~forceplan.planner.plan_types.Plan` and its parts) and the
format's deep validation live in :mod:`forceplan.planner.plan_types`; this module builds
layer 1's plan and reads plan files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from forceplan.planner import safeload
from forceplan.planner.model.geometry import se3_to_pose
from forceplan.planner.model.robot import ARM_JOINTS
from forceplan.planner.plan_types import (
    Configuration,
    Grasp,
    Plan,
    Segment,
    Trajectory,
    Waypoint,
    validate_plan,
)
from forceplan.planner.sequence.problem import Layer1Problem, StableSequence


def layer1_configuration(
    problem: Layer1Problem, left: int, right: int, forces: tuple[int, ...]
) -> Configuration:
    """One configuration of a layer-1 result.

    Args:
        problem: The layer-1 problem (arm states, grasps, task).
        left: Index into ``problem.reach.states["left"]``.
        right: Index into ``problem.reach.states["right"]``.
        forces: The task forces it resists, in order.
    """
    sl = problem.reach.states["left"][left]
    sr = problem.reach.states["right"][right]
    joints = {n: float(v) for n, v in zip(ARM_JOINTS["left"], sl.q, strict=True)}
    joints.update({n: float(v) for n, v in zip(ARM_JOINTS["right"], sr.q, strict=True)})
    g = problem.grasps.grasps
    return Configuration(
        forces=tuple(forces),
        object_pose=tuple(problem.task.pose),
        grasps={
            "left": Grasp(tuple(se3_to_pose(g[sl.grasp].se3))),
            "right": Grasp(tuple(se3_to_pose(g[sr.grasp].se3))),
        },
        joint_positions=joints,
    )


def layer1_plan(problem: Layer1Problem, seq: StableSequence, planner: str, seed: int) -> Plan:
    """The plan of a layer-1 result (no trajectories; ``timing_s`` and ``stats`` of layer 1).

    Args:
        problem: The layer-1 problem the sequence was found in.
        seq: The stable sequence.
        planner: The layer-1 planner's name.
        seed: The seed it ran with.
    """
    stats: dict[str, Any] = {"stability_checks": seq.stability_checks, "samples": seq.samples}
    if seq.samples_per_force is not None:
        stats["samples_per_force"] = seq.samples_per_force
    if seq.candidates is not None:
        stats["exhaustive"] = seq.exhaustive
        stats["candidates"] = seq.candidates
    if seq.pose_search is not None:
        stats["pose_search"] = seq.pose_search
    return Plan.from_parts(
        problem.task,
        planner,
        seed,
        [layer1_configuration(problem, c.left, c.right, c.forces) for c in seq.configurations],
        seq.gripper_moves,
        timing_s={
            "stable_sequence": seq.timing_s.get("stable_sequence", 0.0),
            "sample_intersections": 0.0,
            "connect": 0.0,
        },
        stats=stats,
    )


def plan_dict(
    problem: Layer1Problem, seq: StableSequence, planner: str, seed: int
) -> dict[str, Any]:
    """The plan file's content for a layer-1 result: ``layer1_plan(...).to_dict()``."""
    return layer1_plan(problem, seq, planner, seed).to_dict()


def load_plan(path: str | Path) -> Plan:
    """Read a plan file and validate every field the verifier and the viewers read.

    The file is read with :mod:`forceplan.planner.safeload` (size, text, nesting and
    duplicate-key checks; no NaN / Infinity) and checked with
    :func:`validate_plan`, so that a plan this returns cannot crash them.

    Raises:
        TaskFileError: unreadable file, bad JSON or a missing/malformed field.
    """
    from forceplan.planner.config import load_defaults

    p = str(path)
    lim = load_defaults().limits
    d = safeload.load_json(p, lim.plan_file_bytes, lim.nesting_depth)
    return Plan.from_dict(d, p)


__all__ = [
    "Configuration",
    "Grasp",
    "Plan",
    "Segment",
    "Trajectory",
    "Waypoint",
    "layer1_configuration",
    "layer1_plan",
    "load_plan",
    "plan_dict",
    "validate_plan",
]
