"""configs/defaults.yaml parsed into frozen dataclasses (the only place raw dicts are read)."""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from forceplan.planner.errors import ForceplanError

if TYPE_CHECKING:  # imported where used: configs_dir() stays cheap for the command line
    from forceplan.planner.model.board import Board
    from forceplan.planner.model.ik import IKOptions
    from forceplan.planner.model.pose_region import PoseRegion
    from forceplan.planner.model.wrench import WrenchBox


def configs_dir() -> Path:
    """The shipped configs folder, package data of ``forceplan.configs`` (``FORCEPLAN_CONFIGS``
    overrides): the repository's ``configs/`` in a checkout, inside the package when installed."""
    env = os.environ.get("FORCEPLAN_CONFIGS")
    if env:
        return Path(env)
    from importlib.resources import files

    return Path(str(files("forceplan.configs")))


@dataclass(frozen=True)
class GraspOptions:
    """Grasp candidates (configs/defaults.yaml ``grasps``; values only from there)."""

    spacing: float
    corner_margin: float
    yaws_deg: tuple[float, ...]
    flips: tuple[int, ...]
    min_separation: float


@dataclass(frozen=True)
class PoseSearchOptions:
    """How layer 1 chooses the board's pose (``forceplan plan --choose-pose``).

    Attributes:
        grid: Candidate poses along (x, y, z, yaw, tilt) of the region
            (:meth:`forceplan.planner.model.pose_region.PoseRegion.grid`).
    """

    grid: tuple[int, int, int, int, int] = (3, 1, 3, 1, 1)


@dataclass(frozen=True)
class TaskGenOptions:
    """Task generator parameters (Sec. IV; configs/defaults.yaml ``tasks``)."""

    drill_force: tuple[float, float]
    cut_force: tuple[float, float]
    edge_margin: float
    random_drills: int
    tick_drills: int
    dc_drills: int
    cut_samples: int
    cut_length: tuple[float, float]
    circle_forces: int
    circle_radius: tuple[float, float]
    disc_drills: int
    disc_radius: tuple[float, float]


@dataclass(frozen=True)
class Limits:
    """Plausibility limits of task and plan files (configs/defaults.yaml ``limits``).

    Attributes:
        task_file_bytes: Largest task file [bytes].
        plan_file_bytes: Largest plan file [bytes].
        nesting_depth: Deepest nesting of lists / mappings in a file.
        box_side: (min, max) of a box board's x and y size [m].
        disc_radius: (min, max) of a disc board's radius [m].
        thickness: (min, max) board thickness the gripper closes on [m].
        mass: Largest board mass [kg] (the smallest is anything above 0).
        force: Largest magnitude of a task force [N].
        torque: Largest magnitude of a task force's torque [N·m].
        forces: Most forces in one task.
        workspace: Largest |x|, |y|, |z| of an object pose in ``base`` [m].
        text_length: Longest ``name``, ``category`` or ``planner`` string [characters].
    """

    task_file_bytes: int
    plan_file_bytes: int
    nesting_depth: int
    box_side: tuple[float, float]
    disc_radius: tuple[float, float]
    thickness: tuple[float, float]
    mass: float
    force: float
    torque: float
    forces: int
    workspace: float
    text_length: int


@dataclass(frozen=True)
class Defaults:
    """Every default of configs/defaults.yaml.

    ``time_limit`` / ``bench_time_limit``: planning budgets of ``forceplan plan`` and of each
    ``bench timing`` task [s]; ``regrasp``: the
    :class:`forceplan.planner.regrasp.types.RegraspOptions`; ``timing``: the
    :class:`forceplan.planner.regrasp.timing.TimingOptions`.
    ``samples``: grasp-pair samples of layer 1 where the candidate set is sampled;
    ``max_exhaustive``: the largest candidate set (reachable, collision-free pairs at the
    pose) that layer 1 takes whole instead of sampling it.
    """

    box_size: tuple[float, float, float]
    disc_size: tuple[float, float]
    masses: dict[str, float]
    default_mass: str
    pose: tuple[float, ...]
    pose_region: PoseRegion
    pose_search: PoseSearchOptions
    grasps: GraspOptions
    wrench_box: WrenchBox
    ik: IKOptions
    samples: int
    max_exhaustive: int
    tasks: TaskGenOptions
    limits: Limits
    time_limit: float
    bench_time_limit: float
    regrasp: Any
    timing: Any = None

    def board(self, shape: str, mass: str | float | None) -> Board:
        """The default board of a shape with a named (light/heavy) or numeric mass."""
        from forceplan.planner.model.board import Board

        if mass is None:
            mass = self.default_mass
        m = self.masses[mass] if isinstance(mass, str) else float(mass)
        size = self.box_size if shape == "box" else self.disc_size
        return Board(shape, tuple(size), m)


def _f2(v: Any) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


class ConfigError(ForceplanError, ValueError):
    """configs/defaults.yaml (or a ``FORCEPLAN_CONFIGS`` copy) cannot be used: the message
    names the file and the field."""


@functools.lru_cache(maxsize=4)
def load_defaults(path: str | None = None) -> Defaults:
    """Parse configs/defaults.yaml.

    Raises:
        ConfigError: the file is missing, not YAML, or a field is missing or bad.
    """
    p = Path(path) if path else configs_dir() / "defaults.yaml"
    try:
        return _load_defaults(p)
    except ConfigError:
        raise
    except KeyError as e:
        raise ConfigError(f"{p}: missing field {e}") from None
    except (OSError, TypeError, ValueError, IndexError, AttributeError) as e:
        raise ConfigError(f"{p}: {e}") from None


def _load_defaults(p: Path) -> Defaults:
    import yaml

    from forceplan.planner.model.ik import IKOptions
    from forceplan.planner.model.pose_region import region_from_dict
    from forceplan.planner.model.wrench import WrenchBox

    try:
        d = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{p}: not YAML{where}: {getattr(e, 'problem', None) or e}") from None
    if not isinstance(d, dict):
        raise ConfigError(f"{p}: a mapping of sections expected")
    g = d["grasps"]
    ik = d["ik"]
    t = d["tasks"]
    lim = d["limits"]
    return Defaults(
        box_size=tuple(float(x) for x in d["board"]["box"]["size"]),  # type: ignore[arg-type]
        disc_size=tuple(float(x) for x in d["board"]["disc"]["size"]),  # type: ignore[arg-type]
        masses={k: float(v) for k, v in d["board"]["masses"].items()},
        default_mass=str(d["board"]["default_mass"]),
        pose=tuple(float(x) for x in d["pose"]),
        pose_region=region_from_dict(
            d["pose_region"], "pose_region", None, lambda f, r: ValueError(f"{p}: {f}: {r}")
        ),
        pose_search=PoseSearchOptions(
            tuple(int(d["pose_search"]["grid"][k]) for k in ("x", "y", "z", "yaw", "tilt"))  # type: ignore[arg-type]
        ),
        grasps=GraspOptions(
            float(g["spacing"]),
            float(g["corner_margin"]),
            tuple(float(x) for x in g["yaws_deg"]),
            tuple(int(x) for x in g["flips"]),
            float(g["min_separation"]),
        ),
        wrench_box=WrenchBox(
            tuple(float(x) for x in d["wrench_box"]["limits"]),  # type: ignore[arg-type]
            float(d["wrench_box"]["palm_push"]),
        ),
        ik=IKOptions(
            int(ik["max_iterations"]),
            float(ik["tolerance"]),
            float(ik["damping"]),
            int(ik["restarts"]),
            int(ik["max_solutions"]),
            float(ik["distinct_threshold"]),
        ),
        samples=int(d["layer1"]["samples"]),
        max_exhaustive=int(d["layer1"]["max_exhaustive"]),
        tasks=TaskGenOptions(
            drill_force=_f2(t["drill_force"]),
            cut_force=_f2(t["cut_force"]),
            edge_margin=float(t["edge_margin"]),
            random_drills=int(t["random_drilling"]["drills"]),
            tick_drills=int(t["tick_drilling"]["drills"]),
            dc_drills=int(t["drilling_cutting"]["drills"]),
            cut_samples=int(t["drilling_cutting"]["cut_samples"]),
            cut_length=_f2(t["drilling_cutting"]["cut_length"]),
            circle_forces=int(t["circle_cutting"]["forces"]),
            circle_radius=_f2(t["circle_cutting"]["radius"]),
            disc_drills=int(t["disc_drilling"]["drills"]),
            disc_radius=_f2(t["disc_drilling"]["radius"]),
        ),
        limits=Limits(
            task_file_bytes=int(lim["task_file_bytes"]),
            plan_file_bytes=int(lim["plan_file_bytes"]),
            nesting_depth=int(lim["nesting_depth"]),
            box_side=_f2(lim["box_side"]),
            disc_radius=_f2(lim["disc_radius"]),
            thickness=_f2(lim["thickness"]),
            mass=float(lim["mass"]),
            force=float(lim["force"]),
            torque=float(lim["torque"]),
            forces=int(lim["forces"]),
            workspace=float(lim["workspace"]),
            text_length=int(lim["text_length"]),
        ),
        time_limit=float(d["planning"]["time_limit"]),
        bench_time_limit=float(d["planning"]["bench_time_limit"]),
        regrasp=_regrasp_options(d["regrasp"], p),
        timing=_timing_options(d["timing"]),
    )


def _timing_options(d: dict[str, Any]) -> Any:
    """The ``timing`` section as TimingOptions."""
    from forceplan.planner.regrasp.timing import TimingOptions

    return TimingOptions(
        acceleration_limits=tuple(float(x) for x in d["acceleration_limits"]),
        gripper_s=float(d["gripper_s"]),
        grid_refine=int(d["grid_refine"]),
        max_slowdown=float(d["max_slowdown"]),
        slowdown_tolerance=float(d["slowdown_tolerance"]),
        verify_tolerance=float(d["verify_tolerance"]),
    )


def _regrasp_options(d: dict[str, Any], path: Path) -> Any:
    """The ``regrasp`` section as RegraspOptions: every field given, no unknown key."""
    from dataclasses import fields

    from forceplan.planner.regrasp.types import RegraspOptions

    names = {f.name: f for f in fields(RegraspOptions)}
    missing = sorted(set(names) - set(d))
    unknown = sorted(set(d) - set(names))
    if missing or unknown:
        raise ConfigError(f"{path}: regrasp: missing {missing}, unknown {unknown}")
    conv: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, list):
            conv[k] = tuple(float(x) for x in v)
        elif isinstance(v, bool) or v is None:
            conv[k] = v
        elif isinstance(v, int) and "int" in str(names[k].type):
            conv[k] = int(v)
        else:
            conv[k] = float(v)
    try:
        return RegraspOptions(**conv)
    except ValueError as e:
        raise ConfigError(f"{path}: {e}") from None
