"""The grasp-closure manifold of the closed chain: its Jacobian (finite differences), the
Newton projection, densification with the left arm leading, and CBiRRT on it."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.model.robot import load_baxter
from forceplan.planner.regrasp.motion.closed_chain import CBiRRTOptions, cbirrt
from forceplan.planner.regrasp.motion.closure import (
    closure_error,
    closure_jacobian,
    follow_left,
    newton_project,
)


@pytest.fixture(scope="module")
def arms() -> tuple[ArmKinematics, ArmKinematics]:
    robot = load_baxter()
    return ArmKinematics(robot, "left"), ArmKinematics(robot, "right")


def _chain(arms, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Joints x inside the limits and the closure C that x satisfies exactly."""
    kl, kr = arms
    rng = np.random.default_rng(seed)
    lo = np.concatenate([kl.lower, kr.lower])
    hi = np.concatenate([kl.upper, kr.upper])
    x = rng.uniform(lo + 0.3 * (hi - lo), hi - 0.3 * (hi - lo))
    TL = kl.forward(x[None, :7])[0][0]
    TR = kr.forward(x[None, 7:])[0][0]
    return x, np.linalg.inv(TL) @ TR


def _on_manifold_goal(arms, x: np.ndarray, C: np.ndarray, seed: int) -> np.ndarray:
    """Another point of the same manifold, about 0.4 rad away, inside the limits."""
    kl, kr = arms
    lo = np.concatenate([kl.lower, kr.lower])
    hi = np.concatenate([kl.upper, kr.upper])
    rng = np.random.default_rng(seed)
    for _ in range(50):
        d = rng.normal(size=14)
        y = newton_project(kl, kr, C, x + 0.4 * d / np.linalg.norm(d), tol=1e-8, iterations=50)
        if y is not None and np.all(y > lo) and np.all(y < hi):
            return y
    raise AssertionError("no second manifold point")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_closure_jacobian_matches_finite_differences_on_the_manifold(arms, seed) -> None:
    kl, kr = arms
    x, C = _chain(arms, seed)
    assert np.linalg.norm(closure_error(kl, kr, C, x)) < 1e-12
    J = closure_jacobian(kl, kr, C, x)
    h = 1e-6
    Jn = np.zeros((6, 14))
    for i in range(14):
        d = np.zeros(14)
        d[i] = h
        Jn[:, i] = (closure_error(kl, kr, C, x + d) - closure_error(kl, kr, C, x - d)) / (2 * h)
    np.testing.assert_allclose(J, Jn, atol=1e-7)


def test_closure_error_is_the_right_grippers_offset(arms) -> None:
    # moving only the right arm's first joint by a small angle a: the error's rotation
    # part is a about that joint's axis (the left gripper, hence T_L·C, has not moved)
    kl, kr = arms
    x, C = _chain(arms, 3)
    y = x.copy()
    y[7] += 1e-3
    e = closure_error(kl, kr, C, y)
    axis = kr.forward(x[None, 7:])[1][0, 0]
    np.testing.assert_allclose(e[3:], 1e-3 * axis, atol=1e-8)


def test_newton_projection_lands_on_the_manifold(arms) -> None:
    kl, kr = arms
    x, C = _chain(arms, 4)
    rng = np.random.default_rng(0)
    y0 = x + rng.normal(0.0, 0.05, 14)
    assert np.linalg.norm(closure_error(kl, kr, C, y0)) > 1e-2
    y = newton_project(kl, kr, C, y0, tol=1e-6)
    assert y is not None
    assert np.linalg.norm(closure_error(kl, kr, C, y)) < 1e-6
    assert newton_project(kl, kr, C, y0, tol=1e-6, iterations=0) is None


def test_follow_left_densifies_and_keeps_the_chain_closed(arms) -> None:
    kl, kr = arms
    x, C = _chain(arms, 5)
    g = _on_manifold_goal(arms, x, C, 0)
    mid = newton_project(kl, kr, C, (x + g) / 2, tol=1e-8)
    dense = follow_left(kl, kr, C, [x, mid, g], step=0.03, max_jump=0.1)
    assert dense is not None
    np.testing.assert_array_equal(dense[0], x)
    np.testing.assert_array_equal(dense[-1], g)
    steps = np.max(np.abs(np.diff(np.array(dense), axis=0)), axis=1)
    assert np.all(steps <= 0.1)
    assert np.all(np.abs(np.diff(np.array(dense)[:, :7], axis=0)) <= 0.03 + 1e-12)
    errs = [np.linalg.norm(closure_error(kl, kr, C, y)) for y in dense]
    assert max(errs) < 1e-4


def test_cbirrt_connects_two_points_of_one_manifold(arms) -> None:
    kl, kr = arms
    x, C = _chain(arms, 6)
    g = _on_manifold_goal(arms, x, C, 1)
    o = CBiRRTOptions(max_checks=3000, step=0.08)
    path = cbirrt(kl, kr, C, x, g, lambda y: True, np.random.default_rng(0), o)
    assert path is not None
    np.testing.assert_array_equal(path[0], x)
    np.testing.assert_array_equal(path[-1], g)
    P = np.array(path)
    assert np.all(np.linalg.norm(np.diff(P, axis=0), axis=1) <= 2 * o.step + 1e-9)
    assert max(np.linalg.norm(closure_error(kl, kr, C, y)) for y in path) < 1e-3
    # the same generator seed gives the same path
    again = cbirrt(kl, kr, C, x, g, lambda y: True, np.random.default_rng(0), o)
    np.testing.assert_array_equal(np.array(again), P)


def test_cbirrt_reports_no_path_within_its_budget(arms) -> None:
    # every state but the two ends is invalid: no path, and the budget is respected
    kl, kr = arms
    x, C = _chain(arms, 7)
    g = _on_manifold_goal(arms, x, C, 2)
    calls = [0]

    def valid(y: np.ndarray) -> bool:
        calls[0] += 1
        return False

    path = cbirrt(kl, kr, C, x, g, valid, np.random.default_rng(0), CBiRRTOptions(max_checks=50))
    assert path is None
    assert calls[0] <= 50
