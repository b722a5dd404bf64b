"""Small helpers of the motion primitives."""

from __future__ import annotations

import numpy as np


def densify(path: list[np.ndarray], step: float) -> list[np.ndarray]:
    """Linear interpolation so consecutive points differ by at most ``step`` (max-norm)."""
    out = [path[0]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        out.extend(a + (b - a) * (k / n) for k in range(1, n + 1))
    return out
