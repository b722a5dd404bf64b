"""The regrasp sequence of a plan as a strip of frames (the paper's Fig. 9).

For each trajectory: the start, then the end of every segment, labelled with
which gripper(s) hold the board and whether the board is at an intermediate
pose (away from the task's pose x), ending at the target configuration.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from forceplan.envs.scene import _gl  # noqa: F401  (headless GL before mujoco)


def _label(seg: dict[str, Any], x: list[float], wp: dict[str, Any]) -> str:
    holding = seg.get("holding", "both")
    away = not np.allclose(wp.get("object_pose", x), x, atol=1e-4)
    if holding == "both":
        text = "both hold" + (", intermediate pose" if away else ", at x")
    elif holding == "none":
        text = "arms to first grasps"
    else:
        other = "right" if holding == "left" else "left"
        text = f"{holding} holds alone, {other} regrasps"
    return text


def regrasp_strip_png(
    plan: dict[str, Any], width: int = 320, height: int = 240, cols: int = 5
) -> bytes:
    """PNG bytes of the strip; raises ValueError when the plan has no trajectories."""
    from PIL import Image, ImageDraw

    from forceplan.envs.scene.render import SceneRenderer
    from forceplan.planner.task import task_from_dict

    trajs = plan.get("trajectories") or []
    if not trajs:
        raise ValueError("the plan has no trajectories (plan without --no-motion)")
    task = task_from_dict(plan["task"], "plan:task")
    x = list(task.pose)
    shots: list[tuple[dict[str, float], list[float], str]] = []
    for tr in trajs:
        segs = tr["segments"]
        if not segs or not segs[0]["waypoints"]:
            continue
        first = segs[0]["waypoints"][0]
        shots.append(
            (first["joint_positions"], first.get("object_pose", x), f"q{tr['from']}: start")
        )
        for seg in segs:
            wp = seg["waypoints"][-1]
            shots.append((wp["joint_positions"], wp.get("object_pose", x), _label(seg, x, wp)))
        shots[-1] = (shots[-1][0], shots[-1][1], f"q{tr['to']}: target")
    frames = []
    with SceneRenderer(task.board, width, height) as r:
        for joints, pose, text in shots:
            img = Image.fromarray(r.frame(joints, pose))
            ImageDraw.Draw(img).text((6, 6), text, fill=(255, 255, 255))
            frames.append(img)
    cols = min(cols, len(frames))
    rows = int(np.ceil(len(frames) / cols))
    sheet = Image.new("RGB", (cols * width, rows * height), (0, 0, 0))
    for k, img in enumerate(frames):
        sheet.paste(img, ((k % cols) * width, (k // cols) * height))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    return buf.getvalue()
