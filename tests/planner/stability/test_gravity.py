"""Holding the board against its weight alone (no task force): hand-computed bounds."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from forceplan.planner.model.board import GRAVITY
from forceplan.planner.sequence.problem import Layer1Problem, force_no_pair_holds
from forceplan.planner.task import Force
from forceplan.planner.taskgen import generate_tasks

#: Largest moment two grippers can exert about any axis [N·m]: each at most
#: |Mx| + |My| + |Mz| = 0.3 + 0.05 + 0.1 of the wrench box.
MAX_PAIR_MOMENT = 2 * (0.3 + 0.05 + 0.1)


@pytest.fixture(scope="module")
def heavy() -> Layer1Problem:
    # a 1 kg board: the weight alone then needs the grip line within 9 cm of the centre
    task = generate_tasks("tick-drilling", 1, 3, mass=1.0)[0]
    return Layer1Problem(replace(task, forces=task.forces[:2]))


def _grip_line_distance(pb: Layer1Problem, pairs: np.ndarray) -> np.ndarray:
    """Distance [m] in the board plane from the centre of mass (the origin) to the line
    through the two grip points. Shape (n,)."""
    L, R = pb.reach.states["left"], pb.reach.states["right"]
    out = []
    for a, b in pairs:
        p = pb.grasps.grasps[L[a].grasp].position[:2]
        q = pb.grasps.grasps[R[b].grasp].position[:2]
        d = q - p
        out.append(abs(d[0] * p[1] - d[1] * p[0]) / np.linalg.norm(d))
    return np.array(out)


def test_weight_alone_fails_when_the_grip_line_misses_the_centre_of_mass(heavy) -> None:
    # The board is horizontal at x, so the grip line is horizontal: both grip forces act on
    # it and only the grippers' own moments resist the weight's moment m·g·d about it.
    pairs = heavy.sample_pairs(600, np.random.default_rng(1))
    d = _grip_line_distance(heavy, pairs)
    ok = heavy.gravity_stability(pairs)
    far = d * heavy.task.board.mass * GRAVITY > MAX_PAIR_MOMENT + 1e-6
    assert far.sum() > 50 and ok.sum() > 20
    assert not ok[far].any()
    # the ones that pass are those whose grip line passes near the centre of mass
    assert np.all(d[ok] <= MAX_PAIR_MOMENT / (heavy.task.board.mass * GRAVITY) + 1e-6)


def test_a_force_that_cancels_the_weight_is_not_the_weight_alone(heavy) -> None:
    # A push of m·g straight up at the centre of mass cancels the weight: every
    # configuration resists weight + push (zero net wrench), not every one the weight alone.
    w = heavy.task.board.mass * GRAVITY
    task = replace(heavy.task, forces=(Force("drill", (0.0, 0.0, -0.01), (0.0, 0.0, w)),))
    pb = Layer1Problem(task)
    pairs = pb.sample_pairs(300, np.random.default_rng(2))
    S, _ = pb.stability(pairs)
    assert np.allclose(pb.wrenches, 0.0, atol=1e-9)
    assert S.all()
    assert not pb.gravity_stability(pairs).all()


def test_the_light_board_is_held_by_nearly_every_configuration() -> None:
    task = generate_tasks("tick-drilling", 1, 3, mass="light")[0]
    pb = Layer1Problem(replace(task, forces=task.forces[:2]))
    pairs = pb.sample_pairs(300, np.random.default_rng(3))
    assert pb.gravity_stability(pairs).mean() > 0.95


def test_infeasibility_is_proved_over_every_reachable_pair(heavy) -> None:
    # force 0 cancels the weight (any pair that holds the board alone resists it); force 1,
    # 500 N, is beyond every wrench box: it alone makes the task infeasible
    w = heavy.task.board.mass * GRAVITY
    forces = (
        Force("drill", (0.0, 0.0, -0.01), (0.0, 0.0, w)),
        Force("drill", (0.0, 0.0, 0.01), (0.0, 0.0, -500.0)),
    )
    pb = Layer1Problem(replace(heavy.task, forces=forces))
    assert force_no_pair_holds(pb) == 1
    assert force_no_pair_holds(Layer1Problem(replace(heavy.task, forces=forces[:1]))) is None
