"""The plan file: building it from a stable sequence and reading it back."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from forceplan.planner import safeload
from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.geometry import se3_to_pose
from forceplan.planner.model.robot import ARM_JOINTS, ARMS
from forceplan.planner.sequence.problem import Layer1Problem, StableSequence
from forceplan.planner.task import QUAT_TOL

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
    if seq.candidates is not None:
        d["stats"]["exhaustive"] = seq.exhaustive
        d["stats"]["candidates"] = seq.candidates
    if seq.pose_search is not None:
        d["stats"]["pose_search"] = seq.pose_search
    return d


def load_plan(path: str | Path) -> dict[str, Any]:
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
    validate_plan(d, p)
    return d


ARM_NAMES = set(ARM_JOINTS["left"]) | set(ARM_JOINTS["right"])
HOLDING = ("none", "both", "left", "right")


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
    from forceplan.planner.config import load_defaults
    from forceplan.planner.task import task_from_dict

    lim = load_defaults().limits
    c = _Checker(path, lim.workspace, lim.text_length)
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
        f = f"configurations[{i}]"
        c.obj(conf, f, ("forces", "object_pose", "grasps", "joint_positions"))
        for k, fi in enumerate(c.list_(conf["forces"], f"{f}.forces")):
            c.int_(fi, f"{f}.forces[{k}]", 0, n_forces - 1)
        c.pose(conf["object_pose"], f"{f}.object_pose")
        c.grasps(conf["grasps"], f"{f}.grasps", both=True)
        c.joints(conf["joint_positions"], f"{f}.joint_positions")
    if "start" in d:
        c.joints(d["start"], "start")
    if "timing_s" in d:
        for k, v in c.obj(d["timing_s"], "timing_s").items():
            if c.num(v, safeload.join_field("timing_s", k)) < 0:
                raise c.fail(safeload.join_field("timing_s", k), "negative time")
    if "trajectories" in d:
        for ti, traj in enumerate(c.list_(d["trajectories"], "trajectories")):
            _check_trajectory(c, traj, f"trajectories[{ti}]")


def _check_trajectory(c: _Checker, traj: Any, f: str) -> None:
    """One entry of ``trajectories``: from/to indices into Q (q_0 the start), segments,
    waypoints with full joints and an object pose, optional non-decreasing ``t``."""
    c.obj(traj, f, ("from", "to", "segments"))
    # indices outside the chain 0..n_confs are a claim for the verifier to report
    c.int_(traj["from"], f"{f}.from", 0)
    c.int_(traj["to"], f"{f}.to", 0)
    if "duration_s" in traj and c.num(traj["duration_s"], f"{f}.duration_s") < 0:
        raise c.fail(f"{f}.duration_s", "negative duration")
    t_prev = -math.inf
    for si, seg in enumerate(c.list_(traj["segments"], f"{f}.segments")):
        sf = f"{f}.segments[{si}]"
        c.obj(seg, sf, ("holding", "waypoints"))
        if seg["holding"] not in HOLDING:
            raise c.fail(
                f"{sf}.holding",
                f"expected one of {', '.join(HOLDING)}, got {safeload.short(seg['holding'])}",
            )
        if "grasps" in seg:
            c.grasps(seg["grasps"], f"{sf}.grasps", both=False)
        if "free_grasps" in seg:
            fg = c.obj(seg["free_grasps"], f"{sf}.free_grasps")
            for a, gs in fg.items():
                af = safeload.join_field(f"{sf}.free_grasps", a)
                if a not in ARMS:
                    raise c.fail(af, "unknown arm (left or right)")
                for gi, g in enumerate(c.list_(gs, af)):
                    c.grasp(g, f"{af}[{gi}]")
        for wi, w in enumerate(c.list_(seg["waypoints"], f"{sf}.waypoints")):
            wf = f"{sf}.waypoints[{wi}]"
            c.obj(w, wf, ("joint_positions", "object_pose"))
            c.joints(w["joint_positions"], f"{wf}.joint_positions")
            c.pose(w["object_pose"], f"{wf}.object_pose")
            if "t" in w:
                t = c.num(w["t"], f"{wf}.t")
                if t < 0 or t < t_prev:
                    raise c.fail(
                        f"{wf}.t",
                        f"{t:.6g} s: times must be >= 0 and not decrease along a trajectory",
                    )
                t_prev = t
