"""Eq. 1 pinned down with cases whose answer is known by hand."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceplan.planner.model.board import Board
from forceplan.planner.model.grasps import grasp_rotation
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.lp import (
    ConfigurationCheck,
    Grip,
    HighsCheck,
    LinprogCheck,
    force_wrench,
    is_stable_linprog,
)
from forceplan.planner.stability.table import StabilityTable, TableCheck
from forceplan.planner.stability.zonotope import (
    ZonotopeCheck,
    facet_normals,
    pair_facets,
    pair_geometry,
)

#: The paper's grasp wrench box (configs/defaults.yaml), stated here so the hand cases are
#: fixed whatever the configs say.
BOX = WrenchBox((13.0, 40.0, 13.0, 0.3, 0.05, 0.1), 100.0)
BIG = np.full(7, 1e6)  # effort limits that never bind
#: Every implementation that takes grips alone, through the common interface.
CHECKS = (
    LinprogCheck(BOX),
    HighsCheck(BOX),
    HighsCheck(BOX, lp_only=True),
    TableCheck(BOX),
    ZonotopeCheck(BOX),
)


def _free_jacobian() -> np.ndarray:
    """A 6x7 Jacobian whose Jᵀ f is f itself (first 6 joints), so τ = f."""
    J = np.zeros((6, 7))
    J[:, :6] = np.eye(6)
    return J


def edge_grip(x: float, y: float, inward: tuple[float, float], effort=BIG, J=None) -> Grip:
    R = grasp_rotation(np.array([inward[0], inward[1], 0.0]), 1, 0.0)
    return Grip(
        pin.SE3(R, np.array([x, y, 0.0])), _free_jacobian() if J is None else J, np.asarray(effort)
    )


def both(grips, w) -> bool:
    fast = bool(ConfigurationCheck(grips, BOX).check(w[None])[0])
    ref = is_stable_linprog(grips, w, BOX)
    assert fast == ref
    for chk in CHECKS:
        if chk.supports(grips):
            assert bool(chk.check([grips], w)[0, 0]) == ref, type(chk).__name__
    return fast


def test_symmetric_two_gripper_hold_of_light_board_is_stable():
    board = Board("box", (0.6, 0.4, 0.02), 0.1)
    grips = [edge_grip(-0.3, 0.0, (1, 0)), edge_grip(0.3, 0.0, (-1, 0))]
    w = board.gravity_wrench(np.array([0, 0, 0, 0, 0, 0, 1.0]))
    assert both(grips, w)


def test_heavy_board_held_by_one_gripper_far_from_com_is_not_stable():
    heavy = Board("box", (0.6, 0.4, 0.02), 1.0)
    grip = [edge_grip(-0.3, 0.0, (1, 0))]
    w = heavy.gravity_wrench(np.array([0, 0, 0, 0, 0, 0, 1.0]))
    # 9.81 N at 0.3 m: 2.94 N·m about the gripper's x axis, limit 0.3 N·m
    assert not both(grip, w)
    # the same board, 10x lighter, still exceeds (0.294 < 0.3 would pass at 0.0999 kg)
    light = Board("box", (0.6, 0.4, 0.02), 0.09)
    assert both(grip, light.gravity_wrench(np.array([0, 0, 0, 0, 0, 0, 1.0])))


def test_palm_side_asymmetry_push_resisted_pull_not():
    grip = [edge_grip(-0.3, 0.0, (1, 0))]  # gripper z = +x of the object (into the board)
    p = np.array([-0.3, 0.0, 0.0])
    push = force_wrench(p, np.array([-50.0, 0, 0]))  # pushes the board into the palm (-z_gripper)
    pull = force_wrench(p, np.array([50.0, 0, 0]))  # pulls it out of the fingers
    assert both(grip, push)
    assert not both(grip, pull)
    # friction alone holds 13 N along -z: 12 N pull is resisted, 14 N is not
    assert both(grip, force_wrench(p, np.array([12.0, 0, 0])))
    assert not both(grip, force_wrench(p, np.array([14.0, 0, 0])))


def test_joint_torque_limit_binds_before_grasp_box():
    # τ_6 = 1.0 m · Fy: a 20 N normal load needs 20 N·m at a 15 N·m wrist joint
    J = np.zeros((6, 7))
    J[:, :6] = np.eye(6) * 0.01
    J[1, 6] = 1.0
    effort = np.array([50, 50, 50, 50, 15, 15, 15.0])
    grip = [edge_grip(-0.3, 0.0, (1, 0), effort=effort, J=J)]
    p = np.array([-0.3, 0.0, 0.0])
    f20 = force_wrench(p, np.array([0, 0, 20.0]))  # along gripper y: inside the 40 N box
    f10 = force_wrench(p, np.array([0, 0, 10.0]))
    assert both([edge_grip(-0.3, 0.0, (1, 0))], f20)  # the box alone allows it
    assert not both(grip, f20)  # the torque limit does not
    assert both(grip, f10)


def test_drill_between_the_grippers_vs_far_from_their_line():
    board = Board("box", (0.6, 0.4, 0.02), 0.1)
    grips = [edge_grip(-0.3, 0.0, (1, 0)), edge_grip(0.3, 0.0, (-1, 0))]
    g = board.gravity_wrench(np.array([0, 0, 0, 0, 0, 0, 1.0]))
    on_line = force_wrench(np.array([0.1, 0.0, 0.01]), np.array([0, 0, -12.0])) + g
    off_line = force_wrench(np.array([0.0, 0.15, 0.01]), np.array([0, 0, -12.0])) + g
    assert both(grips, on_line)
    # 1.8 N·m about the grasp line, only 2 x 0.3 N·m of gripper moment act on it
    assert not both(grips, off_line)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batched_table_matches_linprog_on_random_cases(seed):
    rng = np.random.default_rng(seed)
    geoms, gripss = [], []
    for _ in range(12):
        a, b = rng.uniform(0, 2 * np.pi, 2)
        gl = edge_grip(
            0.3 * np.cos(a),
            0.2 * np.sin(a),
            (-np.cos(a), -np.sin(a)),
            effort=rng.uniform(5, 50, 7),
            J=rng.normal(size=(6, 7)) * 0.3,
        )
        gr = edge_grip(
            0.3 * np.cos(b),
            0.2 * np.sin(b),
            (-np.cos(b), -np.sin(b)),
            effort=rng.uniform(5, 50, 7),
            J=rng.normal(size=(6, 7)) * 0.3,
        )
        geoms.append(pair_geometry(gl.grasp, gr.grasp, BOX))
        gripss.append([gl, gr])
    w = np.concatenate([rng.normal(size=(20, 3)) * 15, rng.normal(size=(20, 3)) * 1.5], axis=1)
    S = StabilityTable(geoms, gripss, BOX).check(w)
    ref = np.array([[is_stable_linprog(g, x, BOX) for x in w] for g in gripss])
    assert S.any() and (~S).any()
    np.testing.assert_array_equal(S, ref)


def test_zonotope_contains_images_of_box_points():
    rng = np.random.default_rng(3)
    gl, gr = edge_grip(-0.3, 0.05, (1, 0)), edge_grip(0.1, 0.2, (0, -1))
    g = pair_geometry(gl.grasp, gr.grasp, BOX)
    fc = pair_facets([g])[0]
    lo, hi = np.tile(BOX.lower, 2), np.tile(BOX.upper, 2)
    f = rng.uniform(lo, hi, size=(200, 12))
    y = f @ g.W.T
    d = np.abs(y @ fc.normals.T - fc.center)
    assert np.all(d <= fc.halfwidth + 1e-9)
    # a box vertex maximises some facet functional: the bound is tight
    assert np.isclose(
        np.min(
            fc.halfwidth
            - np.abs((np.where(fc.normals @ g.G > 0, 1, -1) * (fc.normals @ g.G)).sum(1))
        ),
        0,
    )


def test_facet_normals_are_orthogonal_to_their_generators():
    import itertools

    rng = np.random.default_rng(5)
    G = rng.normal(size=(2, 6, 12))
    N = facet_normals(G)
    for b in range(2):
        for f, S in enumerate(itertools.combinations(range(12), 5)):
            n = N[b, f] / np.linalg.norm(N[b, f])
            assert np.abs(n @ G[b][:, list(S)]).max() < 1e-10
