"""Coverage of the board at an object pose: where can task forces be resisted?

For a grid of points on the board, a drill (the maximum drilling force, normal
into the board) and cuts (the maximum cutting force in 8 in-plane directions)
are checked against the candidate configurations layer 1 searches (every
reachable, collision-free grasp pair at the pose, or samples of them where the
set is larger than ``layer1.max_exhaustive``); a point is covered for a force
when at least one configuration resists it (weight included).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.stability.table import StabilityTable
from forceplan.planner.task import Force, Task


@dataclass(frozen=True)
class Coverage:
    """Result of :func:`measure_coverage`.

    Attributes:
        points: Grid points (object frame). Shape (n, 2) [m].
        drill: Drill covered at each point. Shape (n,).
        cut: Fraction of the 8 cut directions covered at each point. Shape (n,).
        configurations: Configurations checked.
        exhaustive: Whether they are the whole candidate set at the pose.
    """

    points: np.ndarray
    drill: np.ndarray
    cut: np.ndarray
    configurations: int
    exhaustive: bool = False

    @property
    def drill_fraction(self) -> float:
        return float(self.drill.mean())

    @property
    def cut_fraction(self) -> float:
        return float(self.cut.mean())


def measure_coverage(
    task: Task,
    rng: np.random.Generator,
    samples: int | None = None,
    step: float = 0.05,
    margin: float = 0.05,
    drill: float = 15.0,
    cut: float = 60.0,
) -> Coverage:
    """Coverage at ``task.pose`` for ``task.board`` (the task's forces are ignored).

    Args:
        samples: Configurations sampled; None: the whole candidate set where it has at most
            ``layer1.max_exhaustive`` pairs (:meth:`Layer1Problem.candidate_pairs`).
        step: Grid spacing of the points [m].
        margin: Smallest distance of a point from the board's edge [m].
        drill: Drilling force [N], normal into the board.
        cut: Cutting force [N], in the board plane.
    """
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
    pairs, exhaustive = prob.candidate_pairs(rng, samples=samples)
    cov = any_stable(prob.table(pairs), prob.wrenches)
    n = len(pts)
    return Coverage(pts, cov[:n], cov[n:].reshape(n, 8).mean(axis=1), len(pairs), exhaustive)


def any_stable(table: StabilityTable, wrenches: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Whether some configuration of ``table`` resists each wrench (m, 6): the cheap exact
    stages for every pair, then, for a wrench they leave open, exact verdicts of its
    undecided configurations a chunk at a time until one resists it. Shape (m,) bool."""
    stable, undecided = table.decide_cheap(wrenches)
    cov = stable.any(axis=0)
    for j in np.flatnonzero(~cov & undecided.any(axis=0)):
        cs = np.flatnonzero(undecided[:, j])
        for s0 in range(0, cs.size, chunk):
            c = cs[s0 : s0 + chunk]
            if table.resolve(c, np.full(c.size, j), wrenches).any():
                cov[j] = True
                break
    return cov
