"""Layer 1, PlanStableSequence (Sec. III-A): a stable configuration for every force.

* :mod:`~forceplan.planner.sequence.problem`: the task's candidate grasp pairs and their stability.
* :mod:`~forceplan.planner.sequence.search`: the layered search over forces (the O(N) programme).
* :mod:`~forceplan.planner.sequence.min_regrasp`, :mod:`~forceplan.planner.sequence.greedy`,
  :mod:`~forceplan.planner.sequence.random_baseline`: the three planners of Sec. IV-A.
* :mod:`~forceplan.planner.sequence.coverage`: which forces a grasp set can resist.
"""

from __future__ import annotations

from forceplan.planner.sequence.greedy import GreedyOptions, plan_greedy
from forceplan.planner.sequence.min_regrasp import MinRegraspOptions, plan_min_regrasp
from forceplan.planner.sequence.random_baseline import RandomOptions, plan_random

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
    """Run one layer-1 planner by name. Returns (StableSequence, Layer1Problem).

    ``samples`` None: min-regrasp and greedy take the whole candidate set where it has at
    most ``layer1.max_exhaustive`` pairs (configs/defaults.yaml), else sample
    ``layer1.samples``; a number: they sample that many."""
    import numpy as np

    from forceplan.planner.sequence.problem import Layer1Problem

    problem = Layer1Problem(task)
    rng = np.random.default_rng(seed)
    if planner == "min-regrasp":
        n = samples if samples or proposer is None else problem.defaults.samples
        return plan_min_regrasp(
            problem, rng, MinRegraspOptions(samples=n or None), proposer=proposer
        ), problem
    if planner == "greedy":
        return plan_greedy(problem, rng, GreedyOptions(samples=samples or None)), problem
    if planner == "random":
        return plan_random(problem, rng, RandomOptions()), problem
    raise ValueError(f"unknown planner {planner!r}; one of {PLANNERS}")
