"""The path extrapolation of the revealed forces, on paths whose continuation is known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.envs.lookahead import FIRST_CUT_STEP, extrapolate_forces
from forceplan.planner.model.board import Board
from forceplan.planner.task import Force

BOARD = Board("box", (0.60, 0.40, 0.01), 0.3)
Z = 0.005


def drill(x: float, y: float, f: float = 12.0) -> Force:
    return Force("drill", (x, y, Z), (0.0, 0.0, -f))


def cut(x: float, y: float, fx: float, fy: float) -> Force:
    return Force("cut", (x, y, Z), (fx, fy, 0.0))


def points(forces: list[Force]) -> np.ndarray:
    return np.array([f.point[:2] for f in forces])


def test_a_row_of_drill_holes_continues_at_its_spacing_and_stops_at_the_edge():
    row = [drill(-0.21, 0.0), drill(-0.16, 0.0), drill(-0.11, 0.0, 14.0)]
    pred = extrapolate_forces(row, BOARD, 20)
    # x = -0.06, -0.01, ..., 0.29 on the board (half length 0.30); 0.34 is off it
    assert len(pred) == 8
    assert np.allclose(points(pred), [[-0.06 + 0.05 * k, 0.0] for k in range(8)])
    assert all(f.kind == "drill" and f.force == (0.0, 0.0, -14.0) for f in pred)
    assert len(extrapolate_forces(row, BOARD, 3)) == 3


@pytest.mark.parametrize(
    "revealed",
    [
        [drill(0.0, 0.0)],  # one hole: no direction
        [drill(0.0, 0.0), drill(0.05, 0.0)],  # two holes: not yet a path
        [drill(-0.2, 0.0), drill(-0.1, 0.0), drill(0.1, 0.1)],  # uneven spacing
        [drill(0.0, 0.0), drill(0.05, 0.0), drill(0.05, 0.05)],  # a 90 degree turn
        [cut(0.0, 0.0, 40.0, 0.0), drill(0.05, 0.0), drill(0.1, 0.0)],  # two drills
        [cut(0.0, 0.0, 0.0, 0.0)],  # a cut without an in-plane force
    ],
)
def test_no_path_no_prediction(revealed):
    assert extrapolate_forces(revealed, BOARD, 8) == []


def test_a_first_cut_moves_along_its_force():
    pred = extrapolate_forces([drill(0.1, 0.1), cut(0.0, 0.0, 0.0, -50.0)], BOARD, 3)
    assert np.allclose(points(pred), [[0.0, -FIRST_CUT_STEP * k] for k in (1, 2, 3)])
    assert all(f.force == (0.0, -50.0, 0.0) for f in pred)


def test_a_circular_cut_stays_on_its_circle_with_tangent_forces():
    c, r, n, mag = np.array([0.05, -0.02]), 0.08, 24, 45.0
    a = 2 * np.pi * np.arange(n) / n
    circle = [
        cut(c[0] + r * np.cos(t), c[1] + r * np.sin(t), -mag * np.sin(t), mag * np.cos(t))
        for t in a
    ]
    pred = extrapolate_forces(circle[:4], BOARD, 6)
    assert len(pred) == 6
    for k, f in enumerate(pred):
        truth = circle[4 + k]
        assert np.allclose(f.point, truth.point, atol=1e-9)
        assert np.allclose(f.force, truth.force, atol=1e-9)


def test_nothing_revealed_or_no_horizon():
    assert extrapolate_forces([], BOARD, 8) == []
    assert extrapolate_forces([drill(-0.2, 0), drill(-0.1, 0), drill(0, 0)], BOARD, 0) == []
