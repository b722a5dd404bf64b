"""Seeded DLS (continuation IK) at the joint limits: the active set of forceplan.planner.regrasp.common."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.model.robot import Baxter
from forceplan.planner.regrasp.common import dls, dls_batch


@pytest.fixture(scope="module")
def kin() -> ArmKinematics:
    return ArmKinematics(Baxter(), "right")


def _clipped_dls(kin: ArmKinematics, q: np.ndarray, target: np.ndarray, iterations: int) -> bool:
    """Plain DLS whose step is clipped at the limits (what dls did before the active set)."""
    q = q.copy()
    for _ in range(iterations):
        T, J = kin.pose_jacobian(q)
        err = np.concatenate([target[:3, 3] - T[:3, 3], pin.log3(target[:3, :3] @ T[:3, :3].T)])
        if np.linalg.norm(err[:3]) < 1e-5 and np.linalg.norm(err[3:]) < 1e-5:
            return True
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), err)
        dq *= min(1.0, 0.2 / max(np.max(np.abs(dq)), 1e-12))
        q = np.clip(q + dq, kin.lower, kin.upper)
    return False


def _cases(kin: ArmKinematics, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Targets reached with the wrist joint w1 exactly at its upper limit, and seeds 5 mm /
    a few mrad of joint motion away, also at that limit (a tracked retreat at the limit)."""
    rng = np.random.default_rng(7)
    out = []
    mid = (kin.lower + kin.upper) / 2
    half = (kin.upper - kin.lower) / 2
    while len(out) < n:
        q_true = mid + rng.uniform(-0.6, 0.6, 7) * half
        q_true[5] = kin.upper[5]
        seed = np.clip(q_true + rng.normal(0.0, 0.03, 7), kin.lower, kin.upper)
        seed[5] = kin.upper[5]
        T, _ = kin.pose_jacobian(q_true)
        out.append((seed, T))
    return out


def test_dls_solves_with_a_joint_held_at_its_limit(kin: ArmKinematics) -> None:
    cases = _cases(kin, 40)
    solved = 0
    clipped = 0
    for seed, T in cases:
        q = dls(kin, seed, T, 40)
        clipped += _clipped_dls(kin, seed, T, 40)
        if q is None:
            continue
        solved += 1
        assert np.all(q >= kin.lower - 1e-12) and np.all(q <= kin.upper + 1e-12)
        Tq, _ = kin.pose_jacobian(q)
        assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) < 1e-4
        assert np.linalg.norm(pin.log3(T[:3, :3] @ Tq[:3, :3].T)) < 1e-4
    # every target has a solution within the limits (q_true); the active set finds nearly all
    assert solved >= 36, solved
    assert solved > clipped, (solved, clipped)


def test_batched_dls_agrees_with_dls_at_the_limits(kin: ArmKinematics) -> None:
    cases = _cases(kin, 20)
    seeds = np.array([s for s, _ in cases])
    targets = np.array([T for _, T in cases])
    qb, ok = dls_batch(kin, seeds, targets, iterations=40)
    for (seed, T), q, good in zip(cases, qb, ok, strict=True):
        q1 = dls(kin, seed, T, 40)
        assert good == (q1 is not None)
        if good:
            assert np.allclose(q, q1, atol=1e-4)


def _down_in(R: np.ndarray) -> np.ndarray:
    """Gravity's direction in a frame of rotation R (3, 3)."""
    return R.T @ np.array([0.0, 0.0, -1.0])


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip(a @ b, -1.0, 1.0)))


def test_level_path_turns_gravity_on_its_great_circle_and_yaws_apart() -> None:
    # hand case: a level frame (gravity along its -z) tilted by 0.3 rad about its x axis
    # and turned by pi/2 about the vertical. Along the level path gravity's direction in
    # the frame tilts by 0.3 t about x (the yaw about the vertical does not move it); the
    # SE(3) geodesic mixes the two and takes it off that great circle.
    from forceplan.planner.regrasp.common import interpolate_level, interpolate_se3, level_steps

    a = pin.SE3(np.eye(3), np.zeros(3))
    Rb = pin.exp3(np.array([0.0, 0.0, np.pi / 2])) @ pin.exp3(np.array([0.3, 0.0, 0.0]))
    b = pin.SE3(Rb, np.array([0.1, 0.0, 0.2]))
    for t in np.linspace(0.0, 1.0, 11):
        P = interpolate_level(a, b, t)
        u = _down_in(P.rotation)
        expected = pin.exp3(np.array([-0.3 * t, 0.0, 0.0])) @ np.array([0.0, 0.0, -1.0])
        np.testing.assert_allclose(u, expected, atol=1e-12)
        np.testing.assert_allclose(P.translation, [0.1 * t, 0.0, 0.2 * t], atol=1e-12)
    np.testing.assert_allclose(interpolate_level(a, b, 1.0).homogeneous, b.homogeneous, atol=1e-12)
    u_mid = _down_in(interpolate_se3(a, b, 0.5).rotation)
    assert abs(u_mid[1]) > 0.01  # the geodesic's gravity leaves the y = 0 great circle
    # steps: 0.3 rad of tilt and pi/2 of yaw, both counted
    assert level_steps(a, b) >= int(np.ceil((0.3 + np.pi / 2) / 0.05)) - 1


def test_level_path_ends_at_both_poses_and_keeps_gravity_on_the_arc() -> None:
    from forceplan.planner.regrasp.common import interpolate_level

    rng = np.random.default_rng(3)
    for _ in range(50):
        a = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        b = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        np.testing.assert_allclose(
            interpolate_level(a, b, 0.0).homogeneous, a.homogeneous, atol=1e-9
        )
        np.testing.assert_allclose(
            interpolate_level(a, b, 1.0).homogeneous, b.homogeneous, atol=1e-9
        )
        u1, u2 = _down_in(a.rotation), _down_in(b.rotation)
        th = _angle(u1, u2)
        for t in (0.25, 0.5, 0.75):
            u = _down_in(interpolate_level(a, b, t).rotation)
            assert abs(_angle(u, u1) - t * th) < 1e-7
            assert abs(_angle(u, u2) - (1 - t) * th) < 1e-7


def test_dls_batch_over_both_arms_is_each_arms_own():
    """One batch mixing the arms row by row gives each arm's own batched DLS, exactly."""
    from forceplan.planner.model.ik import ArmKinematics, BimanualKinematics
    from forceplan.planner.model.robot import ARMS, load_baxter
    from forceplan.planner.regrasp.common import dls_batch

    robot = load_baxter()
    kins = [ArmKinematics(robot, a) for a in ARMS]
    both = BimanualKinematics(kins)
    rng = np.random.default_rng(3)
    q = np.concatenate([rng.uniform(k.lower, k.upper, (6, 7)) for k in kins])
    rows = np.repeat([0, 1], 6)
    # targets: a 0.05 rad joint offset away, and one unreachable (far outside the workspace)
    tg = np.concatenate([k.forward(q[rows == j] + 0.05)[0] for j, k in enumerate(kins)])
    tg[3, :3, 3] += 5.0
    qa, oka = dls_batch(both, q, tg, iterations=20, rows=rows)
    for j, k in enumerate(kins):
        T, axes, origins = both.forward(q, rows)
        np.testing.assert_array_equal(T[rows == j], k.forward(q[rows == j])[0])
        qb, okb = dls_batch(k, q[rows == j], tg[rows == j], iterations=20)
        np.testing.assert_array_equal(qa[rows == j], qb)
        np.testing.assert_array_equal(oka[rows == j], okb)
    assert not oka[3] and oka.sum() >= 9
