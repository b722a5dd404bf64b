"""Small SE(3) helpers on numpy arrays; poses as [x y z qx qy qz qw]."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def pose_to_se3(pose: np.ndarray | list[float]) -> pin.SE3:
    """[x y z qx qy qz qw] to pinocchio SE3 (quaternion normalised)."""
    p = np.asarray(pose, dtype=float)
    q = pin.Quaternion(p[6], p[3], p[4], p[5])  # (w, x, y, z)
    q.normalize()
    return pin.SE3(q.matrix(), p[:3].copy())


def se3_to_pose(T: pin.SE3) -> list[float]:
    """pinocchio SE3 to [x y z qx qy qz qw] (qw >= 0)."""
    q = pin.Quaternion(T.rotation)
    v = np.array([q.x, q.y, q.z, q.w])
    if v[3] < 0:
        v = -v
    return [float(x) for x in (*T.translation, *v)]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b over the last axis (size 3), broadcasting like ``np.cross``.

    ``np.cross`` spends tens of microseconds on axis handling per call; the planner's
    inner loops call this hundreds of thousands of times on small arrays.
    """
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix of v (3,). Shape (3, 3)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def wrench_adjoint(T: pin.SE3) -> np.ndarray:
    """Maps a wrench [F; M] in frame B to frame A about A's origin, T = A_T_B. Shape (6, 6)."""
    R = T.rotation
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = skew(T.translation) @ R
    return A
