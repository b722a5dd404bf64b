"""Where the board may be held: a region of object poses in ``base`` (position box, yaw and
tilt ranges), and a deterministic grid of candidate poses inside it.

An orientation of the region is R = Rz(yaw) · Ry(tilt): the board horizontal at yaw = tilt
= 0 (the default pose's orientation), turned by ``yaw`` about the vertical and tilted by
``tilt`` about base y (its far edge lowered for tilt > 0); no roll about base x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Slack of :meth:`PoseRegion.contains` on positions [m] and angles [rad] (the numbers of a
#: plan file round-trip through JSON).
REGION_TOL = 1e-6


@dataclass(frozen=True)
class PoseRegion:
    """A box of positions and ranges of yaw and tilt.

    Attributes:
        position_min: Lower corner of the position box in ``base``. Shape (3,) [m].
        position_max: Upper corner. Shape (3,) [m].
        yaw_deg: (min, max) rotation about base z [deg].
        tilt_deg: (min, max) rotation about base y [deg].
    """

    position_min: tuple[float, float, float]
    position_max: tuple[float, float, float]
    yaw_deg: tuple[float, float]
    tilt_deg: tuple[float, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "position_min": list(self.position_min),
            "position_max": list(self.position_max),
            "yaw_deg": list(self.yaw_deg),
            "tilt_deg": list(self.tilt_deg),
        }

    def violation(self, pose: tuple[float, ...] | np.ndarray) -> str | None:
        """Why ``pose`` [x y z qx qy qz qw] is outside the region, or None when inside."""
        p = np.asarray(pose, dtype=float)
        for i, axis in enumerate("xyz"):
            lo, hi = self.position_min[i], self.position_max[i]
            if not lo - REGION_TOL <= p[i] <= hi + REGION_TOL:
                return f"position {axis} = {p[i]:.6g} m is outside [{lo:g}, {hi:g}] m"
        yaw, tilt, roll = yaw_tilt_roll(p[3:])
        if abs(roll) > REGION_TOL:
            return f"the board is rolled by {math.degrees(roll):.3g} deg about base x"
        for name, v, (lo, hi) in (("yaw", yaw, self.yaw_deg), ("tilt", tilt, self.tilt_deg)):
            if not math.radians(lo) - REGION_TOL <= v <= math.radians(hi) + REGION_TOL:
                return f"{name} {math.degrees(v):.4g} deg is outside [{lo:g}, {hi:g}] deg"
        return None

    def grid(self, counts: tuple[int, int, int, int, int]) -> list[tuple[float, ...]]:
        """Candidate poses: ``counts`` = points along (x, y, z, yaw, tilt), evenly spaced over
        each range (one point: its middle), ordered by distance from the region's centre
        (the centre first).

        Returns:
            Poses [x y z qx qy qz qw].
        """

        def axis(lo: float, hi: float, n: int) -> np.ndarray:
            return np.array([(lo + hi) / 2]) if n <= 1 else np.linspace(lo, hi, n)

        lo, hi = np.array(self.position_min), np.array(self.position_max)
        xs = [axis(lo[i], hi[i], counts[i]) for i in range(3)]
        yaws = axis(*self.yaw_deg, counts[3])
        tilts = axis(*self.tilt_deg, counts[4])
        mid = np.concatenate([(lo + hi) / 2, [np.mean(self.yaw_deg), np.mean(self.tilt_deg)]])
        span = np.maximum(
            np.concatenate([hi - lo, [np.ptp(self.yaw_deg), np.ptp(self.tilt_deg)]]), 1e-9
        )
        pts = [
            np.array([x, y, z, a, t])
            for x in xs[0]
            for y in xs[1]
            for z in xs[2]
            for a in yaws
            for t in tilts
        ]
        pts.sort(key=lambda v: (float(np.sum(((v - mid) / span) ** 2)), tuple(v)))
        return [pose_from(v[:3], v[3], v[4]) for v in pts]


def pose_from(position: np.ndarray, yaw_deg: float, tilt_deg: float) -> tuple[float, ...]:
    """The pose [x y z qx qy qz qw] at ``position`` [m] with R = Rz(yaw) · Ry(tilt) [deg]."""
    a, t = math.radians(yaw_deg) / 2, math.radians(tilt_deg) / 2
    qz = np.array([0.0, 0.0, math.sin(a), math.cos(a)])
    qy = np.array([0.0, math.sin(t), 0.0, math.cos(t)])
    q = _qmul(qz, qy)
    q = q / np.linalg.norm(q)
    return tuple(float(v) for v in np.concatenate([np.asarray(position, dtype=float), q]))


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions [x y z w]."""
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    return np.array(
        [
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        ]
    )


def yaw_tilt_roll(q: np.ndarray) -> tuple[float, float, float]:
    """(yaw, tilt, roll) [rad] of the unit quaternion [x y z w] as R = Rz(yaw) Ry(tilt) Rx(roll)."""
    x, y, z, w = (float(v) for v in np.asarray(q, dtype=float) / np.linalg.norm(q))
    R20 = 2 * (x * z - w * y)
    R21 = 2 * (y * z + w * x)
    R22 = 1 - 2 * (x * x + y * y)
    R10 = 2 * (x * y + w * z)
    R00 = 1 - 2 * (y * y + z * z)
    tilt = math.asin(max(-1.0, min(1.0, -R20)))
    return math.atan2(R10, R00), tilt, math.atan2(R21, R22)


def pose_label(pose: tuple[float, ...] | np.ndarray) -> str:
    """A short description of the pose [x y z qx qy qz qw]: position [m], yaw and tilt
    [deg] (:func:`yaw_tilt_roll`; the roll is shown only where it is not zero)."""
    p = np.asarray(pose, dtype=float)
    yaw, tilt, roll = (round(math.degrees(a)) + 0 for a in yaw_tilt_roll(p[3:7]))
    out = f"({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m, yaw {yaw:+d}°, tilt {tilt:+d}°"
    return out + (f", roll {roll:+d}°" if roll else "")


REGION_KEYS = ("position_min", "position_max", "yaw_deg", "tilt_deg")


def region_from_dict(
    d: Any, field: str, base: PoseRegion | None, fail: Any, workspace: float = math.inf
) -> PoseRegion:
    """Validate a ``pose_region`` mapping; keys it leaves out come from ``base``.

    Args:
        d: The mapping (a task file's ``pose_region`` or configs/defaults.yaml's).
        field: Its field name in messages.
        base: Defaults of missing keys (None: every key required).
        fail: ``fail(field, reason)`` returns the exception to raise.
        workspace: Largest plausible |x|, |y|, |z| [m].
    """
    if not isinstance(d, dict):
        raise fail(field, f"expected a mapping with keys {', '.join(REGION_KEYS)}")
    bad = [k for k in d if k not in REGION_KEYS]
    if bad:
        raise fail(f"{field}.{str(bad[0])[:40]}", "unknown key")
    vals: dict[str, tuple[float, ...]] = {}
    for k, n in zip(REGION_KEYS, (3, 3, 2, 2), strict=True):
        f = f"{field}.{k}"
        if k not in d:
            if base is None:
                raise fail(f, "missing")
            vals[k] = tuple(getattr(base, k))
            continue
        v = d[k]
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise fail(f, f"expected a list of {n} numbers")
        out = []
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise fail(f"{f}[{i}]", "expected a finite number")
            out.append(float(x))
        vals[k] = tuple(out)
    for i, axis in enumerate("xyz"):
        lo, hi = vals["position_min"][i], vals["position_max"][i]
        if lo > hi:
            raise fail(f"{field}.position_min[{i}]", f"{axis} min {lo:g} m above max {hi:g} m")
        if max(abs(lo), abs(hi)) > workspace:
            raise fail(
                f"{field}.position_max[{i}]",
                f"{axis} outside the plausible workspace (|{axis}| <= {workspace:g} m)",
            )
    for k, lim in (("yaw_deg", 180.0), ("tilt_deg", 90.0)):
        lo, hi = vals[k]
        if lo > hi:
            raise fail(f"{field}.{k}", f"min {lo:g} deg above max {hi:g} deg")
        if lo < -lim or hi > lim:
            raise fail(f"{field}.{k}", f"outside [-{lim:g}, {lim:g}] deg")
    return PoseRegion(
        vals["position_min"],  # type: ignore[arg-type]
        vals["position_max"],  # type: ignore[arg-type]
        vals["yaw_deg"],  # type: ignore[arg-type]
        vals["tilt_deg"],  # type: ignore[arg-type]
    )
