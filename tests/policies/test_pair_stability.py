"""The pair-conditioned stability head."""

from __future__ import annotations

import numpy as np
import torch as th

from forceplan.policies.pair_stability import PAIR_FEATURES, PairStability, pair_inputs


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
