"""The pair-conditioned stability head."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from forceplan.policies.pair_stability import (
    GRIP_RATIO_FEATURES,
    PAIR_FEATURES,
    PairStability,
    pair_inputs,
)


def test_pair_inputs_carry_the_grip_line_moment():
    # grasps at (-0.3, 0) and (0.3, 0): the grip line is the object x axis; a 10 N push
    # down at (0, 0.1) has a moment of -1 N·m about +x (r × f = (0.1 · -10, 0, 0))
    force = th.tensor([[0.0, 0.1, 0.01, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0]])
    board = th.tensor([[0.0, 0.6, 0.4, 0.1]])
    left = th.tensor([[-0.3, 0.0, 1.0, 0.0, 1.0]])
    right = th.tensor([[0.3, 0.0, -1.0, 0.0, -1.0]])
    x = pair_inputs(force, board, left, right)
    assert x.shape == (1, PAIR_FEATURES) and th.isfinite(x).all()
    line = x[0, 30].item() * 3.0
    assert np.isclose(line, -1.0, atol=1e-6)
    # swapping the grippers flips the line's direction, hence the moment's sign
    assert np.isclose(pair_inputs(force, board, right, left)[0, 30].item() * 3.0, 1.0, atol=1e-6)


def test_grid_matches_rows():
    th.manual_seed(0)
    sf = np.random.default_rng(0).uniform(-0.3, 0.3, (6, 5)).astype(np.float32)
    head = PairStability(sf, hidden=8)
    rng = np.random.default_rng(1)
    force = rng.normal(size=(3, 9)).astype(np.float32)
    board = np.array([0.0, 0.6, 0.4, 0.1], dtype=np.float32)
    left, right = np.array([0, 1, 5, 2]), np.array([3, 3, 4, 0])
    z = head.grid(force, board, left, right)
    assert z.shape == (3, 4)
    with th.no_grad():
        row = head(
            th.as_tensor(force[2:3]),
            th.as_tensor(board[None]),
            th.as_tensor(left[1:2]),
            th.as_tensor(right[1:2]),
        )
    assert np.isclose(z[2, 1], float(row[0]), atol=1e-6)
    assert head.n_slots == 6


def _default_grasps():
    from forceplan.planner.config import load_defaults
    from forceplan.planner.sequence.problem import default_grasp_set

    d = load_defaults()
    gs = default_grasp_set("box", (0.6, 0.4, 0.02), d)
    feat = np.array(
        [
            [g.position[0], g.position[1], g.rotation[0, 2], g.rotation[1, 2], g.flip]
            for g in gs.grasps
        ]
    )
    return d.wrench_box, gs.grasps, feat


def test_grasp_frames_are_the_grasp_sets_frames():
    from forceplan.policies.pair_stability import grasp_frames

    _, gs, feat = _default_grasps()
    R, p = grasp_frames(th.as_tensor(feat, dtype=th.float64))
    assert np.allclose(R.numpy(), np.stack([g.rotation for g in gs]), atol=1e-12)
    assert np.allclose(p.numpy(), np.stack([g.position for g in gs]), atol=1e-12)


def test_least_norm_ratio_is_the_zonotope_modules_least_norm_wrench():
    from forceplan.planner.stability.zonotope import pair_geometries
    from forceplan.policies.pair_stability import least_norm_ratio

    box, gs, feat = _default_grasps()
    rng = np.random.default_rng(3)
    idx = rng.integers(0, len(gs), (40, 2))
    idx = idx[[gs[a].point_index != gs[b].point_index for a, b in idx]]  # two points

    def homogeneous(g):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = g.rotation, g.position
        return T

    geo = pair_geometries(
        np.stack([homogeneous(gs[a]) for a in idx[:, 0]]),
        np.stack([homogeneous(gs[b]) for b in idx[:, 1]]),
        box,
    )
    w = rng.normal(size=(len(idx), 6)) * [10, 10, 10, 1, 1, 1]
    lo, hi = np.tile(box.lower, 2), np.tile(box.upper, 2)
    want = np.stack(
        [(g.f0 + g.K @ w[i] - (lo + hi) / 2) / ((hi - lo) / 2) for i, g in enumerate(geo)]
    )
    got = least_norm_ratio(
        th.as_tensor(w),
        th.as_tensor(feat[idx[:, 0]]),
        th.as_tensor(feat[idx[:, 1]]),
        th.as_tensor(box.lower),
        th.as_tensor(box.upper),
    ).numpy()
    assert np.allclose(got, want, atol=1e-9)
    # the grip wrenches balance the wrench: W (c + h u) = -w
    for i, g in enumerate(geo):
        f = (lo + hi) / 2 + (hi - lo) / 2 * got[i]
        assert np.allclose(g.W @ f, -w[i], atol=1e-9)


def test_grip_ratio_of_a_level_board_held_at_both_ends():
    # grippers at (-0.3, 0) and (0.3, 0), approaching inward, y up: only their y axes are
    # vertical, so the weight needs Fy_l + Fy_r = m g and the least |u| is (m g / 2) / 40
    # (box ±40 N). By symmetry the least-norm solution lifts half with each, squeezes at
    # the centre of the palm range (the squeeze cancels) and exerts no moment: it is the
    # minimax one, and after one reweighting (onto the two Fy) both bounds are exact.
    from forceplan.policies.pair_stability import (
        grip_ratio_bounds,
        grip_ratio_features,
        least_norm_ratio,
    )

    box, _, _ = _default_grasps()
    lo, hi = th.as_tensor(box.lower), th.as_tensor(box.upper)
    left = th.tensor([[-0.3, 0.0, 1.0, 0.0, 1.0]], dtype=th.float64)
    right = th.tensor([[0.3, 0.0, -1.0, 0.0, 1.0]], dtype=th.float64)
    m = 0.4
    t = m * 9.81 / 2 / box.limits[1]
    weight = th.tensor([[0.0, 0.0, -m * 9.81, 0.0, 0.0, 0.0]], dtype=th.float64)
    u = least_norm_ratio(weight, left, right, lo, hi)[0].numpy()
    want = np.zeros(12)
    want[1] = want[7] = t
    assert np.allclose(np.abs(u), want, atol=1e-12)
    up, down = grip_ratio_bounds(weight, left, right, lo, hi, iterations=1)
    assert np.isclose(up.item(), t) and np.isclose(down.item(), t * np.sqrt(2 / 12))
    up, down = grip_ratio_bounds(weight, left, right, lo, hi, iterations=3)
    assert np.isclose(up.item(), t) and np.isclose(down.item(), t)
    no_force = th.zeros((1, 9), dtype=th.float64)
    board = th.tensor([[0.0, 0.6, 0.4, m]], dtype=th.float64)
    x = grip_ratio_features(no_force, board, left, right, lo, hi)[0].numpy()
    assert np.allclose(np.exp(2 * x), [t, t])


def test_grip_ratio_bounds_bracket_the_minimax_of_an_lp():
    # t* = min ||u||_inf s.t. G u = r, by HiGHS (variables u (12), t): the bounds bracket it
    from scipy.optimize import linprog

    from forceplan.policies.pair_stability import grip_ratio_bounds, least_norm_ratio

    box, gs, feat = _default_grasps()
    rng = np.random.default_rng(11)
    idx = rng.integers(0, len(gs), (30, 2))
    idx = idx[[gs[a].point_index != gs[b].point_index for a, b in idx]]
    w = rng.normal(size=(len(idx), 6)) * [10, 10, 10, 0.5, 0.5, 0.5]
    args = (
        th.as_tensor(w),
        th.as_tensor(feat[idx[:, 0]]),
        th.as_tensor(feat[idx[:, 1]]),
        th.as_tensor(box.lower),
        th.as_tensor(box.upper),
    )
    up1, _ = grip_ratio_bounds(*args, iterations=1)
    u1 = least_norm_ratio(*args).abs().amax(dim=1)
    assert th.allclose(up1, u1)
    up, down = grip_ratio_bounds(*args, iterations=6)
    assert (up <= up1 + 1e-12).all()
    lo, hi = np.tile(box.lower, 2), np.tile(box.upper, 2)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    from forceplan.planner.model.wrench import grasp_matrix

    for i, (a, b) in enumerate(idx):
        W = grasp_matrix([gs[a].se3, gs[b].se3])
        G, r = W * h, -(W @ c + w[i])
        # |u_j| <= t  <=>  u_j - t <= 0 and -u_j - t <= 0
        A = np.vstack(
            [
                np.hstack([np.eye(12), -np.ones((12, 1))]),
                np.hstack([-np.eye(12), -np.ones((12, 1))]),
            ]
        )
        res = linprog(
            np.r_[np.zeros(12), 1.0],
            A_ub=A,
            b_ub=np.zeros(24),
            A_eq=np.hstack([G, np.zeros((6, 1))]),
            b_eq=r,
            bounds=[(None, None)] * 13,
            method="highs",
        )
        assert res.status == 0
        tol = 1e-5 * max(res.fun, 1.0)  # HiGHS stops within its own tolerances
        assert down[i].item() <= res.fun + tol and res.fun <= up[i].item() + tol


def test_the_grip_ratio_bounds_agree_with_the_zonotopes_exact_test():
    # an upper bound <= 1 proves -w inside the zonotope W(box), a lower bound > 1 proves it
    # outside: the exact H-representation must agree with every decided case
    from forceplan.planner.stability.zonotope import pair_facets, pair_geometries
    from forceplan.policies.pair_stability import grip_ratio_bounds

    box, gs, feat = _default_grasps()
    rng = np.random.default_rng(5)
    idx = rng.integers(0, len(gs), (300, 2))
    idx = idx[[gs[a].point_index != gs[b].point_index for a, b in idx]]  # two points
    w = rng.normal(size=(len(idx), 6)) * [12, 12, 12, 0.4, 0.4, 0.4]
    up, down = grip_ratio_bounds(
        th.as_tensor(w),
        th.as_tensor(feat[idx[:, 0]]),
        th.as_tensor(feat[idx[:, 1]]),
        th.as_tensor(box.lower),
        th.as_tensor(box.upper),
    )
    inside, outside = (up <= 1.0).numpy(), (down > 1.0).numpy()
    assert inside.sum() > 10 and outside.sum() > 10  # both kinds occur
    assert not (inside & outside).any()

    def homogeneous(g):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = g.rotation, g.position
        return T

    geo = pair_geometries(
        np.stack([homogeneous(gs[a]) for a in idx[:, 0]]),
        np.stack([homogeneous(gs[b]) for b in idx[:, 1]]),
        box,
    )
    for i, F in enumerate(pair_facets(geo)):
        ok = np.all(np.abs(F.normals @ -w[i] - F.center) <= F.halfwidth + 1e-9)
        if inside[i]:
            assert ok
        if outside[i]:
            assert not ok


def test_a_head_with_a_wrench_box_reads_the_grip_ratio_features():
    th.manual_seed(0)
    box, _, feat = _default_grasps()
    wb = [*box.lower.tolist(), *box.upper.tolist()]
    head = PairStability(feat[:8].astype(np.float32), hidden=8, wrench_box=wb)
    assert head.net[0].in_features == PAIR_FEATURES + GRIP_RATIO_FEATURES
    z = head.grid(
        np.zeros((2, 9), np.float32), np.array([0, 0.6, 0.4, 0.1], np.float32), [0, 1], [4, 5]
    )
    assert z.shape == (2, 2) and np.isfinite(z).all()
    with pytest.raises(ValueError, match="wrench_box"):
        PairStability(feat[:8], hidden=8, wrench_box=wb[:6])


def test_grip_ratio_features_take_the_weight_at_the_tasks_pose():
    # the default weight is the level board's: Board.gravity_wrench at the default pose; a
    # board turned on its edge (90 deg about x) weighs along its -y instead, and the
    # features follow the wrench they are given
    from forceplan.planner.model.board import Board
    from forceplan.policies.pair_stability import grip_ratio_bounds, grip_ratio_features

    box, _, feat = _default_grasps()
    lo, hi = th.as_tensor(box.lower), th.as_tensor(box.upper)
    board = Board("box", (0.6, 0.4, 0.02), 0.4)
    enc = th.tensor([[0.0, 0.6, 0.4, 0.4]], dtype=th.float64)
    force = th.tensor([[0.1, 0.05, 0.01, 0.0, 0.0, -8.0, 0.0, 0.0, 0.0]], dtype=th.float64)
    left = th.as_tensor(feat[3:4])
    right = th.as_tensor(feat[200:201])
    level = board.gravity_wrench(np.array([0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0]))
    a = grip_ratio_features(force, enc, left, right, lo, hi)
    b = grip_ratio_features(force, enc, left, right, lo, hi, weight=th.as_tensor(level)[None])
    assert th.allclose(a, b)
    s = np.sqrt(0.5)
    edge = board.gravity_wrench(np.array([0.62, 0.0, 0.15, s, 0.0, 0.0, s]))
    assert np.allclose(edge[:3], [0.0, -0.4 * 9.81, 0.0], atol=1e-9)
    c = grip_ratio_features(force, enc, left, right, lo, hi, weight=th.as_tensor(edge)[None])
    w = th.tensor([[0.0, 0.0, -8.0, 0.05 * -8.0, -0.1 * -8.0, 0.0]], dtype=th.float64)
    up, down = grip_ratio_bounds(w + th.as_tensor(edge)[None], left, right, lo, hi, 6)
    assert th.allclose(c, th.stack([up, down], dim=1).clamp(1e-2, 1e3).log() / 2.0)
    assert not th.allclose(a, c)
