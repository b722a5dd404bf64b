"""Reading the parts of a plan file that the scene needs, with clear errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.board import Board
from forceplan.planner.model.robot import ARMS

DEFAULT_SIZES = {"box": (0.60, 0.40, 0.02), "disc": (0.25, 0.02)}
DEFAULT_MASS = 0.1  # [kg] the light board of configs/defaults.yaml


def load_plan(path: Path | str) -> dict:
    """Read and check a plan file (the planner's reader: size, nesting and every field),
    then the parts the scene needs.

    Raises:
        TaskFileError: Missing file, not JSON, or a malformed field.
    """
    from forceplan.planner.plan import load_plan as read_plan

    plan = read_plan(path)
    validate_plan(plan, str(path))
    return plan


def _vector(v, n: int, path: str, field: str) -> list[float]:
    if not isinstance(v, list | tuple) or len(v) != n:
        raise TaskFileError(path, field, f"expected a list of {n} numbers")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            raise TaskFileError(path, field, f"expected finite numbers, got {x!r}")
        out.append(float(x))
    return out


def validate_plan(plan: object, path: str = "<plan>") -> None:
    """Check the fields the scene reads; raise :class:`TaskFileError` naming the first bad one."""
    if not isinstance(plan, dict):
        raise TaskFileError(path, "<root>", "expected a JSON object")
    cfgs = plan.get("configurations")
    if not isinstance(cfgs, list) or not cfgs:
        raise TaskFileError(path, "configurations", "expected a non-empty list")
    board_of(plan, path)
    n_forces = len(forces_of(plan, path))
    for i, c in enumerate(cfgs):
        f = f"configurations[{i}]"
        if not isinstance(c, dict):
            raise TaskFileError(path, f, "expected an object")
        pose = _vector(c.get("object_pose"), 7, path, f"{f}.object_pose")
        if abs(np.linalg.norm(pose[3:]) - 1.0) > 1e-6:
            raise TaskFileError(path, f"{f}.object_pose", "quaternion is not normalised")
        jp = c.get("joint_positions")
        if not isinstance(jp, dict):
            raise TaskFileError(path, f"{f}.joint_positions", "expected {joint_name: angle}")
        for k, v in jp.items():
            _vector([v], 1, path, f"{f}.joint_positions.{k}")
        gr = c.get("grasps")
        if not isinstance(gr, dict) or not gr or any(a not in ARMS for a in gr):
            raise TaskFileError(path, f"{f}.grasps", "expected {'left'|'right': {pose_in_object}}")
        for a, g in gr.items():
            if not isinstance(g, dict):
                raise TaskFileError(path, f"{f}.grasps.{a}", "expected an object")
            _vector(g.get("pose_in_object"), 7, path, f"{f}.grasps.{a}.pose_in_object")
        idx = c.get("forces", [])
        if not isinstance(idx, list) or any(
            isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < n_forces for k in idx
        ):
            raise TaskFileError(
                path, f"{f}.forces", f"expected indices into task.forces (0..{n_forces - 1})"
            )


def board_of(plan: dict, path: str = "<plan>") -> Board:
    """The board of a plan's task (``task.object``; defaults for missing keys)."""
    task = plan.get("task") or {}
    if not isinstance(task, dict):
        raise TaskFileError(path, "task", "expected an object")
    obj = task.get("object") or {}
    if not isinstance(obj, dict):
        raise TaskFileError(path, "task.object", "expected an object")
    shape = obj.get("shape", "box")
    if shape not in DEFAULT_SIZES:
        raise TaskFileError(path, "task.object.shape", f"unknown shape {shape!r} (box | disc)")
    size = obj.get("size", DEFAULT_SIZES[shape])
    size = _vector(size, len(DEFAULT_SIZES[shape]), path, "task.object.size")
    if min(size) <= 0:
        raise TaskFileError(path, "task.object.size", "sizes must be positive")
    mass = _vector([obj.get("mass", DEFAULT_MASS)], 1, path, "task.object.mass")[0]
    if mass <= 0:
        raise TaskFileError(path, "task.object.mass", "mass must be positive")
    com = _vector(obj.get("com", [0.0, 0.0, 0.0]), 3, path, "task.object.com")
    return Board(shape, tuple(size), mass, tuple(com))


def forces_of(plan: dict, path: str = "<plan>") -> list:
    """The task forces of a plan (``task.forces``) as :class:`forceplan.envs.scene.sim.TaskForce`."""
    from forceplan.envs.scene.sim import TaskForce

    task = plan.get("task") or {}
    forces = task.get("forces", []) if isinstance(task, dict) else []
    if not isinstance(forces, list):
        raise TaskFileError(path, "task.forces", "expected a list")
    out = []
    for i, f in enumerate(forces):
        if not isinstance(f, dict):
            raise TaskFileError(path, f"task.forces[{i}]", "expected an object")
        p = _vector(f.get("point"), 3, path, f"task.forces[{i}].point")
        v = _vector(f.get("force"), 3, path, f"task.forces[{i}].force")
        t = _vector(f.get("torque", [0.0, 0.0, 0.0]), 3, path, f"task.forces[{i}].torque")
        out.append(TaskForce(tuple(p), tuple(v), tuple(t)))
    return out


def holding_arms(cfg: dict) -> tuple[str, ...]:
    """Arms that grip the board in a configuration, in ARMS order."""
    return tuple(a for a in ARMS if a in (cfg.get("grasps") or {}))
