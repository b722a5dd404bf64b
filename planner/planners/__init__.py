"""The layer-1 planners: min-regrasp, greedy and the random baseline (Sec. III-A, IV-A)."""

from __future__ import annotations

from forceplan.planner.planners.greedy import GreedyOptions, plan_greedy
from forceplan.planner.planners.min_regrasp import MinRegraspOptions, plan_min_regrasp
from forceplan.planner.planners.random_baseline import RandomOptions, plan_random

PLANNERS = ("min-regrasp", "greedy", "random")

__all__ = [
    "PLANNERS",
    "GreedyOptions",
    "MinRegraspOptions",
    "RandomOptions",
    "plan_greedy",
    "plan_min_regrasp",
    "plan_random",
    "plan_stable_sequence",
]


def plan_stable_sequence(task, planner: str, seed: int, samples: int | None = None, proposer=None):
    """Run one layer-1 planner by name. Returns (StableSequence, Layer1Problem)."""
    import numpy as np

    from forceplan.planner.layer1 import Layer1Problem

    problem = Layer1Problem(task)
    rng = np.random.default_rng(seed)
    n = samples or problem.defaults.samples
    if planner == "min-regrasp":
        return plan_min_regrasp(
            problem, rng, MinRegraspOptions(samples=n), proposer=proposer
        ), problem
    if planner == "greedy":
        return plan_greedy(problem, rng, GreedyOptions(samples=n)), problem
    if planner == "random":
        return plan_random(problem, rng, RandomOptions()), problem
    raise ValueError(f"unknown planner {planner!r}; one of {PLANNERS}")
