"""Pictures of plans and coverage (matplotlib, headless)."""

from __future__ import annotations

import io
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from forceplan.planner.model.geometry import pose_to_se3  # noqa: E402
from forceplan.planner.task import task_from_dict  # noqa: E402


def _board_outline(ax, board) -> None:
    if board.shape == "box":
        hx, hy = board.size[0] / 2, board.size[1] / 2
        ax.plot([-hx, hx, hx, -hx, -hx], [-hy, -hy, hy, hy, -hy], "k-", lw=1.5)
    else:
        a = np.linspace(0, 2 * np.pi, 200)
        ax.plot(board.size[0] * np.cos(a), board.size[0] * np.sin(a), "k-", lw=1.5)


def plan_figure_png(plan: dict[str, Any]) -> bytes:
    """A strip of top views, one per configuration: board, force points (dark: resisted by
    this configuration), and the two grasps with their approach directions. Returns PNG bytes."""
    task = task_from_dict(plan["task"], "plan:task")
    confs = plan["configurations"]
    n = len(confs)
    cols = min(n, 5)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows + 0.4), squeeze=False)
    pts = np.array([f.point for f in task.forces])
    for k, ax in enumerate(axes.flat):
        ax.set_axis_off()
        if k >= n:
            continue
        c = confs[k]
        _board_outline(ax, task.board)
        ax.scatter(pts[:, 0], pts[:, 1], s=8, c="0.8")
        mine = [task.forces[i] for i in c["forces"]]
        for f in mine:
            if f.kind == "cut":
                v = np.array(f.force[:2]) / 600.0
                ax.arrow(f.point[0], f.point[1], v[0], v[1], width=0.003, color="tab:red")
        mp = np.array([f.point for f in mine])
        ax.scatter(mp[:, 0], mp[:, 1], s=14, c="k")
        for arm, col in (("left", "tab:blue"), ("right", "tab:orange")):
            T = pose_to_se3(np.array(c["grasps"][arm]["pose_in_object"]))
            p, z = T.translation, T.rotation[:, 2]
            ax.plot(p[0], p[1], "s", color=col, ms=7)
            ax.arrow(
                p[0] - 0.06 * z[0],
                p[1] - 0.06 * z[1],
                0.045 * z[0],
                0.045 * z[1],
                width=0.004,
                color=col,
            )
        ax.set_title(f"q{k + 1}: forces {c['forces'][0]}-{c['forces'][-1]}", fontsize=8)
        ax.set_aspect("equal")
        lim = max(task.board.size[:2]) * 0.6 + 0.05
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
    fig.suptitle(
        f"{plan['planner']}: {n} configurations, {plan['gripper_moves']} gripper moves "
        "(blue left, orange right; x forward, y left)",
        fontsize=9,
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def coverage_png(cov, board, title: str) -> bytes:
    """Coverage map (:class:`forceplan.planner.sequence.coverage.Coverage`): each grid point
    coloured by the share of the 8 cut directions resisted there, a dot where the drill is
    resisted and a cross where it is not."""
    fig, ax = plt.subplots(figsize=(5.6, 4))
    _board_outline(ax, board)
    ok = np.asarray(cov.drill, dtype=bool)
    kw = {"cmap": "viridis", "vmin": 0.0, "vmax": 1.0, "s": 90}
    cut = np.asarray(cov.cut, dtype=float)
    sc = ax.scatter(
        cov.points[ok, 0], cov.points[ok, 1], c=cut[ok], edgecolors="k", linewidths=0.3, **kw
    )
    if (~ok).any():
        ax.scatter(cov.points[~ok, 0], cov.points[~ok, 1], c=cut[~ok], marker="X", **kw)
    fig.colorbar(sc, ax=ax, label="share of cut directions resisted")
    ax.set_aspect("equal")
    ax.set_title(title.replace(": ", ":\n", 1), fontsize=8)  # pose, then figures
    ax.set_xlabel("x (forward) [m]")
    ax.set_ylabel("y (left) [m]")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()
