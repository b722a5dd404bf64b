"""Task generators for the paper's categories (Sec. IV, Fig. 3).

Drilling forces are 10-15 N normal into the board (−z of the object frame,
applied on the top face); cutting forces 30-60 N tangential to the cut, in the
board plane. Numbers the paper leaves open live in configs/defaults.yaml.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from forceplan.planner.config import Defaults, load_defaults
from forceplan.planner.model.board import Board
from forceplan.planner.task import Force, Task

CATEGORIES = (
    "random-drilling",
    "tick-drilling",
    "drilling-cutting",
    "circle-cutting",
    "disc-drilling",
)


def _drill(board: Board, xy: np.ndarray, rng: np.random.Generator, o) -> Force:
    mag = rng.uniform(*o.drill_force)
    return Force(
        "drill", (float(xy[0]), float(xy[1]), board.thickness / 2), (0.0, 0.0, -float(mag))
    )


def _uniform_point(board: Board, rng: np.random.Generator, margin: float) -> np.ndarray:
    while True:
        if board.shape == "box":
            p = rng.uniform(-1, 1, 2) * (np.array(board.size[:2]) / 2 - margin)
        else:
            p = rng.uniform(-1, 1, 2) * (board.size[0] - margin)
        if board.inset(p, margin - 1e-9):
            return p


def generate_task(
    category: str,
    rng: np.random.Generator,
    defaults: Defaults | None = None,
    mass: str | float | None = None,
    name: str = "task",
) -> Task:
    """One random task of a category.

    Args:
        category: One of :data:`CATEGORIES`.
        rng: The only source of randomness.
        defaults: Parsed configs (board, pose, parameters).
        mass: ``light``, ``heavy`` or kg; default from configs.
        name: Task label.
    """
    d = defaults or load_defaults()
    o = d.tasks
    shape = "disc" if category == "disc-drilling" else "box"
    board = d.board(shape, mass)
    m = o.edge_margin
    forces: list[Force] = []
    if category == "random-drilling":
        forces = [
            _drill(board, _uniform_point(board, rng, m), rng, o) for _ in range(o.random_drills)
        ]
    elif category == "tick-drilling":
        # two segments meeting at a common point (a tick mark), drilled end to end
        c = _uniform_point(board, rng, m)
        a = _uniform_point(board, rng, m)
        b = _uniform_point(board, rng, m)
        n1 = o.tick_drills // 2
        n2 = o.tick_drills - n1
        pts = [a + (c - a) * t for t in np.linspace(0, 1, n1, endpoint=False)]
        pts += [c + (b - c) * t for t in np.linspace(0, 1, n2)]
        forces = [_drill(board, p, rng, o) for p in pts]
    elif category == "drilling-cutting":
        forces = [_drill(board, _uniform_point(board, rng, m), rng, o) for _ in range(o.dc_drills)]
        while True:
            a = _uniform_point(board, rng, m)
            ang = rng.uniform(0, 2 * np.pi)
            length = rng.uniform(*o.cut_length)
            b = a + length * np.array([np.cos(ang), np.sin(ang)])
            if board.inset(b, m):
                break
        u = (b - a) / np.linalg.norm(b - a)
        mag = rng.uniform(*o.cut_force)
        for t in np.linspace(0, 1, o.cut_samples):
            p = a + (b - a) * t
            forces.append(
                Force(
                    "cut",
                    (float(p[0]), float(p[1]), board.thickness / 2),
                    (float(mag * u[0]), float(mag * u[1]), 0.0),
                )
            )
    elif category == "circle-cutting":
        r = rng.uniform(*o.circle_radius)
        lim = np.array(board.size[:2]) / 2 - m - r
        c = rng.uniform(-1, 1, 2) * np.maximum(lim, 0)
        mag = rng.uniform(*o.cut_force)
        for k in range(o.circle_forces):
            a = 2 * np.pi * k / o.circle_forces
            p = c + r * np.array([np.cos(a), np.sin(a)])
            t = np.array([-np.sin(a), np.cos(a)])
            forces.append(
                Force(
                    "cut",
                    (float(p[0]), float(p[1]), board.thickness / 2),
                    (float(mag * t[0]), float(mag * t[1]), 0.0),
                )
            )
    elif category == "disc-drilling":
        r = rng.uniform(*o.disc_radius)
        for k in range(o.disc_drills):
            a = 2 * np.pi * k / o.disc_drills
            forces.append(_drill(board, r * np.array([np.cos(a), np.sin(a)]), rng, o))
    else:
        raise ValueError(f"unknown category {category!r}; one of {', '.join(CATEGORIES)}")
    return Task(board, tuple(d.pose), tuple(forces), None, name, category)


def iter_tasks(
    category: str, count: int, seed: int, mass: str | float | None = None
) -> Iterator[Task]:
    """``count`` tasks of a category from ``numpy.random.default_rng(seed)``, one at a time
    (the same tasks as :func:`generate_tasks`)."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        yield generate_task(category, rng, mass=mass, name=f"{category}-{seed}-{i:03d}")


def generate_tasks(
    category: str, count: int, seed: int, mass: str | float | None = None
) -> list[Task]:
    """``count`` tasks of a category from ``numpy.random.default_rng(seed)``."""
    return list(iter_tasks(category, count, seed, mass))
