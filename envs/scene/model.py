"""The MuJoCo scene: the Baxter of ``example-robot-data``, a table and the board.

The Baxter URDF references COLLADA (``.DAE``) meshes, which MuJoCo cannot
read. :func:`baxter_mjcf` converts them once to STL with trimesh (+pycollada),
rewrites the URDF (mesh paths; every joint other than the 14 arm joints made
fixed; collision meshes replaced by nothing, the URDF's primitive collision
shapes kept), compiles it with MuJoCo's URDF importer and caches the resulting
MJCF under ``$FORCEPLAN_CACHE/mujoco/`` (default ``~/.cache/forceplan/mujoco``), with
a manifest of sha256 hashes that is checked before the cache is used.

:func:`build_scene` adds, with :class:`mujoco.MjSpec`:

* a table (box) in front of the robot below the board;
* the board, a free body whose frame is the object frame (centre, z along the
  normal), a box or a disc;
* for each arm, a *grip* body under the gripper frame carrying the paper's
  virtual joints (three slides then three hinges along gripper x, y, z) and a
  weld equality that ties it to the board (see :mod:`forceplan.envs.scene.sim`).

Robot bodies carry ``gravcomp=1``: the LP of Eq. 1 bounds ``Jᵀ f`` alone, not
the arm's own weight, and the simulation is built to test that model.
Contacts are disabled in the simulation (the robot never touches the board
except through the grips) and only drawn in pictures.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

# envs/scene/__init__.py has set MUJOCO_GL before this import
import mujoco
import numpy as np

from forceplan.planner.io import cache_root, write_atomic
from forceplan.planner.model.robot import ARM_JOINTS, ARMS, GRIPPER_FRAME, baxter_paths

log = logging.getLogger(__name__)

#: Bump when the conversion changes, so stale caches are rebuilt.
CONVERTER_VERSION = 2

PACKAGE_PREFIX = "package://"

#: Names of the objects the scene adds (bodies, geoms, joints, equalities).
BOARD_BODY = "board"
BOARD_GEOM = "board_geom"
TABLE_GEOM = "table"
VIRTUAL_AXES = ("x", "y", "z")


def grip_body(arm: str) -> str:
    """Name of the grip body of an arm (child of the gripper frame body)."""
    return f"{arm}_grip"


def virtual_joints(arm: str) -> tuple[str, ...]:
    """Names of the 6 virtual joints of an arm's grip: slides x y z, hinges x y z."""
    return tuple(f"{arm}_grip_t{a}" for a in VIRTUAL_AXES) + tuple(
        f"{arm}_grip_r{a}" for a in VIRTUAL_AXES
    )


def grip_weld(arm: str) -> str:
    """Name of the weld equality that ties an arm's grip body to the board."""
    return f"{arm}_grip_weld"


def cache_dir() -> Path:
    """Folder of the converted model: ``$FORCEPLAN_CACHE/mujoco`` or ``~/.cache/forceplan/mujoco``
    (absolute: the MJCF names its meshes by these paths, and the manifest its files)."""
    return (cache_root() / "mujoco").absolute()


def _convert_mesh(src: Path, dst: Path) -> None:
    """One COLLADA mesh to binary STL, in metres (the DAE's unit is applied by trimesh)."""
    import trimesh

    mesh = trimesh.load(str(src), force="mesh", process=False)
    if isinstance(mesh, trimesh.Scene):  # pragma: no cover - force="mesh" concatenates
        mesh = mesh.dump(concatenate=True)
    data = mesh.export(file_type="stl")
    write_atomic(dst, data if isinstance(data, bytes) else data.encode())


def _rewrite_urdf(
    urdf: Path, share: Path, mesh_root: Path, reconvert: bool | frozenset[Path] = False
) -> str:
    """The URDF with STL mesh paths, non-arm joints fixed and collision meshes removed.

    Meshes already in ``mesh_root`` are kept, except every one when ``reconvert`` is True
    and those it names when it is a set of paths."""
    tree = ET.parse(urdf)
    root = tree.getroot()
    arm_joints = {j for arm in ARMS for j in ARM_JOINTS[arm]}
    for joint in root.findall("joint"):
        if joint.get("type") != "fixed" and joint.get("name") not in arm_joints:
            joint.set("type", "fixed")
            for tag in ("axis", "limit", "mimic", "dynamics"):
                for el in joint.findall(tag):
                    joint.remove(el)
    for link in root.findall("link"):
        for col in link.findall("collision"):
            if col.find("geometry/mesh") is not None:
                link.remove(col)
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename", "")
        rel = fn[len(PACKAGE_PREFIX) :] if fn.startswith(PACKAGE_PREFIX) else fn
        src = share / rel
        dst = mesh_root / Path(rel).with_suffix(".stl")
        if reconvert is True or (reconvert and dst in reconvert) or not dst.exists():
            log.info("converting %s", src)
            _convert_mesh(src, dst)
        mesh.set("filename", str(dst))
    for tag in ("transmission", "gazebo"):
        for el in root.findall(tag):
            root.remove(el)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        {
            "fusestatic": "false",
            "discardvisual": "false",
            "strippath": "false",
            "balanceinertia": "true",
        },
    )
    return ET.tostring(root, encoding="unicode")


#: Beside the cached MJCF: the converter version and the sha256 of the MJCF and of every
#: mesh file it names, checked before the cache is used.
MANIFEST = "manifest.json"
#: MJCF files verified against their manifest in this process.
_VERIFIED: set[Path] = set()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _mesh_files(xml: Path) -> list[Path]:
    """The files the MJCF's assets name (absolute paths into the cache)."""
    root = ET.parse(xml).getroot()
    return sorted({Path(el.get("file", "")) for el in root.iter("mesh") if el.get("file")})


def _write_manifest(root: Path, xml: Path) -> None:
    files = {str(xml): _sha256(xml)}
    files.update({str(f): _sha256(f) for f in _mesh_files(xml)})
    manifest = {"converter_version": CONVERTER_VERSION, "sha256": files}
    write_atomic(root / MANIFEST, json.dumps(manifest, indent=1) + "\n")


def _manifest_problem(root: Path, xml: Path) -> tuple[str | None, bool | frozenset[Path]]:
    """Why the cached MJCF in ``root`` cannot be used (None when it can) and which meshes
    to convert again: every one (True) without a usable manifest (none, a damaged one,
    another converter version), else those missing or not of their recorded hash."""
    try:
        manifest = json.loads((root / MANIFEST).read_text())
        version, files = manifest["converter_version"], manifest["sha256"]
        if not isinstance(files, dict) or str(xml) not in files:
            raise KeyError("the MJCF is not listed")
    except FileNotFoundError:
        return "no manifest", True
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        return f"manifest unreadable: {type(e).__name__}: {e}", True
    if version != CONVERTER_VERSION:
        return f"converter version {version!r}, expected {CONVERTER_VERSION}", True
    bad: list[Path] = []
    for name, digest in files.items():
        try:
            ok = _sha256(Path(name)) == digest
        except OSError:
            ok = False
        if not ok:
            bad.append(Path(name))
    if not bad:
        return None, frozenset()
    why = f"{bad[0]} missing or not of its recorded sha256"
    if len(bad) > 1:
        why += f", and {len(bad) - 1} more files"
    return why, frozenset(bad) - {xml}


def _compile_urdf(
    urdf: Path, share: Path, root: Path, reconvert: bool | frozenset[Path]
) -> mujoco.MjModel:
    """The rewritten URDF (:func:`_rewrite_urdf`, written to ``root``) compiled by MuJoCo."""
    text = _rewrite_urdf(urdf, share, root / "meshes", reconvert=reconvert)
    root.mkdir(parents=True, exist_ok=True)
    tmp_urdf = root / "baxter.urdf"
    write_atomic(tmp_urdf, text.encode())
    return mujoco.MjModel.from_xml_path(str(tmp_urdf))


def baxter_mjcf() -> Path:
    """Path of the cached MJCF of the Baxter (built on first use).

    The cache is used only when the MJCF and every mesh file it names match the sha256
    recorded in its manifest (checked once per process, about 40 ms); otherwise (a damaged
    or missing file, an older cache) it is rebuilt in place, converting again the meshes
    that do not match (every one without a usable manifest).
    Every file is replaced atomically and the manifest written last, so processes sharing a
    cold or damaged cache each end with a whole, matching one.

    Returns:
        The MJCF file; its meshes are absolute paths to STL files in the cache.
    """
    share, urdf, _ = baxter_paths()
    digest = hashlib.sha256(urdf.read_bytes() + str(CONVERTER_VERSION).encode()).hexdigest()[:12]
    root = cache_dir() / f"baxter-{digest}"
    out = root / "baxter.xml"
    if out in _VERIFIED:
        return out
    why, reconvert = _manifest_problem(root, out) if out.exists() else (None, False)
    if why is None and out.exists():
        _VERIFIED.add(out)
        return out
    if why is not None:
        level = logging.INFO if why == "no manifest" else logging.WARNING
        log.log(level, "discarded cached MuJoCo model %s (%s); rebuilding it", out, why)
    log.info("building the MuJoCo Baxter in %s", root)
    try:
        model = _compile_urdf(urdf, share, root, reconvert)
    except ValueError as e:  # a damaged mesh kept from an earlier build: convert them all
        log.warning("MuJoCo Baxter in %s did not compile (%s); converting every mesh", root, e)
        model = _compile_urdf(urdf, share, root, reconvert=True)
    fd, tmp = tempfile.mkstemp(dir=root, suffix=".xml")
    os.close(fd)
    try:
        mujoco.mj_saveLastXML(tmp, model)
        xml = Path(tmp).read_text()
    finally:
        Path(tmp).unlink(missing_ok=True)
    del model
    write_atomic(out, xml.encode())
    _write_manifest(root, out)
    _VERIFIED.add(out)
    return out


def _default_box_size() -> tuple[float, ...]:
    """The configs' box board size (configs/defaults.yaml ``board.box.size``) [m]."""
    from forceplan.planner.config import load_defaults

    return tuple(load_defaults().box_size)


def _table() -> tuple[float, tuple[float, float], tuple[float, float]]:
    """(top z, centre (x, y), extent (x, y)) of the table of configs/scene.yaml [m], the
    obstacle named ``table`` the motion planner avoids; drawn as a visual only."""
    from forceplan.planner.model.collision import load_scene

    for o in load_scene().obstacles:
        if o.name == "table":
            c, sz = o.center, o.size
            return (c[2] + sz[2] / 2, (c[0], c[1]), (sz[0], sz[1]))
    return (-0.20, (0.80, 0.0), (0.80, 1.20))  # a scene without a table: one out of reach


@dataclass(frozen=True)
class SceneOptions:
    """What the scene contains.

    Attributes:
        board_shape: ``box`` or ``disc``.
        board_size: box (x, y, thickness); disc (radius, thickness) [m]; default the
            configs' box.
        table_top: Height of the table top in ``base`` [m]; the table defaults to
            configs/scene.yaml's ``table`` obstacle, the one the motion planner avoids.
        table_center: Table centre (x, y) in ``base`` [m].
        table_size: Table top (x, y) extent [m].
        timestep: Simulation step [s].
        grip_solref: solref (time constant [s], damping ratio) of the grip welds.
    """

    board_shape: str = "box"
    board_size: tuple[float, ...] = field(default_factory=lambda: _default_box_size())
    table_top: float = field(default_factory=lambda: _table()[0])
    table_center: tuple[float, float] = field(default_factory=lambda: _table()[1])
    table_size: tuple[float, float] = field(default_factory=lambda: _table()[2])
    timestep: float = 0.001
    grip_solref: tuple[float, float] = (0.004, 1.0)


# Colours of the robot meshes, by URDF mesh file stem.
_COLOURS = {
    "darkred": (0.55, 0.1, 0.1, 1.0),
    "grey": (0.35, 0.35, 0.38, 1.0),
    "dark": (0.12, 0.12, 0.12, 1.0),
}


def _robot_colour(mesh_name: str) -> tuple[float, ...]:
    n = mesh_name.lower()
    if re.search(r"(s0|s1|e0|e1|w0|w1|base_link|pedestal)", n):
        return _COLOURS["darkred"]
    if "gripper" in n or "finger" in n or "tip" in n or "w2" in n:
        return _COLOURS["dark"]
    return _COLOURS["grey"]


def build_spec(options: SceneOptions | None = None) -> mujoco.MjSpec:
    """The scene as an editable :class:`mujoco.MjSpec` (not compiled)."""
    spec = mujoco.MjSpec.from_file(str(baxter_mjcf()))
    options = options or SceneOptions()
    spec.option.timestep = options.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = np.array([0.0, 0.0, -9.81])
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    # robot: weightless (gravcomp), visual meshes coloured, no contacts
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for geom in spec.geoms:
        geom.contype = 0
        geom.conaffinity = 0
        if geom.type == mujoco.mjtGeom.mjGEOM_MESH:
            geom.rgba = np.array(_robot_colour(geom.meshname))
            geom.group = 1
        else:
            geom.group = 3  # primitive collision shapes: hidden in pictures
    world = spec.worldbody
    # lights and floor
    world.add_light(pos=[1.0, 0.0, 2.5], dir=[-0.3, 0.0, -1.0], diffuse=[0.7, 0.7, 0.7])
    world.add_light(pos=[2.0, 1.5, 1.5], dir=[-1.0, -0.7, -0.6], diffuse=[0.35, 0.35, 0.35])
    floor_z = -0.93
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3, 3, 0.01],
        pos=[0, 0, floor_z],
        rgba=[0.82, 0.82, 0.80, 1],
        contype=0,
        conaffinity=0,
    )
    # table: top at table_top, legs down to the floor
    tx, ty = options.table_center
    sx, sy = options.table_size
    th = 0.03
    world.add_geom(
        name=TABLE_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[sx / 2, sy / 2, th / 2],
        pos=[tx, ty, options.table_top - th / 2],
        rgba=[0.62, 0.47, 0.30, 1],
        contype=0,
        conaffinity=0,
    )
    leg_h = options.table_top - th - floor_z
    for ix in (-1, 1):
        for iy in (-1, 1):
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.025, 0.025, leg_h / 2],
                pos=[tx + ix * (sx / 2 - 0.05), ty + iy * (sy / 2 - 0.05), floor_z + leg_h / 2],
                rgba=[0.45, 0.33, 0.2, 1],
                contype=0,
                conaffinity=0,
            )
    # the board: a free body (object frame)
    board = world.add_body(name=BOARD_BODY, pos=[0.7, 0.0, 0.05])
    board.add_freejoint(name="board_free")
    if options.board_shape == "box":
        x, y, t = (float(v) for v in options.board_size)
        board.add_geom(
            name=BOARD_GEOM,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[x / 2, y / 2, t / 2],
            rgba=[0.93, 0.86, 0.55, 1],
            contype=0,
            conaffinity=0,
            mass=0.1,
        )
    elif options.board_shape == "disc":
        r, t = (float(v) for v in options.board_size)
        board.add_geom(
            name=BOARD_GEOM,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[r, t / 2, 0],
            rgba=[0.93, 0.86, 0.55, 1],
            contype=0,
            conaffinity=0,
            mass=0.1,
        )
    else:
        raise ValueError(f"unknown board shape {options.board_shape!r}")
    # grips: virtual joints under each gripper frame, welded to the board
    for arm in ARMS:
        parent = spec.body(GRIPPER_FRAME[arm])
        g = parent.add_body(
            name=grip_body(arm), mass=0.02, inertia=[1e-5, 1e-5, 1e-5], gravcomp=1.0
        )
        names = virtual_joints(arm)
        for i, axis in enumerate(np.eye(3)):
            g.add_joint(name=names[i], type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis, damping=0.0)
        for i, axis in enumerate(np.eye(3)):
            g.add_joint(name=names[3 + i], type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, damping=0.0)
        spec.add_equality(
            name=grip_weld(arm),
            type=mujoco.mjtEq.mjEQ_WELD,
            name1=grip_body(arm),
            name2=BOARD_BODY,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            solref=list(options.grip_solref),
            solimp=[0.9999, 0.9999, 0.001, 0.5, 2.0],
        )
    return spec


def build_model(options: SceneOptions | None = None) -> mujoco.MjModel:
    """The compiled scene."""
    return build_spec(options).compile()


_MODELS: dict[SceneOptions, mujoco.MjModel] = {}


def scene_model(options: SceneOptions | None = None) -> mujoco.MjModel:
    """The compiled scene, compiled once per process and options (do not edit it in place)."""
    options = options or SceneOptions()
    m = _MODELS.get(options)
    if m is None:
        m = build_model(options)
        _MODELS[options] = m
    return m


def options_for_board(shape: str, size: tuple[float, ...] | list[float]) -> SceneOptions:
    """Scene options for a board of this shape and size."""
    return SceneOptions(board_shape=str(shape), board_size=tuple(float(v) for v in size))


def joint_qpos_address(model: mujoco.MjModel, name: str) -> int:
    """qpos address of a named joint (KeyError if absent)."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        raise KeyError(name)
    return int(model.jnt_qposadr[jid])


def set_board_pose(model: mujoco.MjModel, data: mujoco.MjData, pose: np.ndarray) -> None:
    """Put the board (free joint) at pose [x y z qx qy qz qw] in ``base``."""
    p = np.asarray(pose, dtype=float)
    a = joint_qpos_address(model, "board_free")
    q = np.array([p[6], p[3], p[4], p[5]])
    data.qpos[a : a + 3] = p[:3]
    data.qpos[a + 3 : a + 7] = q / np.linalg.norm(q)


def set_joint_positions(
    model: mujoco.MjModel, data: mujoco.MjData, joints: dict[str, float]
) -> None:
    """Set named arm joints [rad]; unknown names raise KeyError."""
    for name, val in joints.items():
        data.qpos[joint_qpos_address(model, name)] = float(val)


__all__ = [
    "BOARD_BODY",
    "SceneOptions",
    "baxter_mjcf",
    "build_model",
    "build_spec",
    "cache_dir",
    "grip_body",
    "grip_weld",
    "options_for_board",
    "scene_model",
    "set_board_pose",
    "set_joint_positions",
    "virtual_joints",
]
