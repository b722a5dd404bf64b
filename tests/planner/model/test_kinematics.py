"""Forward kinematics, Jacobians (finite differences) and IK on the real Baxter."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.model.ik import ArmKinematics, IKOptions
from forceplan.planner.model.robot import load_baxter


def test_model_limits_from_urdf():
    b = load_baxter()
    for arm in ("left", "right"):
        np.testing.assert_allclose(b.arms[arm].effort, [50, 50, 50, 50, 15, 15, 15])
        assert b.arms[arm].joint_names[0] == f"{arm}_s0"


def test_batched_forward_matches_pinocchio():
    b = load_baxter()
    rng = np.random.default_rng(0)
    for arm in ("left", "right"):
        k = ArmKinematics(b, arm)
        q = rng.uniform(k.lower, k.upper, size=(6, 7))
        T, _, _ = k.forward(q)
        for i in range(6):
            np.testing.assert_allclose(T[i], b.gripper_pose(arm, q[i]).homogeneous, atol=1e-12)


def test_gripper_jacobian_by_finite_differences():
    b = load_baxter()
    q = np.array([0.2, -0.5, 0.3, 1.2, -0.4, 0.8, 0.1])
    J = b.gripper_jacobian("left", q)
    T0 = b.gripper_pose("left", q)
    eps = 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = eps
        d = pin.log6(T0.actInv(b.gripper_pose("left", q + dq))).vector / eps  # LOCAL twist
        np.testing.assert_allclose(J[:, j], d, atol=1e-5)


def test_ik_reaches_a_reachable_pose_with_distinct_solutions():
    b = load_baxter()
    rng = np.random.default_rng(1)
    k = ArmKinematics(b, "right")
    q_true = np.array([0.3, -0.6, 0.2, 1.4, 0.1, 0.9, -0.2])
    target = b.gripper_pose("right", q_true)
    sols = k.solve(target.homogeneous[None], rng, IKOptions(restarts=16))[0]
    assert sols
    for q in sols:
        assert np.all(q >= k.lower - 1e-12) and np.all(q <= k.upper + 1e-12)
        err = pin.log6(b.gripper_pose("right", q).actInv(target)).vector
        assert np.linalg.norm(err) < 2e-4
    for i in range(len(sols)):
        for j in range(i):
            assert np.max(np.abs(sols[i] - sols[j])) > 0.3
    far = pin.SE3(np.eye(3), np.array([2.5, 0.0, 0.0]))
    assert k.solve(far.homogeneous[None], rng)[0] == []


def test_single_solution_ik_returns_the_first_converged_restart():
    """With max_solutions=1 the restarts after a pose's first converged one are dropped
    early; the answer is still the one the full run returns first (same random restarts)."""
    b = load_baxter()
    k = ArmKinematics(b, "left")
    rng = np.random.default_rng(3)
    q = rng.uniform(k.lower, k.upper, size=(40, 7))
    T = np.array([b.gripper_pose("left", qi).homogeneous for qi in q])
    T[20:, :3, 3] += rng.normal(0.0, 0.3, (20, 3))  # some out of reach
    one = k.solve(T, np.random.default_rng(7), IKOptions(restarts=6, max_solutions=1))
    full = k.solve(T, np.random.default_rng(7), IKOptions(restarts=6, max_solutions=6))
    assert sum(bool(s) for s in one) >= 15
    for a, f in zip(one, full, strict=True):
        assert len(a) == min(1, len(f))
        if a:
            np.testing.assert_array_equal(a[0], f[0])
