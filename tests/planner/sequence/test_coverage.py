"""Coverage of the board at a pose: exact over the candidate set, and its picture."""

from __future__ import annotations

import dataclasses
import io

import numpy as np
import pytest
from PIL import Image

from forceplan.planner.config import load_defaults
from forceplan.planner.model.pose_region import pose_from, pose_label
from forceplan.planner.sequence.coverage import any_stable, measure_coverage
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.show import coverage_png
from forceplan.planner.task import Force, Task


@pytest.fixture(scope="module")
def problem() -> Layer1Problem:
    d = load_defaults()
    board = d.board("box", None)
    z = board.thickness / 2
    forces = [
        Force("drill", (0.1, 0.05, z), (0.0, 0.0, -15.0)),
        Force("cut", (0.0, 0.0, z), (60.0, 0.0, 0.0)),
        Force("cut", (-0.2, 0.1, z), (0.0, -60.0, 0.0)),
        Force("cut", (0.2, -0.1, z), (-42.0, 42.0, 0.0)),
    ]
    return Layer1Problem(Task(board, d.pose, tuple(forces)))


def test_any_stable_equals_the_full_check(problem):
    """Deciding a force only until one configuration resists it gives the same answer as
    every verdict of every configuration."""
    pairs = problem.all_pairs()[::7]
    full = problem.table(pairs).check(problem.wrenches).any(axis=0)
    lazy = any_stable(problem.table(pairs), problem.wrenches, chunk=8)
    np.testing.assert_array_equal(lazy, full)


def test_any_stable_of_a_force_no_pair_resists(problem):
    """A 1 kN drill is resisted by no configuration: not covered."""
    pairs = problem.all_pairs()[::50]
    w = problem.wrenches[:1].copy()
    w[0, :3] *= 1000.0 / 15.0
    assert not any_stable(problem.table(pairs), w)[0]


def test_measure_coverage_is_exhaustive_by_default():
    d = load_defaults()
    t = Task(d.board("box", None), d.pose, ())
    cov = measure_coverage(t, np.random.default_rng(0), step=0.25)
    assert cov.exhaustive and cov.configurations == len(Layer1Problem(t).all_pairs())
    assert len(cov.points) == len(cov.drill) == len(cov.cut) > 0
    assert ((cov.cut >= 0) & (cov.cut <= 1)).all()
    sampled = measure_coverage(t, np.random.default_rng(0), samples=200, step=0.25)
    assert not sampled.exhaustive and sampled.configurations == 200


def test_coverage_png_is_a_picture():
    d = load_defaults()
    board = d.board("box", None)
    t = Task(board, d.pose, ())
    cov = measure_coverage(t, np.random.default_rng(0), samples=100, step=0.2)
    img = Image.open(io.BytesIO(coverage_png(cov, board, "t")))
    assert img.format == "PNG" and img.size[0] > 300
    # points whose drill no configuration resists are drawn too (crosses)
    mixed = dataclasses.replace(cov, drill=np.arange(len(cov.points)) % 2 == 0)
    assert Image.open(io.BytesIO(coverage_png(mixed, board, "t"))).format == "PNG"


def test_pose_label_reads_yaw_and_tilt():
    assert pose_label(pose_from(np.array([0.5, 0.0, 0.05]), 0.0, -30.0)) == (
        "(0.50, 0.00, 0.05) m, yaw +0°, tilt -30°"
    )
    assert pose_label((0.62, 0.1, 0.15, 0.0, 0.0, 0.0, 1.0)).endswith("yaw +0°, tilt +0°")
    assert "yaw +20°" in pose_label(pose_from(np.array([0.6, 0.0, 0.1]), 20.0, -10.0))
