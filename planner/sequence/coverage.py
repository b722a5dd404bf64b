"""Coverage of the board at an object pose: where can task forces be resisted?

For a grid of points on the board, a drill (the maximum drilling force, normal
into the board) and cuts (the maximum cutting force in 8 in-plane directions)
are checked against many sampled reachable configurations; a point is covered
for a force when at least one configuration resists it (weight included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.task import Force, Task


@dataclass(frozen=True)
class Coverage:
    """Result of :func:`measure_coverage`.

    Attributes:
        points: Grid points (object frame). Shape (n, 2) [m].
        drill: Drill covered at each point. Shape (n,).
        cut: Fraction of the 8 cut directions covered at each point. Shape (n,).
        configurations: Configurations sampled.
    """

    points: np.ndarray
    drill: np.ndarray
    cut: np.ndarray
    configurations: int

    @property
    def drill_fraction(self) -> float:
        return float(self.drill.mean())

    @property
    def cut_fraction(self) -> float:
        return float(self.cut.mean())


def measure_coverage(
    task: Task,
    rng: np.random.Generator,
    samples: int = 3000,
    step: float = 0.05,
    margin: float = 0.05,
    drill: float = 15.0,
    cut: float = 60.0,
) -> Coverage:
    """Coverage at ``task.pose`` for ``task.board`` (the task's forces are ignored)."""
    b = task.board
    if b.shape == "box":
        xs = np.arange(-b.size[0] / 2 + margin, b.size[0] / 2 - margin + 1e-9, step)
        ys = np.arange(-b.size[1] / 2 + margin, b.size[1] / 2 - margin + 1e-9, step)
    else:
        xs = ys = np.arange(-b.size[0] + margin, b.size[0] - margin + 1e-9, step)
    pts = np.array([(x, y) for x in xs for y in ys if b.inset(np.array([x, y]), margin - 1e-9)])
    z = b.thickness / 2
    forces = [Force("drill", (x, y, z), (0.0, 0.0, -drill)) for x, y in pts]
    dirs = [(np.cos(a), np.sin(a)) for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)]
    for x, y in pts:
        forces += [Force("cut", (x, y, z), (cut * c, cut * s, 0.0)) for c, s in dirs]
    t = Task(b, task.pose, tuple(forces))
    prob = Layer1Problem(t)
    pairs = prob.sample_pairs(samples, rng)
    S, _ = prob.stability(pairs)
    cov = S.any(axis=0)
    n = len(pts)
    return Coverage(pts, cov[:n], cov[n:].reshape(n, 8).mean(axis=1), len(pairs))
