"""Pictures of the scene: one frame, one PNG per plan configuration, a GIF of a plan.

Rendering is offscreen through OSMesa by default (see :mod:`forceplan.envs.scene`), so it
works on a machine without a GPU. Forces are drawn as red arrows ending at
their application point (length ``ARROW_M_PER_N`` per newton); grasp points as
small spheres (blue: left, green: right).
"""

from __future__ import annotations

import io
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image

from forceplan.envs.scene.model import (
    options_for_board,
    scene_model,
    set_board_pose,
    set_joint_positions,
)
from forceplan.envs.scene.plan import board_of, forces_of, holding_arms
from forceplan.planner.io import write_atomic
from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.plan_types import Configuration, Grasp, Plan

log = logging.getLogger(__name__)

ARROW_M_PER_N = 0.008  #: arrow length per newton [m/N]
ARROW_MAX_M = 0.45  #: longest arrow [m]
GRASP_RGBA = {"left": (0.15, 0.35, 0.95, 1.0), "right": (0.1, 0.75, 0.2, 1.0)}


def _default_board() -> Board:
    from forceplan.planner.config import load_defaults

    return load_defaults().board("box", None)


def default_camera() -> mujoco.MjvCamera:
    """The free camera: in front of the robot, looking back at it and the board."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [0.45, 0.0, 0.15]
    cam.distance = 2.3
    cam.azimuth = 180.0 + 35.0
    cam.elevation = -28.0
    return cam


def _add_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        log.warning("scene geom buffer full; an overlay was dropped")
        return None
    g = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return g


def _arrow(
    scene: mujoco.MjvScene, tail: np.ndarray, head: np.ndarray, rgba, width: float = 0.012
) -> None:
    g = _add_geom(scene)
    if g is None:
        return
    mujoco.mjv_initGeom(
        g,
        mujoco.mjtGeom.mjGEOM_ARROW,
        np.zeros(3),
        np.zeros(3),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    mujoco.mjv_connector(
        g, mujoco.mjtGeom.mjGEOM_ARROW, width, np.asarray(tail, float), np.asarray(head, float)
    )


def _sphere(scene: mujoco.MjvScene, pos: np.ndarray, radius: float, rgba) -> None:
    g = _add_geom(scene)
    if g is None:
        return
    mujoco.mjv_initGeom(
        g,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, 0, 0]),
        np.asarray(pos, float),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )


class SceneRenderer:
    """An offscreen renderer of the scene; use as a context manager (or call :meth:`close`).

    Args:
        board: The board drawn (its shape and size select the scene model).
        width: Image width [px].
        height: Image height [px].
        camera: Free camera; :func:`default_camera` if None.
        fast: Draw without shadows, reflections, skybox and multisampling: about ten
            times faster in software rendering (OSMesa), for environment frames.
    """

    def __init__(
        self,
        board: Board | None = None,
        width: int = 640,
        height: int = 480,
        camera: mujoco.MjvCamera | None = None,
        fast: bool = False,
    ) -> None:
        board = board or _default_board()
        self.model = scene_model(options_for_board(board.shape, board.size))
        self.data = mujoco.MjData(self.model)
        self.camera = camera or default_camera()
        q = self.model.vis.quality
        samples = q.offsamples
        if fast:  # read when the context is made; the model may be shared, so restored below
            q.offsamples = 0
        try:
            self._renderer: mujoco.Renderer | None = mujoco.Renderer(
                self.model, height=height, width=width
            )
        finally:
            q.offsamples = samples
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = not fast
        if fast:
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release the OpenGL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def frame(
        self,
        joint_positions: dict[str, float],
        object_pose: Sequence[float],
        forces: Sequence = (),
        grasps: dict[str, Sequence[float]] | None = None,
    ) -> np.ndarray:
        """One picture.

        Args:
            joint_positions: Arm joint angles {name: rad}; missing joints are 0.
            object_pose: Board pose in ``base`` [x y z qx qy qz qw].
            forces: Forces to draw, each with ``point`` and ``force`` in the object
                frame (:class:`forceplan.envs.scene.sim.TaskForce` or a dict).
            grasps: {arm: pose_in_object [x y z qx qy qz qw]} grasp markers.

        Returns:
            RGB image, shape (height, width, 3), uint8.
        """
        if self._renderer is None:
            raise RuntimeError("renderer is closed")
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        set_joint_positions(m, d, joint_positions)
        set_board_pose(m, d, object_pose)
        mujoco.mj_kinematics(m, d)
        r = self._renderer
        r.update_scene(d, camera=self.camera)
        X = pose_to_se3(np.asarray(object_pose, dtype=float))
        for f in forces:
            p = np.asarray(f["point"] if isinstance(f, dict) else f.point, dtype=float)
            v = np.asarray(f["force"] if isinstance(f, dict) else f.force, dtype=float)
            n = float(np.linalg.norm(v))
            if n < 1e-9:
                continue
            head = X.act(p)
            length = min(ARROW_MAX_M, ARROW_M_PER_N * n)
            tail = head - X.rotation @ (v / n) * length
            _arrow(r.scene, tail, head, (0.9, 0.1, 0.1, 1.0))
        for arm, pose in (grasps or {}).items():
            g = pose_to_se3(np.asarray(pose, dtype=float))
            _sphere(r.scene, X.act(g.translation), 0.015, GRASP_RGBA.get(arm, (1, 1, 0, 1)))
        return r.render().copy()


def render_rgb(
    joint_positions: dict[str, float],
    object_pose: Sequence[float],
    forces: Sequence = (),
    board: Board | None = None,
    grasps: dict[str, Sequence[float]] | None = None,
    width: int = 640,
    height: int = 480,
) -> np.ndarray:
    """One picture of the scene, for ``render_mode="rgb_array"``.

    Opens and closes its own renderer (about 0.1 s); keep a
    :class:`SceneRenderer` for many frames.

    Args:
        joint_positions: Arm joint angles {name: rad}; missing joints are 0.
        object_pose: Board pose in ``base`` [x y z qx qy qz qw].
        forces: Forces to draw: dicts ``{"point": (3,), "force": (3,)}`` in the
            object frame [m, N] (or :class:`forceplan.envs.scene.sim.TaskForce`).
        board: The board (default: the configs' box).
        grasps: {arm: pose_in_object [x y z qx qy qz qw]} grasp markers.
        width: [px].
        height: [px].

    Returns:
        Shape (height, width, 3), uint8.
    """
    with SceneRenderer(board, width, height) as r:
        return r.frame(joint_positions, object_pose, forces, grasps)


def _save_png(img: np.ndarray, path: Path) -> None:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="PNG")
    write_atomic(path, buf.getvalue())


def _grasp_poses(grasps: Mapping[str, Grasp] | None) -> dict[str, list[float]]:
    """{arm: pose_in_object} of grasps, for the markers."""
    return {a: list(g.pose_in_object) for a, g in (grasps or {}).items()}


def render_plan(plan: Plan, out_dir: Path, width: int = 640, height: int = 480) -> list[Path]:
    """One PNG per configuration of a plan: robot, board, grasps and that configuration's forces.

    Args:
        plan: The plan.
        out_dir: Folder for ``config_000.png``, ``config_001.png``, ... (created).
        width: [px].
        height: [px].

    Returns:
        The written files, in configuration order.
    """
    out_dir = Path(out_dir)
    board = board_of(plan)
    forces = forces_of(plan)
    paths: list[Path] = []
    with SceneRenderer(board, width, height) as r:
        for i, cfg in enumerate(plan.configurations):
            fs = [forces[k] for k in cfg.forces]
            img = r.frame(dict(cfg.joint_positions), cfg.object_pose, fs, _grasp_poses(cfg.grasps))
            p = out_dir / f"config_{i:03d}.png"
            _save_png(img, p)
            paths.append(p)
            log.info("wrote %s (holding %s)", p, ",".join(holding_arms(cfg)))
    return paths


#: One GIF frame: joint_positions {name: rad}, object_pose (7,), forces, grasp markers.
_Frame = tuple[dict[str, float], list[float], list, dict[str, list[float]]]


def _frames_of_plan(plan: Plan, steps_between: int) -> list[_Frame]:
    """The GIF frames of a plan: its trajectories' waypoints, each configuration held for
    4 frames at the chain element it reaches (trajectory ``from``/``to`` index the chain
    Q = (q_0, q_1 …), q_k = ``configurations[k - 1]``); without trajectories, the
    configurations with ``steps_between`` interpolated frames between them."""
    forces = forces_of(plan)
    cfgs = plan.configurations
    frames: list[_Frame] = []

    def cfg_frame(c: Configuration) -> _Frame:
        return (
            dict(c.joint_positions),
            list(c.object_pose),
            [forces[k] for k in c.forces],
            _grasp_poses(c.grasps),
        )

    def held(k: int) -> list[_Frame]:
        """4 frames of chain element k when it is a configuration (not the start q_0)."""
        return [cfg_frame(cfgs[k - 1])] * 4 if 1 <= k <= len(cfgs) else []

    trajs = plan.trajectories or ()
    if not trajs:
        for i, c in enumerate(cfgs):
            frames.extend([cfg_frame(c)] * 4)
            if i + 1 < len(cfgs):
                a, b = c.joint_positions, cfgs[i + 1].joint_positions
                for s in range(1, steps_between + 1):
                    t = s / (steps_between + 1)
                    jp = {n: (1 - t) * a.get(n, 0.0) + t * b.get(n, 0.0) for n in set(a) | set(b)}
                    pose = list(
                        (1 - t) * np.asarray(c.object_pose)
                        + t * np.asarray(cfgs[i + 1].object_pose)
                    )
                    q = np.asarray(pose[3:])
                    pose[3:] = list(q / np.linalg.norm(q))
                    frames.append((jp, pose, [], {}))
        return frames
    for tr in trajs:
        frames.extend(held(tr.from_index))
        for seg in tr.segments:
            grasps = _grasp_poses(seg.grasps)
            for wp in seg.waypoints:
                frames.append((dict(wp.joint_positions), list(wp.object_pose), [], grasps))
    frames.extend(held(trajs[-1].to_index))
    return frames


def animate_plan(
    plan: Plan,
    out: Path,
    width: int = 480,
    height: int = 360,
    fps: int = 10,
    steps_between: int = 8,
    max_frames: int = 600,
) -> Path:
    """A GIF of a plan: its ``trajectories`` waypoint by waypoint, else its configurations
    with linear interpolation between them.

    Args:
        plan: The plan.
        out: The GIF file (written atomically).
        width: [px].
        height: [px].
        fps: Frames per second.
        steps_between: Interpolated frames between configurations (no trajectories).
        max_frames: Frames kept at most (evenly subsampled beyond).

    Returns:
        ``out``.
    """
    out = Path(out)
    board = board_of(plan)
    frames = _frames_of_plan(plan, steps_between)
    if len(frames) > max_frames:
        idx = np.linspace(0, len(frames) - 1, max_frames).round().astype(int)
        frames = [frames[i] for i in idx]
    images: list[Image.Image] = []
    with SceneRenderer(board, width, height) as r:
        for jp, pose, fs, gr in frames:
            images.append(Image.fromarray(r.frame(jp, pose, fs, gr)))
    buf = io.BytesIO()
    images[0].save(
        buf,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=int(1000 / fps),
        loop=0,
    )
    write_atomic(out, buf.getvalue())
    return out


__all__ = ["SceneRenderer", "animate_plan", "default_camera", "render_plan", "render_rgb"]
