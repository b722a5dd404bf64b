"""Where the revealed forces are heading: a constant-turn extrapolation of the tool's path.

A person drilling a row of holes or sawing a cut moves the tool along a path: drill holes
come at even spacing along a line, a cut moves along its own force (the saw pushes along
the kerf) and a circular cut turns at a constant rate. From the forces revealed so far
(never from the forces still to come) this module predicts the next few forces of such a
path, so that an online agent can see which grasp pairs would hold through them.

The model, in the board's top-face plane (object frame):

- a **cut** moves along its force: the step is the last two cuts' spacing (or
  :data:`FIRST_CUT_STEP` when only one cut is revealed) and the turn per step is the
  rotation between the last two cut forces;
- **drills** (or any other kind) follow a path once three in a row are evenly spaced
  (spacing ratio within :data:`SPACING_RATIO`): the step is the last spacing and the
  turn per step the angle between the last two steps;
- every step turns the step vector and the force by the same angle (a line: angle 0);
  a turn of more than :data:`MAX_TURN` per step, or a point that leaves the board,
  ends the prediction.

Where the revealed forces follow no path (random drill holes) the prediction is empty.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from forceplan.planner.model.board import Board
from forceplan.planner.task import Force

#: Assumed spacing of a cut's force samples before the second one is revealed [m].
FIRST_CUT_STEP = 0.04
#: Evenly spaced: the ratio of the last two spacings lies in [1/r, r].
SPACING_RATIO = 1.25
#: Largest turn per step of a predicted path [rad].
MAX_TURN = np.pi / 3


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """Signed angle from 2-vector a to b [rad]."""
    return float(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))


def extrapolate_forces(revealed: Sequence[Force], board: Board, horizon: int) -> list[Force]:
    """The next forces of the path the revealed forces follow.

    Args:
        revealed: The forces revealed so far, in order (the last one is the current force).
        board: The board (predicted points must lie on it).
        horizon: How many forces to predict at most.

    Returns:
        Up to ``horizon`` predicted forces (same kind, magnitude and torque as the last
        revealed one), empty where the revealed forces follow no path.
    """
    if not revealed or horizon <= 0:
        return []
    last = revealed[-1]
    f = np.array(last.force, dtype=float)
    q = np.array(last.point[:2], dtype=float)
    same = 1
    while same < min(3, len(revealed)) and revealed[-1 - same].kind == last.kind:
        same += 1
    turn = 0.0
    if last.kind == "cut" and same == 1:
        n = float(np.linalg.norm(f[:2]))
        if n < 1e-9:
            return []
        d = FIRST_CUT_STEP * f[:2] / n
    elif last.kind == "cut":
        d = q - np.array(revealed[-2].point[:2], dtype=float)
        turn = _angle(np.array(revealed[-2].force[:2], dtype=float), f[:2])
    else:
        if same < 3:
            return []
        p1 = np.array(revealed[-2].point[:2], dtype=float)
        d0 = p1 - np.array(revealed[-3].point[:2], dtype=float)
        d = q - p1
        n0, n1 = float(np.linalg.norm(d0)), float(np.linalg.norm(d))
        if n0 < 1e-6 or not 1 / SPACING_RATIO <= n1 / n0 <= SPACING_RATIO:
            return []
        turn = _angle(d0, d)
    if float(np.linalg.norm(d)) < 1e-6 or abs(turn) > MAX_TURN:
        return []
    c, s = np.cos(turn), np.sin(turn)
    R = np.array([[c, -s], [s, c]])
    out: list[Force] = []
    for _ in range(horizon):
        d = R @ d
        q = q + d
        f = np.concatenate([R @ f[:2], f[2:]])
        if not board.inset(q, 0.0):
            break
        out.append(
            Force(
                last.kind,
                (float(q[0]), float(q[1]), float(last.point[2])),
                (float(f[0]), float(f[1]), float(f[2])),
                tuple(float(x) for x in last.torque),
            )
        )
    return out


__all__ = ["FIRST_CUT_STEP", "MAX_TURN", "SPACING_RATIO", "extrapolate_forces"]
