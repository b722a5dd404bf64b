"""Static per-pair features of the environment's actions: how robust each slot pair is.

A pair that resists most drill points and cut directions of the board is a good pair to
hold through forces not yet revealed. These shares are computed once per board and pose
with the exact verdicts, over a fixed probe set of forces that depends only on the board
(never on the episode's task), so they tell an online agent nothing about its own forces.
"""

from __future__ import annotations

import numpy as np

from forceplan.planner.config import Defaults
from forceplan.planner.model.board import Board
from forceplan.planner.task import Force

#: Probe grid per board side (box: x by y; disc: rings by angles).
PROBE_GRID = (7, 5)
#: In-plane cut directions probed at each cut point.
CUT_DIRECTIONS = 8


def probe_forces(board: Board, defaults: Defaults) -> tuple[list[Force], list[Force]]:
    """The probe drills and cuts of a board (object frame).

    Drills: a grid of points at least the task generator's edge margin inside the edge,
    each pushed with the mean drilling force (normal into the top face). Cuts: every
    other grid point, each cut in :data:`CUT_DIRECTIONS` directions with the mean cutting
    force.

    Returns:
        (drills, cuts).
    """
    o = defaults.tasks
    m = o.edge_margin
    z = board.thickness / 2
    if board.shape == "box":
        hx, hy = board.size[0] / 2 - m, board.size[1] / 2 - m
        pts = [
            np.array([x, y])
            for x in np.linspace(-hx, hx, PROBE_GRID[0])
            for y in np.linspace(-hy, hy, PROBE_GRID[1])
        ]
    else:
        r = board.size[0] - m
        pts = [np.zeros(2)] + [
            rr * np.array([np.cos(a), np.sin(a)])
            for rr in np.linspace(r / PROBE_GRID[1], r, PROBE_GRID[1])
            for a in np.linspace(0, 2 * np.pi, PROBE_GRID[0], endpoint=False)
        ]
    pts = [p for p in pts if board.inset(p, m - 1e-9)]
    drill = float(np.mean(o.drill_force))
    cut = float(np.mean(o.cut_force))
    drills = [Force("drill", (float(p[0]), float(p[1]), z), (0.0, 0.0, -drill)) for p in pts]
    cuts = []
    for p in pts[::2]:
        for k in range(CUT_DIRECTIONS):
            a = 2 * np.pi * k / CUT_DIRECTIONS
            cuts.append(
                Force(
                    "cut",
                    (float(p[0]), float(p[1]), z),
                    (cut * float(np.cos(a)), cut * float(np.sin(a)), 0.0),
                )
            )
    return drills, cuts


def force_wrenches(forces: list[Force], gravity: np.ndarray) -> np.ndarray:
    """External wrenches of forces plus the board's weight. Shape (k, 6) [N, N·m]."""
    if not forces:
        return np.zeros((0, 6))
    p = np.array([f.point for f in forces], dtype=float)
    f = np.array([f.force for f in forces], dtype=float)
    t = np.array([f.torque for f in forces], dtype=float)
    # Force.wrench's arithmetic, [f; p x f + torque], over all forces at once
    return np.concatenate([f, np.cross(p, f) + t], axis=1) + gravity


__all__ = ["CUT_DIRECTIONS", "PROBE_GRID", "force_wrenches", "probe_forces"]
