"""Pair-conditioned stability head: the predicted Eq. 1 verdict of *any* grasp pair.

The proposer's first stability head (:meth:`forceplan.policies.proposer.GraspProposer.stability_logits`)
has one output per slot pair of a fixed list, so it can only score (and propose) those
pairs. :class:`PairStability` instead reads the force, the board and both grasps'
features (:attr:`forceplan.envs.slots.SlotSpace.slot_features`: position, inward approach,
flip) and returns one logit, so it scores every grasp pair of the board's grasp set, hence
every candidate configuration at the pose (an arm state is scored by its grasp). It is
trained on the same exact verdicts as the first head (:func:`forceplan.training.train.fit_pair_head`).
Its predictions only rank proposals; every proposal is still checked by the planner.

Given the grip's wrench box, the head also reads :func:`grip_ratio_features`: bounds on
how far out of their boxes the grip wrenches that balance the force and the weight must
reach (Eq. 1's grasp part without the joint torques), from a few weighted least-norm
solves rather than an LP. An upper bound at most 1 proves the grasp part feasible, a lower
bound above 1 refutes it, and in between they order the pairs by how nearly they hold,
which is what ranks the few pairs that resist a rare hard cut.
"""

from __future__ import annotations

import numpy as np
import torch as th
from torch import nn

#: Width of :func:`pair_inputs`' rows.
PAIR_FEATURES = 37
#: Width of :func:`grip_ratio_features`' rows (the head's extra input given a wrench box).
GRIP_RATIO_FEATURES = 2
#: Lawson iterations of :func:`grip_ratio_features`.
GRIP_RATIO_ITERATIONS = 6
GRAVITY = 9.81  # [m/s^2], as forceplan.planner.model.board.GRAVITY


def grasp_frames(slot: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
    """object_T_gripper of grasps from their slot features [x, y, approach x, approach y, flip].

    The gripper's z is the in-plane approach, its y is ``flip`` times the board normal and
    x = y × z (:func:`forceplan.planner.model.grasps.grasp_rotation`); the grasp point lies at
    mid-thickness. Shapes: slot (N, 5) -> rotation (N, 3, 3) (columns x, y, z), position (N, 3) m.
    """
    ax, ay, flip = slot[:, 2], slot[:, 3], slot[:, 4]
    zero = th.zeros_like(ax)
    x = th.stack([-flip * ay, flip * ax, zero], dim=1)
    y = th.stack([zero, zero, flip], dim=1)
    z = th.stack([ax, ay, zero], dim=1)
    return th.stack([x, y, z], dim=2), th.stack([slot[:, 0], slot[:, 1], zero], dim=1)


def _adjoint(R: th.Tensor, p: th.Tensor) -> th.Tensor:
    """Wrench adjoint [[R, 0], [p^ R, R]] of object_T_gripper. Shapes (N, 3, 3), (N, 3) -> (N, 6, 6)."""
    pR = th.linalg.cross(p[:, :, None].expand_as(R), R, dim=1)
    top = th.cat([R, th.zeros_like(R)], dim=2)
    bottom = th.cat([pR, R], dim=2)
    return th.cat([top, bottom], dim=1)


def least_norm_ratio(
    wrench: th.Tensor,
    left: th.Tensor,
    right: th.Tensor,
    lower: th.Tensor,
    upper: th.Tensor,
    weights: th.Tensor | None = None,
) -> th.Tensor:
    """Box-normalised least-norm grip wrenches that balance ``wrench``: W f = -wrench.

    With the box centre c and half-widths h (both grippers stacked, (12,)), the grip
    wrenches are f = c + h u, and u minimises sum_i weights_i u_i^2 subject to the balance:
    u = -D Gᵀ (G D Gᵀ)⁻¹ (W c + wrench), G = W h, D = diag(1 / weights). With equal weights
    this is :func:`forceplan.planner.stability.zonotope.pair_geometry`'s ``f0 + K w``.
    Every |u_i| <= 1 proves the grasp part of Eq. 1 feasible (the joint torques are not
    looked at).

    Args:
        wrench: The wrench to balance [F (3) N, M (3) N·m], object frame about its origin.
            Shape (N, 6).
        left, right: Slot features of the grasps. Shape (N, 5) each.
        lower, upper: One gripper's box bounds, gripper frame. Shape (6,) each.
        weights: Positive weights of the 12 coordinates. Shape (N, 12); None: all equal.

    Returns:
        u. Shape (N, 12).
    """
    W = th.cat([_adjoint(*grasp_frames(left)), _adjoint(*grasp_frames(right))], dim=2)
    c = th.cat([lower + upper, lower + upper]) / 2
    h = th.cat([upper - lower, upper - lower]) / 2
    G = W * h
    r = -(W @ c + wrench)
    return _weighted_least_norm(G, r, weights)


def _weighted_least_norm(G: th.Tensor, r: th.Tensor, weights: th.Tensor | None) -> th.Tensor:
    """argmin sum_i weights_i u_i^2 subject to G u = r. Shapes (N, 6, 12), (N, 6), (N, 12) -> (N, 12)."""
    GD = G if weights is None else G / weights[:, None, :]
    y = th.linalg.solve(GD @ G.transpose(1, 2), r[:, :, None])
    return (GD.transpose(1, 2) @ y)[:, :, 0]


def grip_ratio_bounds(
    wrench: th.Tensor,
    left: th.Tensor,
    right: th.Tensor,
    lower: th.Tensor,
    upper: th.Tensor,
    iterations: int = 3,
) -> tuple[th.Tensor, th.Tensor]:
    """Bounds on t* = min ||u||_inf over the grip wrenches f = c + h u that balance ``wrench``.

    t* <= 1 is the grasp part of Eq. 1 (the zonotope test, without the joint torques).
    Lawson's iteration of weighted least-norm solutions (:func:`least_norm_ratio`)
    approaches it from both sides: each solution balances the wrench, so its largest
    |u_i| bounds t* from above; and with weights summing to one, sum_i w_i u_i^2 of the
    weighted solution is at most that of the minimax one, itself at most t*^2, which
    bounds t* from below. The weights are then multiplied by |u_i|, which moves them onto
    the coordinates the minimax solution saturates. One iteration is the plain least-norm
    ratio; a few already rank the pairs that resist a hard cut near the top (the least-norm
    solution spreads the load over all 12 coordinates, the feasible one saturates some).

    Args:
        wrench, left, right, lower, upper: As :func:`least_norm_ratio`.
        iterations: Weighted solves (>= 1).

    Returns:
        upper bound, lower bound. Shape (N,) each.
    """
    W = th.cat([_adjoint(*grasp_frames(left)), _adjoint(*grasp_frames(right))], dim=2)
    c = th.cat([lower + upper, lower + upper]) / 2
    h = th.cat([upper - lower, upper - lower]) / 2
    G = W * h
    r = -(W @ c + wrench)
    w = th.full((len(r), 12), 1.0 / 12, dtype=r.dtype)
    hi = th.full((len(r),), float("inf"), dtype=r.dtype)
    lo = th.zeros(len(r), dtype=r.dtype)
    for _ in range(max(int(iterations), 1)):
        u = _weighted_least_norm(G, r, w.clamp_min(1e-6))  # conditioned: G u = r to ~1e-10
        a = u.abs()
        hi = th.minimum(hi, a.amax(dim=1))
        lo = th.maximum(lo, (w * u * u).sum(dim=1).sqrt())
        w = w * a
        w = w / w.sum(dim=1, keepdim=True).clamp_min(1e-300)
    return hi, lo


def grip_ratio_features(
    force: th.Tensor,
    board: th.Tensor,
    left: th.Tensor,
    right: th.Tensor,
    lower: th.Tensor,
    upper: th.Tensor,
    iterations: int = GRIP_RATIO_ITERATIONS,
    weight: th.Tensor | None = None,
) -> th.Tensor:
    """The head's closed-form Eq. 1 input: log of :func:`grip_ratio_bounds` (upper, lower)
    for the force plus the weight, halved. Shape (N, 2).

    Args:
        force, board, left, right: As :func:`pair_inputs`.
        lower, upper: One gripper's box bounds, gripper frame. Shape (6,) each.
        iterations: Lawson iterations of :func:`grip_ratio_bounds`.
        weight: The board's weight as a wrench in the object frame about its origin
            (:meth:`forceplan.planner.model.board.Board.gravity_wrench` at the task's pose).
            Shape (N, 6) [N, N·m]. None: a level board (object z up) with its centre of
            mass at the origin, of ``board``'s mass (column 3, kg), as at the default pose
            the training labels are computed at.
    """
    p, f, tau = force[:, :3], force[:, 3:6], force[:, 6:9]
    w = th.cat([f, th.linalg.cross(p, f) + tau], dim=1)
    if weight is None:
        zero = th.zeros_like(f)
        weight = th.cat([zero[:, :2], -GRAVITY * board[:, 3:4], zero], dim=1)
    w = w + weight
    hi, lo = grip_ratio_bounds(w, left, right, lower, upper, iterations)
    return th.stack([hi, lo], dim=1).clamp(1e-2, 1e3).log() / 2.0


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
        wrench_box: One gripper's wrench box [lower (6), upper (6)] (N, N·m), gripper frame
            (:class:`forceplan.planner.model.wrench.WrenchBox`); given, the rows also carry
            :func:`grip_ratio_features`. None: :func:`pair_inputs` alone.
    """

    def __init__(
        self,
        slot_features: list[list[float]] | np.ndarray,
        hidden: int = 128,
        wrench_box: list[float] | np.ndarray | None = None,
    ) -> None:
        super().__init__()
        sf = th.as_tensor(np.asarray(slot_features, dtype=np.float32).reshape(-1, 5))
        self.register_buffer("slot_features", sf)
        self.grip_ratio = wrench_box is not None
        if wrench_box is not None:  # no buffers otherwise: older checkpoints load as they were
            box = np.asarray(wrench_box, dtype=float)
            if box.shape != (12,) or not np.all(box[6:] > box[:6]):
                raise ValueError(
                    f"wrench_box must be [lower (6), upper (6)] with lower < upper, got {box}"
                )
            self.register_buffer("box_lower", th.as_tensor(box[:6], dtype=th.float64))
            self.register_buffer("box_upper", th.as_tensor(box[6:], dtype=th.float64))
            # saved with the weights, so a checkpoint keeps the features it was trained on
            self.register_buffer("grip_iterations", th.tensor(GRIP_RATIO_ITERATIONS))
        width = PAIR_FEATURES + (GRIP_RATIO_FEATURES if self.grip_ratio else 0)
        self.net = nn.Sequential(
            nn.Linear(width, hidden),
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
        self,
        force: th.Tensor,
        board: th.Tensor,
        left: th.Tensor,
        right: th.Tensor,
        weight: th.Tensor | None = None,
    ) -> th.Tensor:
        """Logits of rows. force (N, 9), board (N, 4), left / right slot indices (N,) -> (N,).

        ``weight``: the board's weight wrench per row (N, 6), for :func:`grip_ratio_features`
        (None: a level board's)."""
        sl, sr = self.slot_features[left], self.slot_features[right]
        x = pair_inputs(force, board, sl, sr)
        if self.grip_ratio:
            d = th.float64  # the 6 x 6 solves in double: the box spans 0.05 N·m to 100 N
            ln = grip_ratio_features(
                force.to(d),
                board.to(d),
                sl.to(d),
                sr.to(d),
                self.box_lower,
                self.box_upper,
                int(self.grip_iterations),
                None if weight is None else weight.to(d),
            )
            x = th.cat([x, ln.to(x.dtype)], dim=1)
        return self.net(x)[:, 0]

    def grid(
        self,
        force: np.ndarray,
        board: np.ndarray,
        left: np.ndarray,
        right: np.ndarray,
        weight: np.ndarray | None = None,
    ) -> np.ndarray:
        """Logits of every force against every (left slot, right slot) pair, without gradients.

        Args:
            force: Encoded forces. Shape (m, 9).
            board: The encoded board. Shape (4,).
            left, right: Slot index of each pair. Shape (Q,) int each.
            weight: The board's weight wrench at the task's pose, object frame
                (:meth:`forceplan.planner.model.board.Board.gravity_wrench`). Shape (6,)
                [N, N·m]; None: a level board's.

        Returns:
            Shape (m, Q) float64.
        """
        lt = th.as_tensor(np.asarray(left, dtype=np.int64))
        rt = th.as_tensor(np.asarray(right, dtype=np.int64))
        Q = len(lt)
        b = th.as_tensor(np.asarray(board, dtype=np.float32)).reshape(1, 4).expand(Q, 4)
        out = np.zeros((len(force), Q))
        wt = None
        if weight is not None:
            wt = th.as_tensor(np.asarray(weight, dtype=np.float64)).reshape(1, 6).expand(Q, 6)
        with th.no_grad():
            for i, f in enumerate(np.asarray(force, dtype=np.float32)):
                ft = th.as_tensor(f).reshape(1, 9).expand(Q, 9)
                out[i] = self(ft, b, lt, rt, wt).numpy()
        return out
