"""The plan file (``forceplan.plan/1``) as typed, immutable values, and its validation.

:class:`Plan` is the only place that knows the format: :meth:`Plan.to_dict` writes the
plan file's content (key order fixed, so that files compare byte-wise) and
:meth:`Plan.from_dict` reads it back after :func:`validate_plan`'s deep checks. For a
dict read from a plan file, ``Plan.from_dict(d).to_dict() == d``; keys the format does
not name are kept (``extra``) and written after the named ones. Numbers are kept as the
file gives them (an integer stays an integer), so nothing changes on the way through.

Poses are ``[x y z qx qy qz qw]`` (m, unit quaternion); joint positions map the URDF
arm joint names to angles [rad].
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from forceplan.planner import safeload
from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.robot import ARM_JOINTS, ARMS
from forceplan.planner.task import QUAT_TOL, Task, task_from_dict

#: The plan file's ``format``.
FORMAT = "forceplan.plan/1"

ARM_NAMES = set(ARM_JOINTS["left"]) | set(ARM_JOINTS["right"])
#: The values of a segment's ``holding``.
HOLDING = ("none", "both", "left", "right")


def _extra(d: Mapping[str, Any], known: tuple[str, ...]) -> dict[str, Any]:
    """The keys of ``d`` the format does not name, deep-copied, in file order."""
    return {k: copy.deepcopy(v) for k, v in d.items() if k not in known}


def _with_extra(out: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    out.update(copy.deepcopy(dict(extra)))
    return out


@dataclass(frozen=True)
class Grasp:
    """A gripper's grasp on the object.

    Attributes:
        pose_in_object: Gripper frame in the object frame [x y z qx qy qz qw]. Shape (7,).
        extra: Keys of the file's grasp object beyond ``pose_in_object``.
    """

    pose_in_object: tuple[float, ...]
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("pose_in_object",)

    def to_dict(self) -> dict[str, Any]:
        """``{"pose_in_object": [7 numbers]}``."""
        return _with_extra({"pose_in_object": list(self.pose_in_object)}, self.extra)

    @classmethod
    def from_dict(cls, d: Any, path: str = "<plan>", where: str = "grasp") -> Grasp:
        """Check and read a grasp object.

        Raises:
            TaskFileError: A malformed field, named under ``where``.
        """
        _checker(path).grasp(d, where)
        return cls._read(d)

    @classmethod
    def _read(cls, d: Mapping[str, Any]) -> Grasp:
        return cls(tuple(d["pose_in_object"]), _extra(d, cls._KEYS))


def _grasps_dict(gs: Mapping[str, Grasp]) -> dict[str, Any]:
    return {a: g.to_dict() for a, g in gs.items()}


def _read_grasps(d: Mapping[str, Any]) -> dict[str, Grasp]:
    return {a: Grasp._read(g) for a, g in d.items()}


@dataclass(frozen=True)
class Waypoint:
    """One state of a segment.

    Attributes:
        joint_positions: All 14 arm joints {name: rad}.
        object_pose: Object pose in ``base`` [x y z qx qy qz qw]. Shape (7,).
        t: Time from the trajectory's start [s] (timed plans), else None.
        extra: Keys beyond the format's.
    """

    joint_positions: Mapping[str, float]
    object_pose: tuple[float, ...]
    t: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("joint_positions", "object_pose", "t")

    def to_dict(self) -> dict[str, Any]:
        """``{"joint_positions", "object_pose"[, "t"]}``."""
        out: dict[str, Any] = {
            "joint_positions": dict(self.joint_positions),
            "object_pose": list(self.object_pose),
        }
        if self.t is not None:
            out["t"] = self.t
        return _with_extra(out, self.extra)

    @classmethod
    def from_dict(cls, d: Any, path: str = "<plan>", where: str = "waypoint") -> Waypoint:
        """Check and read a waypoint.

        Raises:
            TaskFileError: A malformed field, named under ``where``.
        """
        _checker(path).waypoint(d, where, -math.inf)
        return cls._read(d)

    @classmethod
    def _read(cls, d: Mapping[str, Any]) -> Waypoint:
        return cls(
            dict(d["joint_positions"]), tuple(d["object_pose"]), d.get("t"), _extra(d, cls._KEYS)
        )


@dataclass(frozen=True)
class Segment:
    """A piece of a trajectory during which the same gripper(s) hold the object.

    Attributes:
        holding: ``none`` (held at its pose by someone else), ``both``, ``left`` or ``right``.
        grasps: arm -> grasp of each holding arm; None when the file has no ``grasps`` key.
        free_grasps: arm -> grasps a free gripper leaves or approaches (its fingers may
            touch the board on their approach lines); None when the file has no such key.
        waypoints: The states, in order (at least one).
        extra: Keys beyond the format's.
    """

    holding: str
    grasps: Mapping[str, Grasp] | None
    free_grasps: Mapping[str, tuple[Grasp, ...]] | None
    waypoints: tuple[Waypoint, ...]
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("holding", "grasps", "free_grasps", "waypoints")

    @property
    def holding_arms(self) -> tuple[str, ...]:
        """The arms that hold the object, in ARMS order."""
        return {"none": (), "both": tuple(ARMS)}.get(self.holding, (self.holding,))

    def to_dict(self) -> dict[str, Any]:
        """``{"holding"[, "grasps"][, "free_grasps"], "waypoints"}``."""
        out: dict[str, Any] = {"holding": self.holding}
        if self.grasps is not None:
            out["grasps"] = _grasps_dict(self.grasps)
        if self.free_grasps is not None:
            out["free_grasps"] = {
                a: [g.to_dict() for g in gs] for a, gs in self.free_grasps.items()
            }
        out["waypoints"] = [w.to_dict() for w in self.waypoints]
        return _with_extra(out, self.extra)

    @classmethod
    def from_dict(cls, d: Any, path: str = "<plan>", where: str = "segment") -> Segment:
        """Check and read a segment (its waypoints' ``t`` must not decrease).

        Raises:
            TaskFileError: A malformed field, named under ``where``.
        """
        _checker(path).segment(d, where, -math.inf)
        return cls._read(d)

    @classmethod
    def _read(cls, d: Mapping[str, Any]) -> Segment:
        free = None
        if "free_grasps" in d:
            free = {a: tuple(Grasp._read(g) for g in gs) for a, gs in d["free_grasps"].items()}
        return cls(
            d["holding"],
            _read_grasps(d["grasps"]) if "grasps" in d else None,
            free,
            tuple(Waypoint._read(w) for w in d["waypoints"]),
            _extra(d, cls._KEYS),
        )


@dataclass(frozen=True)
class Trajectory:
    """The motion between two consecutive elements of the chain Q = (q_0, q_1 … q_p).

    ``from_index``/``to_index`` are the file's ``from``/``to``: q_0 is the task's start,
    q_k for k >= 1 is ``configurations[k - 1]``.

    Attributes:
        from_index: Index of the element it leaves.
        to_index: Index of the element it reaches.
        segments: The segments, in order.
        duration_s: Its duration [s] (timed plans), else None.
        extra: Keys beyond the format's.
    """

    from_index: int
    to_index: int
    segments: tuple[Segment, ...]
    duration_s: float | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("from", "to", "duration_s", "segments")

    def to_dict(self) -> dict[str, Any]:
        """``{"from", "to"[, "duration_s"], "segments"}``."""
        out: dict[str, Any] = {"from": self.from_index, "to": self.to_index}
        if self.duration_s is not None:
            out["duration_s"] = self.duration_s
        out["segments"] = [s.to_dict() for s in self.segments]
        return _with_extra(out, self.extra)

    @classmethod
    def from_dict(cls, d: Any, path: str = "<plan>", where: str = "trajectory") -> Trajectory:
        """Check and read a trajectory.

        Raises:
            TaskFileError: A malformed field, named under ``where``.
        """
        _checker(path).trajectory(d, where)
        return cls._read(d)

    @classmethod
    def _read(cls, d: Mapping[str, Any]) -> Trajectory:
        return cls(
            d["from"],
            d["to"],
            tuple(Segment._read(s) for s in d["segments"]),
            d.get("duration_s"),
            _extra(d, cls._KEYS),
        )


@dataclass(frozen=True)
class Configuration:
    """One configuration q_i of the plan: grasps and arm joints that resist some forces.

    Attributes:
        forces: Indices into the task's forces that it resists, in order.
        object_pose: Object pose in ``base`` [x y z qx qy qz qw]. Shape (7,).
        grasps: arm -> grasp (both arms).
        joint_positions: All 14 arm joints {name: rad}.
        extra: Keys beyond the format's.
    """

    forces: tuple[int, ...]
    object_pose: tuple[float, ...]
    grasps: Mapping[str, Grasp]
    joint_positions: Mapping[str, float]
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = ("forces", "object_pose", "grasps", "joint_positions")

    @property
    def holding_arms(self) -> tuple[str, ...]:
        """The arms with a grasp, in ARMS order."""
        return tuple(a for a in ARMS if a in self.grasps)

    def to_dict(self) -> dict[str, Any]:
        """``{"forces", "object_pose", "grasps", "joint_positions"}``."""
        return _with_extra(
            {
                "forces": list(self.forces),
                "object_pose": list(self.object_pose),
                "grasps": _grasps_dict(self.grasps),
                "joint_positions": dict(self.joint_positions),
            },
            self.extra,
        )

    @classmethod
    def from_dict(
        cls,
        d: Any,
        path: str = "<plan>",
        where: str = "configuration",
        n_forces: int | None = None,
    ) -> Configuration:
        """Check and read a configuration.

        Args:
            d: The configuration object.
            path: The file, for messages.
            where: Its field path, for messages.
            n_forces: The task's number of forces (force indices are checked against
                it); None: only non-negative.

        Raises:
            TaskFileError: A malformed field, named under ``where``.
        """
        _checker(path).configuration(d, where, n_forces)
        return cls._read(d)

    @classmethod
    def _read(cls, d: Mapping[str, Any]) -> Configuration:
        return cls(
            tuple(d["forces"]),
            tuple(d["object_pose"]),
            _read_grasps(d["grasps"]),
            dict(d["joint_positions"]),
            _extra(d, cls._KEYS),
        )


@dataclass(frozen=True)
class Plan:
    """A plan file's content (SPEC section 3).

    Build one with :meth:`from_parts` (a planner's result) or :meth:`from_dict` (a file's
    content, validated); write it with :meth:`to_dict`.

    Attributes:
        task: The task as planned (the task file's mapping, normalised; read-only).
        configurations: The stable sequence Q (at least one configuration).
        gripper_moves: Regrasps counted per gripper between consecutive configurations.
        planner: The layer-1 planner (None: the file names none).
        seed: The seed (None: the file gives none).
        trajectories: The regrasp motions; None for a plan without motion (layer 1).
        timing_s: Planning time per layer [s] (``stable_sequence``,
            ``sample_intersections``, ``connect``); None when absent.
        stats: Layer-1 statistics (``stability_checks``, ``samples``, ...); None when absent.
        start: The start q_0 {joint: rad} when the task gave one, else None.
        extra: Top-level keys beyond the format's.
    """

    task: Mapping[str, Any]
    configurations: tuple[Configuration, ...]
    gripper_moves: int
    planner: str | None = None
    seed: int | None = None
    trajectories: tuple[Trajectory, ...] | None = None
    timing_s: Mapping[str, float] | None = None
    stats: Mapping[str, Any] | None = None
    start: Mapping[str, float] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = (
        "format",
        "task",
        "planner",
        "seed",
        "configurations",
        "gripper_moves",
        "trajectories",
        "timing_s",
        "stats",
        "start",
    )

    @property
    def format(self) -> str:
        """The plan file format, :data:`FORMAT`."""
        return FORMAT

    @property
    def has_motion(self) -> bool:
        """Whether the plan claims its motion (it has a ``trajectories`` list, even empty)."""
        return self.trajectories is not None

    def task_model(self) -> Task:
        """The plan's task as a :class:`forceplan.planner.task.Task`.

        Raises:
            TaskFileError: The task is malformed (not for a plan from :meth:`from_dict`).
        """
        return task_from_dict(copy.deepcopy(dict(self.task)), "<plan>:task")

    @classmethod
    def from_parts(
        cls,
        task: Task | Mapping[str, Any],
        planner: str,
        seed: int,
        configurations: Sequence[Configuration],
        gripper_moves: int,
        trajectories: Sequence[Trajectory] | None = None,
        timing_s: Mapping[str, float] | None = None,
        start: Mapping[str, float] | None = None,
        stats: Mapping[str, Any] | None = None,
    ) -> Plan:
        """A plan from a planner's result (not validated: the planner's own values).

        Args:
            task: The task as planned (a :class:`Task` is written with ``Task.to_dict``).
            planner: Layer-1 planner name.
            seed: Seed used.
            configurations: The stable sequence.
            gripper_moves: Its gripper moves.
            trajectories: The regrasp motions, None for layer 1 alone.
            timing_s: Planning time per layer [s].
            start: q_0 {joint: rad}; None or empty: the task gave none (no ``start`` key).
            stats: Layer-1 statistics.
        """
        t = task.to_dict() if isinstance(task, Task) else task
        return cls(
            task=copy.deepcopy(dict(t)),
            configurations=tuple(configurations),
            gripper_moves=gripper_moves,
            planner=planner,
            seed=seed,
            trajectories=None if trajectories is None else tuple(trajectories),
            timing_s=None if timing_s is None else dict(timing_s),
            stats=None if stats is None else copy.deepcopy(dict(stats)),
            start=dict(start) if start else None,
        )

    def to_dict(self) -> dict[str, Any]:
        """The plan file's content: ``format``, ``task``, ``planner``, ``seed``,
        ``configurations``, ``gripper_moves``, then ``trajectories``, ``timing_s``,
        ``stats`` and ``start`` where present, in this order (a fresh, deep copy)."""
        out: dict[str, Any] = {"format": FORMAT, "task": copy.deepcopy(dict(self.task))}
        if self.planner is not None:
            out["planner"] = self.planner
        if self.seed is not None:
            out["seed"] = self.seed
        out["configurations"] = [c.to_dict() for c in self.configurations]
        out["gripper_moves"] = self.gripper_moves
        if self.trajectories is not None:
            out["trajectories"] = [t.to_dict() for t in self.trajectories]
        if self.timing_s is not None:
            out["timing_s"] = dict(self.timing_s)
        if self.stats is not None:
            out["stats"] = copy.deepcopy(dict(self.stats))
        if self.start is not None:
            out["start"] = dict(self.start)
        return _with_extra(out, self.extra)

    @classmethod
    def from_dict(cls, d: Any, path: str = "<plan>") -> Plan:
        """Validate a plan file's content (:func:`validate_plan`) and read it.

        Args:
            d: The parsed JSON.
            path: The file, for messages.

        Raises:
            TaskFileError: The first malformed field, named (``configurations[2].grasps.left``).
        """
        validate_plan(d, path)
        return cls(
            task=copy.deepcopy(d["task"]),
            configurations=tuple(Configuration._read(c) for c in d["configurations"]),
            gripper_moves=d["gripper_moves"],
            planner=d.get("planner"),
            seed=d.get("seed"),
            trajectories=tuple(Trajectory._read(t) for t in d["trajectories"])
            if "trajectories" in d
            else None,
            timing_s=dict(d["timing_s"]) if "timing_s" in d else None,
            stats=copy.deepcopy(d["stats"]) if "stats" in d else None,
            start=dict(d["start"]) if "start" in d else None,
            extra=_extra(d, cls._KEYS),
        )


class _Checker:
    """Field checks of one plan file; every failure is a TaskFileError naming the field."""

    def __init__(self, path: str, workspace: float, text_length: int) -> None:
        self.path = path
        self.workspace = workspace
        self.text_length = text_length

    def fail(self, field: str, reason: str) -> TaskFileError:
        return TaskFileError(self.path, field, reason)

    def obj(self, v: Any, field: str, required: tuple[str, ...] = ()) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(field, f"expected an object, got {safeload.short(v)}")
        for k in required:
            if k not in v:
                raise self.fail(safeload.join_field(field, k), "missing")
        return v

    def list_(self, v: Any, field: str, nonempty: bool = False) -> list[Any]:
        if not isinstance(v, list):
            raise self.fail(field, f"expected a list, got {safeload.short(v)}")
        if nonempty and not v:
            raise self.fail(field, "expected a non-empty list")
        return v

    def num(self, v: Any, field: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(field, f"not a number: {safeload.short(v)}")
        try:
            x = float(v)
        except OverflowError:
            raise self.fail(field, "number out of range") from None
        if not math.isfinite(x):
            raise self.fail(field, f"not a finite number: {safeload.short(v)}")
        return x

    def int_(self, v: Any, field: str, lo: int = 0, hi: int | None = None) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(field, f"not an integer: {safeload.short(v)}")
        if v < lo or (hi is not None and v > hi):
            span = f"{lo}..{hi}" if hi is not None else f">= {lo}"
            raise self.fail(field, f"{safeload.short(v)} is out of range ({span})")
        return v

    def text(self, v: Any, field: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(field, f"expected a non-empty string, got {safeload.short(v)}")
        if len(v) > self.text_length:
            raise self.fail(field, f"longer than {self.text_length} characters")
        return v

    def pose(self, v: Any, field: str, placed: bool = True) -> None:
        """[x y z qx qy qz qw]: finite, a unit quaternion, (``placed``) inside the workspace."""
        if not isinstance(v, list) or len(v) != 7:
            raise self.fail(field, f"expected a list of 7 numbers, got {safeload.short(v)}")
        x = [self.num(e, f"{field}[{i}]") for i, e in enumerate(v)]
        if placed and max(abs(c) for c in x[:3]) > self.workspace:
            raise self.fail(
                field,
                f"position outside the plausible workspace (|x|, |y|, |z| <= {self.workspace:g} m)",
            )
        qn = math.hypot(*x[3:])
        if abs(qn - 1.0) > QUAT_TOL:
            raise self.fail(field, f"quaternion is not normalised (norm {qn:.10g})")

    def joints(self, v: Any, field: str, complete: bool = True) -> None:
        """{joint: rad} of the arm joints (all 14 when ``complete``), finite numbers."""
        jp = self.obj(v, field)
        for k, val in jp.items():
            if k not in ARM_NAMES:
                raise self.fail(safeload.join_field(field, k), "unknown arm joint")
            self.num(val, safeload.join_field(field, k))
        if complete:
            for arm in ARMS:
                for n in ARM_JOINTS[arm]:
                    if n not in jp:
                        raise self.fail(f"{field}.{n}", "missing")

    def grasp(self, v: Any, field: str) -> None:
        g = self.obj(v, field, ("pose_in_object",))
        self.pose(g["pose_in_object"], f"{field}.pose_in_object", placed=False)

    def grasps(self, v: Any, field: str, both: bool) -> dict[str, Any]:
        gs = self.obj(v, field)
        for a in gs:
            if a not in ARMS:
                raise self.fail(safeload.join_field(field, a), "unknown arm (left or right)")
        for a in ARMS:
            if a in gs:
                self.grasp(gs[a], f"{field}.{a}")
            elif both:
                raise self.fail(f"{field}.{a}", "missing")
        return gs

    def configuration(self, conf: Any, f: str, n_forces: int | None) -> None:
        """One entry of ``configurations``; force indices in 0..n_forces-1 (None: >= 0)."""
        self.obj(conf, f, Configuration._KEYS)
        hi = None if n_forces is None else n_forces - 1
        for k, fi in enumerate(self.list_(conf["forces"], f"{f}.forces")):
            self.int_(fi, f"{f}.forces[{k}]", 0, hi)
        self.pose(conf["object_pose"], f"{f}.object_pose")
        self.grasps(conf["grasps"], f"{f}.grasps", both=True)
        self.joints(conf["joint_positions"], f"{f}.joint_positions")

    def trajectory(self, traj: Any, f: str) -> None:
        """One entry of ``trajectories``: from/to indices into Q (q_0 the start), segments,
        waypoints with full joints and an object pose, optional non-decreasing ``t``."""
        self.obj(traj, f, ("from", "to", "segments"))
        # indices outside the chain 0..n_confs are a claim for the verifier to report
        self.int_(traj["from"], f"{f}.from", 0)
        self.int_(traj["to"], f"{f}.to", 0)
        if "duration_s" in traj and self.num(traj["duration_s"], f"{f}.duration_s") < 0:
            raise self.fail(f"{f}.duration_s", "negative duration")
        t_prev = -math.inf
        for si, seg in enumerate(self.list_(traj["segments"], f"{f}.segments")):
            t_prev = self.segment(seg, f"{f}.segments[{si}]", t_prev)

    def segment(self, seg: Any, sf: str, t_prev: float) -> float:
        """One segment; returns the last waypoint time seen (``t_prev`` when untimed)."""
        self.obj(seg, sf, ("holding", "waypoints"))
        if seg["holding"] not in HOLDING:
            raise self.fail(
                f"{sf}.holding",
                f"expected one of {', '.join(HOLDING)}, got {safeload.short(seg['holding'])}",
            )
        if "grasps" in seg:
            self.grasps(seg["grasps"], f"{sf}.grasps", both=False)
        if "free_grasps" in seg:
            fg = self.obj(seg["free_grasps"], f"{sf}.free_grasps")
            for a, gs in fg.items():
                af = safeload.join_field(f"{sf}.free_grasps", a)
                if a not in ARMS:
                    raise self.fail(af, "unknown arm (left or right)")
                for gi, g in enumerate(self.list_(gs, af)):
                    self.grasp(g, f"{af}[{gi}]")
        for wi, w in enumerate(self.list_(seg["waypoints"], f"{sf}.waypoints")):
            t_prev = self.waypoint(w, f"{sf}.waypoints[{wi}]", t_prev)
        return t_prev

    def waypoint(self, w: Any, wf: str, t_prev: float) -> float:
        """One waypoint; its ``t`` (if any) must be >= 0 and >= ``t_prev``; returns the
        time seen last."""
        self.obj(w, wf, ("joint_positions", "object_pose"))
        self.joints(w["joint_positions"], f"{wf}.joint_positions")
        self.pose(w["object_pose"], f"{wf}.object_pose")
        if "t" not in w:
            return t_prev
        t = self.num(w["t"], f"{wf}.t")
        if t < 0 or t < t_prev:
            raise self.fail(
                f"{wf}.t",
                f"{t:.6g} s: times must be >= 0 and not decrease along a trajectory",
            )
        return t


def _checker(path: str) -> _Checker:
    from forceplan.planner.config import load_defaults

    lim = load_defaults().limits
    return _Checker(path, lim.workspace, lim.text_length)


def validate_plan(d: Any, path: str = "<plan>") -> None:
    """Check a plan dict deeply against the plan file format.

    Every number a consumer reads (configurations, trajectories, ``start``,
    ``gripper_moves``, ``seed``, ``timing_s``) must be a finite number of the
    right shape, poses must have unit quaternions (within :data:`forceplan.planner.task.QUAT_TOL`),
    and the embedded ``task`` must pass :func:`forceplan.planner.task.task_from_dict`
    (its errors are named ``task.<field>``). Claims (joint limits, stability,
    coverage, collisions) are left to ``forceplan verify``.

    Raises:
        TaskFileError: the first malformed field.
    """
    c = _checker(path)
    if not isinstance(d, dict):
        raise TaskFileError(path, "<root>", "expected a JSON object")
    if d.get("format") != FORMAT:
        raise TaskFileError(
            path, "format", f"expected {FORMAT!r}, got {safeload.short(d.get('format'))}"
        )
    c.obj(d.get("task"), "task", ())
    try:
        task = task_from_dict(d["task"], path)
    except TaskFileError as e:
        raise TaskFileError(
            path, "task" if e.field == "<root>" else f"task.{e.field}", e.reason
        ) from None
    n_forces = len(task.forces)
    if "planner" in d:
        c.text(d["planner"], "planner")
    if "seed" in d:
        c.int_(d["seed"], "seed", 0, 2**64 - 1)
    if "gripper_moves" not in d:
        raise TaskFileError(path, "gripper_moves", "missing")
    c.int_(d["gripper_moves"], "gripper_moves", 0)
    confs = c.list_(d.get("configurations"), "configurations", nonempty=True)
    for i, conf in enumerate(confs):
        c.configuration(conf, f"configurations[{i}]", n_forces)
    if "start" in d:
        c.joints(d["start"], "start")
    if "timing_s" in d:
        for k, v in c.obj(d["timing_s"], "timing_s").items():
            if c.num(v, safeload.join_field("timing_s", k)) < 0:
                raise c.fail(safeload.join_field("timing_s", k), "negative time")
    if "stats" in d:
        c.obj(d["stats"], "stats")
    if "execution_s" in d and c.num(d["execution_s"], "execution_s") < 0:
        raise c.fail("execution_s", "negative time")
    if "trajectories" in d:
        for ti, traj in enumerate(c.list_(d["trajectories"], "trajectories")):
            c.trajectory(traj, f"trajectories[{ti}]")


__all__ = [
    "FORMAT",
    "HOLDING",
    "Configuration",
    "Grasp",
    "Plan",
    "Segment",
    "Trajectory",
    "Waypoint",
    "validate_plan",
]
