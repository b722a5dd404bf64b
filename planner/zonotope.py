"""Grasp-only factorisation of Eq. 1 for a bimanual grasp pair.

The wrenches two boxes can balance, ignoring joint torques, form the zonotope
W(box) (a linear image of a 12-D box). Its facets are spanned by 5 of the 12
generators; the unit normal of each rank-5 subset gives one facet pair, so the
792 subsets give the exact H-representation. A wrench outside it is unstable
whatever the arms can do: an exact, cheap rejection.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from planner.wrench import WrenchBox, grasp_matrix

_SUBSETS5 = np.array(list(itertools.combinations(range(12), 5)), dtype=int)  # (792, 5)
_NF = len(_SUBSETS5)


@dataclass(frozen=True)
class PairGeometry:
    """What Eq. 1 needs of a bimanual grasp pair, independent of the arms' postures.

    Attributes:
        W: Grasp matrix. Shape (6, 12).
        f0: Least-norm candidate offset. Shape (12,).
        K: Least-norm candidate map, f = f0 + K w. Shape (12, 6).
        normals: Unit facet normals of W(box), one per 5-subset of generators. Shape (792, 6).
        center: normals @ W c (box centre c). Shape (792,).
        halfwidth: Zonotope half-width along each normal. Shape (792,).
        line_dir: Unit moment-about-the-grasp-line functional. Shape (6,).
        line_limit: Its bound. Scalar.
    """

    W: np.ndarray
    f0: np.ndarray
    K: np.ndarray
    normals: np.ndarray
    center: np.ndarray
    halfwidth: np.ndarray
    line_dir: np.ndarray
    line_limit: float


def pair_geometry(gl: pin.SE3, gr: pin.SE3, box: WrenchBox) -> PairGeometry:
    """Factorise Eq. 1's grasp-only part for grasps (left, right), object_T_gripper."""
    W = grasp_matrix([gl, gr])
    lo = np.tile(box.lower, 2)
    hi = np.tile(box.upper, 2)
    c = (lo + hi) / 2
    half = (hi - lo) / 2
    d2 = half**2
    P = (d2[:, None] * W.T) @ np.linalg.inv(W @ (d2[:, None] * W.T))
    f0 = c - P @ (W @ c)
    K = -P
    G = W * half[None, :]
    sub = G[:, _SUBSETS5].transpose(1, 0, 2)  # (792, 6, 5)
    Q, _ = np.linalg.qr(sub, mode="complete")
    # The last column of the complete Q is a unit vector orthogonal to the 5
    # generators. For a rank-5 subset it is a facet normal; for a rank-deficient
    # one it is some other direction, whose support bound is just as valid
    # (every direction gives a valid inequality), so no rank test is needed.
    normals = Q[:, :, 5]
    center = normals @ (W @ c)
    halfwidth = np.abs(normals @ G).sum(axis=1)
    # moment of w about the line through both grasp points: only gripper moments act on it
    u = gr.translation - gl.translation
    u = u / np.linalg.norm(u)
    p = gl.translation
    line = np.concatenate([np.cross(p, u), u])  # u·(M - p×F) = line·[F; M]
    lim = 0.0
    for T in (gl, gr):
        lim += float(np.abs(T.rotation.T @ u) @ np.asarray(box.limits[3:]))
    return PairGeometry(W, f0, K, normals, center, halfwidth, line, lim)


