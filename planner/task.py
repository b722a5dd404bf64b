"""Tasks: the force sequence F, the desired object pose x, the start q0 (SPEC §2)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from planner.board import Board
from planner.errors import TaskFileError
from planner.stability import force_wrench

KINDS = ("drill", "cut")
SHAPES = ("box", "disc")


@dataclass(frozen=True)
class Force:
    """One task force, object frame.

    Attributes:
        kind: ``drill`` or ``cut``.
        point: Application point. Shape (3,) [m].
        force: Force vector. Shape (3,) [N].
        torque: Pure torque. Shape (3,) [N·m].
    """

    kind: str
    point: tuple[float, float, float]
    force: tuple[float, float, float]
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def wrench(self) -> np.ndarray:
        """[f; p × f + torque] about the object origin. Shape (6,)."""
        return force_wrench(np.array(self.point), np.array(self.force), np.array(self.torque))

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "kind": self.kind,
            "point": list(self.point),
            "force": list(self.force),
        }
        if any(self.torque):
            d["torque"] = list(self.torque)
        return d


@dataclass(frozen=True)
class Task:
    """A planning query (F, q0, x).

    Attributes:
        board: The object.
        pose: Desired object pose x in ``base`` [x y z qx qy qz qw].
        forces: The sequence F.
        start: Start joint positions {name: rad}, or None for the robot's default.
        name: Free-form label (file stem).
    """

    board: Board
    pose: tuple[float, ...]
    forces: tuple[Force, ...]
    start: dict[str, float] | None = None
    name: str = "task"
    category: str = field(default="", compare=False)

    def wrenches(self) -> np.ndarray:
        """Every force's wrench plus the weight. Shape (m, 6) [N, N·m]."""
        g = self.board.gravity_wrench(np.array(self.pose))
        return np.array([f.wrench() + g for f in self.forces]).reshape(-1, 6)

    def to_dict(self) -> dict[str, Any]:
        b = self.board
        d: dict[str, Any] = {
            "object": {"shape": b.shape, "size": list(b.size), "mass": b.mass, "com": list(b.com)},
            "pose": list(self.pose),
            "start": self.start,
            "forces": [f.to_dict() for f in self.forces],
        }
        if self.category:
            d["category"] = self.category
        return d


def _vec(path: str, fieldname: str, v: Any, n: int) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise TaskFileError(path, fieldname, f"expected a list of {n} numbers, got {v!r}")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise TaskFileError(path, f"{fieldname}[{i}]", f"expected a number, got {x!r}")
        if not math.isfinite(float(x)):
            raise TaskFileError(path, f"{fieldname}[{i}]", f"not finite: {x!r}")
        out.append(float(x))
    return tuple(out)


def task_from_dict(
    d: Any,
    path: str = "<task>",
    default_board: Board | None = None,
    default_pose: tuple[float, ...] | None = None,
) -> Task:
    """Validate and normalise a task mapping (SPEC §2).

    Raises:
        TaskFileError: naming the file and the field.
    """
    from planner import config as cfg

    if not isinstance(d, dict):
        raise TaskFileError(
            path, "<root>", "expected a mapping with keys object, pose, start, forces"
        )
    unknown = set(d) - {"object", "pose", "start", "forces", "category", "name"}
    if unknown:
        raise TaskFileError(path, sorted(unknown)[0], "unknown key")
    defaults = cfg.load_defaults()
    obj = d.get("object")
    if obj is None:
        board = default_board or defaults.board("box", None)
    else:
        if not isinstance(obj, dict):
            raise TaskFileError(path, "object", "expected a mapping")
        bad = set(obj) - {"shape", "size", "mass", "com"}
        if bad:
            raise TaskFileError(path, f"object.{sorted(bad)[0]}", "unknown key")
        shape = obj.get("shape", "box")
        if shape not in SHAPES:
            raise TaskFileError(path, "object.shape", f"unknown shape {shape!r} (box or disc)")
        base = defaults.board(shape, None)
        size = (
            _vec(path, "object.size", obj["size"], 3 if shape == "box" else 2)
            if "size" in obj
            else base.size
        )
        if any(s <= 0 for s in size):
            raise TaskFileError(path, "object.size", "sizes must be positive")
        mass = obj.get("mass", base.mass)
        if (
            isinstance(mass, bool)
            or not isinstance(mass, (int, float))
            or not math.isfinite(mass)
            or mass <= 0
        ):
            raise TaskFileError(path, "object.mass", f"expected a positive number, got {mass!r}")
        com = _vec(path, "object.com", obj["com"], 3) if "com" in obj else (0.0, 0.0, 0.0)
        board = Board(shape, tuple(size), float(mass), com)  # type: ignore[arg-type]
        if not board.contains(np.array(com)):
            raise TaskFileError(path, "object.com", "centre of mass is outside the board")
    if "pose" in d and d["pose"] is not None:
        pose = _vec(path, "pose", d["pose"], 7)
    else:
        pose = tuple(default_pose or defaults.pose)
    qn = float(np.linalg.norm(pose[3:]))
    if abs(qn - 1.0) > 1e-6:
        raise TaskFileError(path, "pose", f"quaternion is not normalised (norm {qn:.9f})")
    start = d.get("start")
    if start is not None:
        from planner.robot import ARM_JOINTS

        names = set(ARM_JOINTS["left"]) | set(ARM_JOINTS["right"])
        if not isinstance(start, dict):
            raise TaskFileError(path, "start", "expected a mapping {joint_name: angle} or null")
        for k, v in start.items():
            if k not in names:
                raise TaskFileError(path, f"start.{k}", "unknown arm joint")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise TaskFileError(path, f"start.{k}", f"expected a finite number, got {v!r}")
        start = {k: float(v) for k, v in start.items()}
    forces_raw = d.get("forces")
    if not isinstance(forces_raw, list) or not forces_raw:
        raise TaskFileError(path, "forces", "expected a non-empty list of forces")
    forces = []
    for i, fr in enumerate(forces_raw):
        fn = f"forces[{i}]"
        if not isinstance(fr, dict):
            raise TaskFileError(path, fn, "expected a mapping with kind, point, force")
        bad = set(fr) - {"kind", "point", "force", "torque"}
        if bad:
            raise TaskFileError(path, f"{fn}.{sorted(bad)[0]}", "unknown key")
        for key in ("kind", "point", "force"):
            if key not in fr:
                raise TaskFileError(path, f"{fn}.{key}", "missing")
        if fr["kind"] not in KINDS:
            raise TaskFileError(path, f"{fn}.kind", f"unknown kind {fr['kind']!r} (drill or cut)")
        p = _vec(path, f"{fn}.point", fr["point"], 3)
        if not board.contains(np.array(p)):
            raise TaskFileError(path, f"{fn}.point", f"point {list(p)} is off the board")
        f = _vec(path, f"{fn}.force", fr["force"], 3)
        t = _vec(path, f"{fn}.torque", fr["torque"], 3) if "torque" in fr else (0.0, 0.0, 0.0)
        forces.append(Force(fr["kind"], p, f, t))  # type: ignore[arg-type]
    name = str(d.get("name", Path(path).stem if path != "<task>" else "task"))
    return Task(board, pose, tuple(forces), start, name, str(d.get("category", "")))


def load_task(path: str | Path) -> Task:
    """Read a YAML or JSON task file.

    Raises:
        TaskFileError: the file is missing, unreadable or malformed.
    """
    p = str(path)
    try:
        text = Path(p).read_text()
    except OSError as e:
        raise TaskFileError(p, "<file>", f"cannot read: {e.strerror}") from None
    try:
        d = json.loads(text) if p.endswith(".json") else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as e:
        raise TaskFileError(
            p, "<file>", f"not valid {'JSON' if p.endswith('.json') else 'YAML'}: {e}"
        ) from None
    return task_from_dict(d, p)
