"""Tasks: the force sequence F, the desired object pose x, the start q0 (the task file)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.board import Board
from forceplan.planner.model.pose_region import PoseRegion
from forceplan.planner.safeload import load_data, short
from forceplan.planner.stability.lp import force_wrench

KINDS = ("drill", "cut")
SHAPES = ("box", "disc")
#: Largest deviation of a pose quaternion's norm from 1 in a task or plan file.
QUAT_TOL = 1e-6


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
        pose: Desired object pose x in ``base`` [x y z qx qy qz qw], or ``"auto"``: the
            planner chooses it within ``pose_region`` (``forceplan plan --choose-pose``).
        forces: The sequence F.
        start: Start joint positions {name: rad}, or None for the robot's default.
        name: Free-form label (file stem).
        pose_region: Where the planner may place the board when it chooses the pose (None:
            configs/defaults.yaml ``pose_region``); a plan's task copy carries the region
            its pose was chosen in.
    """

    board: Board
    pose: tuple[float, ...] | str
    forces: tuple[Force, ...]
    start: dict[str, float] | None = None
    name: str = "task"
    category: str = field(default="", compare=False)
    pose_region: PoseRegion | None = None

    @property
    def pose_auto(self) -> bool:
        """Whether the task leaves the pose to the planner (``pose: auto``)."""
        return isinstance(self.pose, str)

    def wrenches(self) -> np.ndarray:
        """Every force's wrench plus the weight. Shape (m, 6) [N, N·m]."""
        if self.pose_auto:
            raise ValueError("the task's pose is 'auto': choose a pose first")
        g = self.board.gravity_wrench(np.array(self.pose))
        return np.array([f.wrench() + g for f in self.forces]).reshape(-1, 6)

    def to_dict(self) -> dict[str, Any]:
        b = self.board
        d: dict[str, Any] = {
            "object": {"shape": b.shape, "size": list(b.size), "mass": b.mass, "com": list(b.com)},
            "pose": self.pose if self.pose_auto else list(self.pose),
            "start": self.start,
            "forces": [f.to_dict() for f in self.forces],
        }
        if self.pose_region is not None:
            d["pose_region"] = self.pose_region.to_dict()
        if self.category:
            d["category"] = self.category
        return d


def _vec(path: str, fieldname: str, v: Any, n: int) -> tuple[float, ...]:
    """A list of ``n`` finite numbers, or TaskFileError naming the field (or the element)."""
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise TaskFileError(path, fieldname, f"expected a list of {n} numbers, got {short(v)}")
    return tuple(_num(path, f"{fieldname}[{i}]", x) for i, x in enumerate(v))


def _num(path: str, fieldname: str, x: Any) -> float:
    """A finite number (not a bool), as float."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise TaskFileError(path, fieldname, f"expected a number, got {short(x)}")
    try:
        v = float(x)
    except OverflowError:
        raise TaskFileError(path, fieldname, "number out of range") from None
    if not math.isfinite(v):
        raise TaskFileError(path, fieldname, f"not finite: {short(x)}")
    return v


def _text(path: str, fieldname: str, v: Any, limit: int) -> str:
    """A string of at most ``limit`` characters."""
    if not isinstance(v, str):
        raise TaskFileError(path, fieldname, f"expected a string, got {short(v)}")
    if len(v) > limit:
        raise TaskFileError(path, fieldname, f"longer than {limit} characters")
    return v


def _unknown(d: dict[Any, Any], allowed: set[str]) -> str | None:
    """The first key of ``d`` not in ``allowed`` (keys of any type), as a field name."""
    bad = [k for k in d if not (isinstance(k, str) and k in allowed)]
    if not bad:
        return None
    k = sorted(bad, key=lambda k: (not isinstance(k, str), str(k)))[0]
    name = k if isinstance(k, str) else short(k, 40)
    return name if len(name) <= 40 else name[:37] + "..."


def _in_range(
    path: str, fieldname: str, v: float, lo: float, hi: float, what: str, unit: str = "m"
) -> None:
    """TaskFileError unless lo <= v <= hi."""
    if not lo <= v <= hi:
        raise TaskFileError(
            path,
            fieldname,
            f"{what} {v:.6g} {unit} is outside the plausible range [{lo:g}, {hi:g}] {unit}",
        )


def _board(path: str, obj: Any, defaults: Any, lim: Any) -> Board:
    """The ``object`` mapping as a Board, within the plausibility limits."""
    if not isinstance(obj, dict):
        raise TaskFileError(path, "object", f"expected a mapping, got {short(obj)}")
    bad = _unknown(obj, {"shape", "size", "mass", "com"})
    if bad:
        raise TaskFileError(path, f"object.{bad}", "unknown key")
    shape = obj.get("shape", "box")
    if not isinstance(shape, str) or shape not in SHAPES:
        raise TaskFileError(path, "object.shape", f"unknown shape {short(shape)} (box or disc)")
    base = defaults.board(shape, None)
    size = (
        _vec(path, "object.size", obj["size"], 3 if shape == "box" else 2)
        if "size" in obj
        else base.size
    )
    if any(s <= 0 for s in size):
        raise TaskFileError(path, "object.size", "sizes must be positive")
    if shape == "box":
        for i in (0, 1):
            _in_range(path, f"object.size[{i}]", size[i], *lim.box_side, "side")
    else:
        _in_range(path, "object.size[0]", size[0], *lim.disc_radius, "radius")
    k = len(size) - 1
    _in_range(path, f"object.size[{k}]", size[k], *lim.thickness, "thickness")
    mass = _num(path, "object.mass", obj["mass"]) if "mass" in obj else base.mass
    if not 0 < mass <= lim.mass:
        raise TaskFileError(
            path,
            "object.mass",
            f"{mass:.6g} kg is outside the plausible range (0, {lim.mass:g}] kg",
        )
    com = _vec(path, "object.com", obj["com"], 3) if "com" in obj else (0.0, 0.0, 0.0)
    board = Board(shape, tuple(size), float(mass), com)  # type: ignore[arg-type]
    if not board.contains(np.array(com)):
        raise TaskFileError(path, "object.com", "centre of mass is outside the board")
    return board


def _start(path: str, start: Any) -> dict[str, float]:
    """The ``start`` mapping {joint: rad}, every angle within the URDF joint limits."""
    from forceplan.planner.model.robot import ARM_JOINTS, load_baxter

    if not isinstance(start, dict):
        raise TaskFileError(
            path, "start", f"expected a mapping {{joint_name: angle}} or null, got {short(start)}"
        )
    names = set(ARM_JOINTS["left"]) | set(ARM_JOINTS["right"])
    bad = _unknown(start, names)
    if bad:
        raise TaskFileError(path, f"start.{bad}", "unknown arm joint")
    out = {k: _num(path, f"start.{k}", v) for k, v in start.items()}
    if out:
        robot = load_baxter()
        for arm, joints in ARM_JOINTS.items():
            lo, hi = robot.arms[arm].lower, robot.arms[arm].upper
            for j, n in enumerate(joints):
                if n in out and not lo[j] - 1e-9 <= out[n] <= hi[j] + 1e-9:
                    raise TaskFileError(
                        path,
                        f"start.{n}",
                        f"{out[n]:.6g} rad is outside the joint limits "
                        f"[{lo[j]:.4f}, {hi[j]:.4f}] rad",
                    )
    return out


def _force(path: str, i: int, fr: Any, board: Board, lim: Any) -> Force:
    fn = f"forces[{i}]"
    if not isinstance(fr, dict):
        raise TaskFileError(
            path, fn, f"expected a mapping with kind, point, force, got {short(fr)}"
        )
    bad = _unknown(fr, {"kind", "point", "force", "torque"})
    if bad:
        raise TaskFileError(path, f"{fn}.{bad}", "unknown key")
    for key in ("kind", "point", "force"):
        if key not in fr:
            raise TaskFileError(path, f"{fn}.{key}", "missing")
    kind = fr["kind"]
    if not isinstance(kind, str) or kind not in KINDS:
        raise TaskFileError(path, f"{fn}.kind", f"unknown kind {short(kind)} (drill or cut)")
    p = _vec(path, f"{fn}.point", fr["point"], 3)
    if not board.contains(np.array(p)):
        raise TaskFileError(path, f"{fn}.point", f"point {list(p)} is off the board")
    f = _vec(path, f"{fn}.force", fr["force"], 3)
    if math.hypot(*f) > lim.force:
        raise TaskFileError(
            path,
            f"{fn}.force",
            f"magnitude {math.hypot(*f):.6g} N is over the plausible {lim.force:g} N",
        )
    t = _vec(path, f"{fn}.torque", fr["torque"], 3) if "torque" in fr else (0.0, 0.0, 0.0)
    if math.hypot(*t) > lim.torque:
        raise TaskFileError(
            path,
            f"{fn}.torque",
            f"magnitude {math.hypot(*t):.6g} N·m is over the plausible {lim.torque:g} N·m",
        )
    return Force(kind, p, f, t)  # type: ignore[arg-type]


def task_from_dict(
    d: Any,
    path: str = "<task>",
    default_board: Board | None = None,
    default_pose: tuple[float, ...] | None = None,
) -> Task:
    """Validate and normalise a task mapping (the task file format).

    Every value must be of the right type and within the plausibility limits of
    configs/defaults.yaml ``limits`` (board size, thickness and mass, force and
    torque magnitudes, number of forces, pose position, start joints within the
    URDF limits, ``name`` / ``category`` strings of bounded length, ``category``
    one of :data:`forceplan.planner.taskgen.CATEGORIES`).

    Raises:
        TaskFileError: naming the file and the field.
    """
    from forceplan.planner import config as cfg
    from forceplan.planner.taskgen import CATEGORIES

    if not isinstance(d, dict):
        raise TaskFileError(
            path, "<root>", "expected a mapping with keys object, pose, start, forces"
        )
    unknown = _unknown(d, {"object", "pose", "pose_region", "start", "forces", "category", "name"})
    if unknown:
        raise TaskFileError(path, unknown, "unknown key")
    defaults = cfg.load_defaults()
    lim = defaults.limits
    name = (
        _text(path, "name", d["name"], lim.text_length)
        if d.get("name") is not None
        else (Path(path).stem if path != "<task>" else "task")
    )
    category = ""
    if d.get("category") is not None:
        category = _text(path, "category", d["category"], lim.text_length)
        if category not in CATEGORIES:
            raise TaskFileError(
                path,
                "category",
                f"unknown category {short(category)}; one of {', '.join(CATEGORIES)}",
            )
    obj = d.get("object")
    if obj is None:
        board = default_board or defaults.board("box", None)
    else:
        board = _board(path, obj, defaults, lim)
    pose: tuple[float, ...] | str
    if isinstance(d.get("pose"), str):
        if d["pose"] != "auto":
            raise TaskFileError(
                path, "pose", f"expected a list of 7 numbers or 'auto', got {short(d['pose'])}"
            )
        pose = "auto"
    elif "pose" in d and d["pose"] is not None:
        pose = _vec(path, "pose", d["pose"], 7)
    else:
        pose = tuple(default_pose or defaults.pose)
    if not isinstance(pose, str):
        for i in range(3):
            if abs(pose[i]) > lim.workspace:
                raise TaskFileError(
                    path,
                    f"pose[{i}]",
                    f"{pose[i]:.6g} m is outside the plausible workspace (|x|, |y|, |z| <= {lim.workspace:g} m)",
                )
        qn = math.hypot(*pose[3:])
        if abs(qn - 1.0) > QUAT_TOL:
            raise TaskFileError(path, "pose", f"quaternion is not normalised (norm {qn:.10g})")
    region = None
    if d.get("pose_region") is not None:
        from forceplan.planner.model.pose_region import region_from_dict

        region = region_from_dict(
            d["pose_region"],
            "pose_region",
            defaults.pose_region,
            lambda f, r: TaskFileError(path, f, r),
            lim.workspace,
        )
    start = d.get("start")
    if start is not None:
        start = _start(path, start)
    forces_raw = d.get("forces")
    if not isinstance(forces_raw, list) or not forces_raw:
        raise TaskFileError(path, "forces", "expected a non-empty list of forces")
    if len(forces_raw) > lim.forces:
        raise TaskFileError(
            path, "forces", f"{len(forces_raw)} forces; at most {lim.forces} are plausible"
        )
    forces = tuple(_force(path, i, fr, board, lim) for i, fr in enumerate(forces_raw))
    return Task(board, pose, forces, start, name, category, pose_region=region)


def load_task(path: str | Path) -> Task:
    """Read a YAML or JSON task file (``.json``: JSON, anything else: YAML).

    The file is read with :mod:`forceplan.planner.safeload` (size, text, nesting, alias and
    duplicate-key checks) and validated with :func:`task_from_dict`.

    Raises:
        TaskFileError: the file is missing, unreadable or malformed.
    """
    from forceplan.planner import config as cfg

    p = str(path)
    d = load_data(p, cfg.load_defaults().limits.task_file_bytes)
    return task_from_dict(d, p)
