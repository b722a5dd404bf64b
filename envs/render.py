"""Pictures of the environment's state: MuJoCo when the scene helper offers it, else matplotlib."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


def _scene_renderer():
    """``forceplan.envs.scene.render_rgb`` (the MuJoCo scene, headless) if installed, else None."""
    try:
        from forceplan.envs.scene.render import render_rgb
    except ImportError:
        return None
    return render_rgb


def scene_renderer(board: Any, size: tuple[int, int] = (480, 400)) -> Any | None:
    """A reusable MuJoCo :class:`forceplan.envs.scene.render.SceneRenderer` for a board
    (the model compiled once, one OpenGL context), or None where MuJoCo cannot render."""
    try:
        from forceplan.envs.scene.render import SceneRenderer

        return SceneRenderer(board, size[0], size[1], fast=True)
    except Exception as e:  # no OpenGL backend: fall back to matplotlib
        log.info("MuJoCo rendering unavailable (%s); drawing with matplotlib", e)
        return None


def render_state(
    state: dict[str, Any], size: tuple[int, int] = (480, 400), renderer: Any | None = None
) -> np.ndarray:
    """An RGB picture of an environment state (see ``BaxterForceSequenceEnv.render_state``).

    Args:
        state: ``task``, ``grasps`` ({left, right}: Grasp or None), ``force_index``,
            ``slot_points`` (k, 3), ``pose``.
        size: (width, height) [px] of the picture.
        renderer: A :func:`scene_renderer` to draw with (reused across frames: a frame
            then costs tens of milliseconds instead of compiling the scene each time).

    Returns:
        Shape (H, W, 3) uint8.
    """
    fn = _scene_renderer() if renderer is None else None
    if fn is not None or renderer is not None:
        from forceplan.planner.model.geometry import se3_to_pose

        task = state["task"]
        i = state.get("force_index")
        forces = []
        if i is not None and 0 <= i < len(task.forces):
            f = task.forces[i]
            forces = [{"point": f.point, "force": f.force}]
        grasps = {arm: se3_to_pose(g.se3) for arm, g in state["grasps"].items() if g is not None}
        if renderer is not None:
            img = renderer.frame(
                state.get("joint_positions") or {}, task.pose, forces, grasps or None
            )
        else:
            img = fn(
                state.get("joint_positions") or {},
                task.pose,
                forces,
                board=task.board,
                grasps=grasps or None,
                width=size[0],
                height=size[1],
            )
        return np.asarray(img, dtype=np.uint8)
    return render_top_view(state, size)


def render_top_view(state: dict[str, Any], size: tuple[int, int] = (480, 400)) -> np.ndarray:
    """Matplotlib top view of the board in its object frame (x right, y up)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    task = state["task"]
    b = task.board
    fig = Figure(figsize=(size[0] / 100, size[1] / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.90))
    if b.shape == "box":
        ax.add_patch(
            Rectangle((-b.size[0] / 2, -b.size[1] / 2), b.size[0], b.size[1], fc="#e8d9b5", ec="k")
        )
        lim = max(b.size[0], b.size[1]) / 2 + 0.08
    else:
        ax.add_patch(Circle((0, 0), b.size[0], fc="#e8d9b5", ec="k"))
        lim = b.size[0] + 0.08
    pts = np.asarray(state["slot_points"])
    ax.plot(pts[:, 0], pts[:, 1], ".", color="0.6", ms=3)
    done = [f.point for f in task.forces[: (state["force_index"] or 0)]]
    if done:
        d = np.array(done)
        ax.plot(d[:, 0], d[:, 1], "x", color="0.5", ms=4)
    i = state["force_index"]
    if i is not None and i < len(task.forces):
        f = task.forces[i]
        p, v = np.array(f.point), np.array(f.force)
        ax.plot(p[0], p[1], "o", color="tab:orange", ms=8)
        if np.linalg.norm(v[:2]) > 1e-9:
            d = 0.08 * v[:2] / np.linalg.norm(v[:2])
            ax.arrow(p[0], p[1], d[0], d[1], width=0.004, color="tab:orange")
        ax.set_title(
            f"force {i + 1}/{len(task.forces)}: {f.kind} {np.linalg.norm(v):.0f} N", fontsize=9
        )
    for arm, color in (("left", "tab:blue"), ("right", "tab:red")):
        g = state["grasps"].get(arm)
        if g is None:
            continue
        z = g.rotation[:, 2]
        ax.arrow(
            g.position[0] - 0.06 * z[0],
            g.position[1] - 0.06 * z[1],
            0.05 * z[0],
            0.05 * z[1],
            width=0.008,
            color=color,
        )
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])
