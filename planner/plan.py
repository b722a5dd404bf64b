"""The plan file (SPEC §3): building it from a stable sequence and reading it back."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from planner.errors import TaskFileError
from planner.geometry import se3_to_pose
from planner.layer1 import Layer1Problem, StableSequence
from planner.robot import ARM_JOINTS

FORMAT = "forceplan.plan/1"


def configuration_dict(
    problem: Layer1Problem, left: int, right: int, forces: tuple[int, ...]
) -> dict[str, Any]:
    """One entry of ``configurations``."""
    sl = problem.reach.states["left"][left]
    sr = problem.reach.states["right"][right]
    joints = {n: float(v) for n, v in zip(ARM_JOINTS["left"], sl.q, strict=True)}
    joints.update({n: float(v) for n, v in zip(ARM_JOINTS["right"], sr.q, strict=True)})
    return {
        "forces": list(forces),
        "object_pose": list(problem.task.pose),
        "grasps": {
            "left": {"pose_in_object": se3_to_pose(problem.grasps.grasps[sl.grasp].se3)},
            "right": {"pose_in_object": se3_to_pose(problem.grasps.grasps[sr.grasp].se3)},
        },
        "joint_positions": joints,
    }


def plan_dict(
    problem: Layer1Problem, seq: StableSequence, planner: str, seed: int
) -> dict[str, Any]:
    """The plan file's content for a layer-1 result (no trajectories)."""
    d: dict[str, Any] = {
        "format": FORMAT,
        "task": problem.task.to_dict(),
        "planner": planner,
        "seed": seed,
        "configurations": [
            configuration_dict(problem, c.left, c.right, c.forces) for c in seq.configurations
        ],
        "gripper_moves": seq.gripper_moves,
        "timing_s": {
            "stable_sequence": seq.timing_s.get("stable_sequence", 0.0),
            "sample_intersections": 0.0,
            "connect": 0.0,
        },
        "stats": {"stability_checks": seq.stability_checks, "samples": seq.samples},
    }
    if seq.samples_per_force is not None:
        d["stats"]["samples_per_force"] = seq.samples_per_force
    return d


def load_plan(path: str | Path) -> dict[str, Any]:
    """Read a plan file, checking its top-level shape.

    Raises:
        TaskFileError: unreadable file, bad JSON or a missing/malformed field.
    """
    p = str(path)
    try:
        d = json.loads(Path(p).read_text())
    except OSError as e:
        raise TaskFileError(p, "<file>", f"cannot read: {e.strerror}") from None
    except json.JSONDecodeError as e:
        raise TaskFileError(p, "<file>", f"not valid JSON: {e}") from None
    if not isinstance(d, dict):
        raise TaskFileError(p, "<root>", "expected a JSON object")
    if d.get("format") != FORMAT:
        raise TaskFileError(p, "format", f"expected {FORMAT!r}, got {d.get('format')!r}")
    for key, typ in (("task", dict), ("configurations", list), ("gripper_moves", int)):
        if not isinstance(d.get(key), typ) or isinstance(d.get(key), bool):
            raise TaskFileError(p, key, f"missing or not a {typ.__name__}")
    names = set(ARM_JOINTS["left"]) | set(ARM_JOINTS["right"])
    for i, c in enumerate(d["configurations"]):
        f = f"configurations[{i}]"
        if not isinstance(c, dict):
            raise TaskFileError(p, f, "expected an object")
        for key in ("forces", "object_pose", "grasps", "joint_positions"):
            if key not in c:
                raise TaskFileError(p, f"{f}.{key}", "missing")
        if not isinstance(c["forces"], list) or not all(
            isinstance(x, int) and not isinstance(x, bool) for x in c["forces"]
        ):
            raise TaskFileError(p, f"{f}.forces", "expected a list of force indices")
        if not isinstance(c["object_pose"], list) or len(c["object_pose"]) != 7:
            raise TaskFileError(p, f"{f}.object_pose", "expected 7 numbers")
        jp = c["joint_positions"]
        if not isinstance(jp, dict) or set(jp) != names:
            raise TaskFileError(p, f"{f}.joint_positions", "expected the 14 arm joints")
        for arm in ("left", "right"):
            g = c["grasps"].get(arm) if isinstance(c["grasps"], dict) else None
            if (
                not isinstance(g, dict)
                or not isinstance(g.get("pose_in_object"), list)
                or len(g["pose_in_object"]) != 7
            ):
                raise TaskFileError(p, f"{f}.grasps.{arm}.pose_in_object", "expected 7 numbers")
    return d
