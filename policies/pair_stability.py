"""Pair-conditioned stability head: the predicted Eq. 1 verdict of *any* grasp pair.

The proposer's first stability head (:meth:`forceplan.policies.proposer.GraspProposer.stability_logits`)
has one output per slot pair of a fixed list, so it can only score (and propose) those
pairs. :class:`PairStability` instead reads the force, the board and both grasps'
features (:attr:`forceplan.envs.slots.SlotSpace.slot_features`: position, inward approach,
flip) and returns one logit, so it scores every grasp pair of the board's grasp set, hence
every candidate configuration at the pose (an arm state is scored by its grasp). It is
trained on the same exact verdicts as the first head (:func:`forceplan.training.train.fit_pair_head`).
Its predictions only rank proposals; every proposal is still checked by the planner.
"""

from __future__ import annotations

import numpy as np
import torch as th
from torch import nn

#: Width of :func:`pair_inputs`' rows.
PAIR_FEATURES = 37


def pair_inputs(force: th.Tensor, board: th.Tensor, left: th.Tensor, right: th.Tensor) -> th.Tensor:
    """Network input of (force, board, left grasp, right grasp) rows. Shape (N, 37).

    Args:
        force: Encoded forces [point (3) m, force (3) N, torque (3) N·m], object frame
            (:func:`forceplan.envs.force_sequence.encode_force`). Shape (N, 9).
        board: Encoded boards [is_disc, size_0, size_1, mass] (m, m, kg). Shape (N, 4).
        left, right: Slot features [x, y, approach x, approach y, flip] of the grasps
            (m, -, -, -); the grasp point lies at mid-thickness (z = 0). Shape (N, 5) each.

    Besides the scaled raw inputs, the rows carry what Eq. 1's exact stages look at: the
    force point relative to each grasp point, the grip line, the moment of the force about
    the grip line (only the grippers' moments resist it) and about each grasp point.
    """
    p, f, tau = force[:, :3], force[:, 3:6], force[:, 6:9]
    gl = th.cat([left[:, :2], th.zeros_like(left[:, :1])], dim=1)
    gr = th.cat([right[:, :2], th.zeros_like(right[:, :1])], dim=1)
    d = gr - gl
    length = th.linalg.vector_norm(d, dim=1, keepdim=True)
    u = d / length.clamp_min(1e-6)
    ml = th.linalg.cross(p - gl, f)
    mr = th.linalg.cross(p - gr, f)
    line = (u * (ml + tau)).sum(dim=1, keepdim=True)
    return th.cat(
        [
            p * 4.0,
            f / 30.0,
            tau / 10.0,
            board[:, :1],
            board[:, 1:3] * 2.0,
            board[:, 3:4],
            left[:, :2] * 2.0,
            left[:, 2:],
            right[:, :2] * 2.0,
            right[:, 2:],
            (p[:, :2] - gl[:, :2]) * 4.0,
            (p[:, :2] - gr[:, :2]) * 4.0,
            d[:, :2] * 2.0,
            length * 2.0,
            line / 3.0,
            ml / 3.0,
            mr / 3.0,
        ],
        dim=1,
    )


class PairStability(nn.Module):
    """Predicted log-odds that a (left grasp, right grasp) pair resists a force.

    Args:
        slot_features: Features of every grasp slot of the board (the grasp set's order).
            Shape (S, 5) [m, -, -, -].
        hidden: Width of the three hidden layers.
    """

    def __init__(self, slot_features: list[list[float]] | np.ndarray, hidden: int = 128) -> None:
        super().__init__()
        sf = th.as_tensor(np.asarray(slot_features, dtype=np.float32).reshape(-1, 5))
        self.register_buffer("slot_features", sf)
        self.net = nn.Sequential(
            nn.Linear(PAIR_FEATURES, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 1),
        )

    @property
    def n_slots(self) -> int:
        return int(self.slot_features.shape[0])

    def forward(
        self, force: th.Tensor, board: th.Tensor, left: th.Tensor, right: th.Tensor
    ) -> th.Tensor:
        """Logits of rows. force (N, 9), board (N, 4), left / right slot indices (N,) -> (N,)."""
        x = pair_inputs(force, board, self.slot_features[left], self.slot_features[right])
        return self.net(x)[:, 0]

    def grid(
        self, force: np.ndarray, board: np.ndarray, left: np.ndarray, right: np.ndarray
    ) -> np.ndarray:
        """Logits of every force against every (left slot, right slot) pair, without gradients.

        Args:
            force: Encoded forces. Shape (m, 9).
            board: The encoded board. Shape (4,).
            left, right: Slot index of each pair. Shape (Q,) int each.

        Returns:
            Shape (m, Q) float64.
        """
        lt = th.as_tensor(np.asarray(left, dtype=np.int64))
        rt = th.as_tensor(np.asarray(right, dtype=np.int64))
        Q = len(lt)
        b = th.as_tensor(np.asarray(board, dtype=np.float32)).reshape(1, 4).expand(Q, 4)
        out = np.zeros((len(force), Q))
        with th.no_grad():
            for i, f in enumerate(np.asarray(force, dtype=np.float32)):
                ft = th.as_tensor(f).reshape(1, 9).expand(Q, 9)
                out[i] = self(ft, b, lt, rt).numpy()
        return out
