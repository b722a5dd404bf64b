"""Where can a Baxter gripper point up or down? Reach for heavy-board release poses.

Usage: python benchmarks/gripper_reach.py [RESTARTS]

A single grip holds a 1.0 kg board only with the board vertical and its centre
of mass on the vertical through the grip point (README, Table II). The board's two grips
at x lie on opposite sides of the centre of mass (they must, to hold it level), so in such
a pose one gripper holds the top edge, pointing down (within the grasps' ±45° approach
yaw), and the other the bottom edge, pointing up, 0.40-0.72 m lower.

For each approach direction (gripper z) within a vertical board plane (facing the robot or
sideways, the gripper y along the board normal) this prints the heights z [m] in ``base``
at which the left gripper reaches a pose at forward distance x and y = 0.15 m (IK with
random restarts, joint limits; collisions and the other arm not checked), and then, per
x, the largest vertical distance between a reachable downward grip and a reachable upward
grip below it (a necessary condition only, measured on one arm at one y).
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from forceplan.planner.model.ik import ArmKinematics, IKOptions  # noqa: E402
from forceplan.planner.model.robot import load_baxter  # noqa: E402

XS = (0.35, 0.45, 0.60, 0.75)
ZS = np.round(np.arange(-0.3, 0.81, 0.1), 2)
#: Approach elevation [deg]: -90 points straight down, +90 straight up.
ELEVATIONS = (-90, -45, 0, 45, 90)


def _rotations(elev_deg: float) -> list[np.ndarray]:
    """Gripper orientations with approach at this elevation inside a vertical board plane:
    the plane facing the robot (normal along x) or sideways (normal along y), the approach
    tilted either way within it."""
    e = np.radians(elev_deg)
    out = []
    for normal in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        horiz = np.cross(np.array([0.0, 0.0, 1.0]), normal)  # in-plane horizontal
        for side in (1.0, -1.0):
            z = np.cos(e) * side * horiz + np.sin(e) * np.array([0.0, 0.0, 1.0])
            y = normal
            out.append(np.column_stack([np.cross(y, z), y, z]))
    return out


def main() -> None:
    restarts = int(sys.argv[1]) if len(sys.argv) > 1 else 16
    kin = ArmKinematics(load_baxter(), "left")
    rng = np.random.default_rng(0)
    opts = IKOptions(restarts=restarts, max_solutions=1)
    reach: dict[tuple[int, float], list[float]] = {}
    print(f"left gripper at y = 0.15 m: heights z [m] reached ({restarts} IK restarts per pose)\n")
    print("| approach elevation | " + " | ".join(f"x = {x:.2f} m" for x in XS) + " |")
    print("|---|" + "---|" * len(XS))
    for el in ELEVATIONS:
        Rs = _rotations(el)
        cells = []
        for x in XS:
            T = np.array([pin.SE3(R, np.array([x, 0.15, z])).homogeneous for z in ZS for R in Rs])
            sol = kin.solve(T, rng, opts)
            ok = [any(sol[i * len(Rs) + j] for j in range(len(Rs))) for i in range(len(ZS))]
            zs = [float(z) for z, o in zip(ZS, ok, strict=True) if o]
            reach[(el, x)] = zs
            cells.append(f"{min(zs):+.1f} … {max(zs):+.1f}" if zs else "none")
        print(f"| {el:+d}° | " + " | ".join(cells) + " |")
    print("\nlargest vertical distance [m] from a downward grip above to an upward grip below")
    print("(0: none; the heavy board needs 0.40 m or more)\n")
    print("| top grip | bottom grip | " + " | ".join(f"x = {x:.2f} m" for x in XS) + " |")
    print("|---|---|" + "---|" * len(XS))
    for top in (-90, -45):
        for bottom in (45, 90):
            cells = []
            for x in XS:
                zt, zb = reach[(top, x)], reach[(bottom, x)]
                d = max([a - b for a in zt for b in zb if a > b], default=0.0)
                cells.append(f"{d:.1f}")
            print(f"| {top:+d}° | {bottom:+d}° | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
