"""The random baseline (Sec. IV-A): random configurations until one is stable, kept
while it stays stable."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.sequence.problem import (
    Layer1Problem,
    SelectedConfiguration,
    StableSequence,
    count_moves,
    timed,
)
from forceplan.planner.stability.lp import ConfigurationCheck


@dataclass(frozen=True)
class RandomOptions:
    """Options of :func:`plan_random`.

    Attributes:
        max_samples_per_force: Give up on a force after this many samples.
    """

    max_samples_per_force: int = 3000


def plan_random(
    problem: Layer1Problem, rng: np.random.Generator, options: RandomOptions = RandomOptions()
) -> StableSequence:
    """The paper's random planner.

    A sample is a uniformly random compatible, collision-free pair of arm states
    at x (a configuration that holds the object at x: unreachable or colliding
    grasps are not configurations and are not counted). ``samples_per_force`` is the mean
    number of samples over the forces that needed sampling (the paper: 35.8).
    """
    clock = timed()
    comp = problem.reach.compatible
    nl, nr = comp.shape
    cur: tuple[int, int] | None = None
    cur_check: ConfigurationCheck | None = None
    seq: list[SelectedConfiguration] = []
    forces: list[int] = []
    sampled_forces = 0
    total_samples = 0
    checks = 0
    for i, w in enumerate(problem.wrenches):
        if cur_check is not None:
            checks += 1
            if cur_check.check(w[None])[0]:
                forces.append(i)
                continue
            seq.append(SelectedConfiguration(cur[0], cur[1], tuple(forces)))  # type: ignore[index]
            forces = []
        sampled_forces += 1
        for _ in range(options.max_samples_per_force):
            left, right = int(rng.integers(nl)), int(rng.integers(nr))
            if not comp[left, right] or not problem.reach.pair_free(left, right):
                continue
            total_samples += 1
            chk = ConfigurationCheck(problem.grips(left, right), problem.box, lp_only=True)
            checks += 1
            if chk.check(w[None])[0]:
                cur, cur_check = (left, right), chk
                forces.append(i)
                break
        else:
            raise InfeasibleTaskError(
                f"random planner: no stable configuration for force {i} in "
                f"{options.max_samples_per_force} samples",
                force_index=i,
            )
    seq.append(SelectedConfiguration(cur[0], cur[1], tuple(forces)))  # type: ignore[index]
    return StableSequence(
        tuple(seq),
        count_moves(seq),
        checks,
        total_samples,
        total_samples / max(sampled_forces, 1),
        {"stable_sequence": clock() + problem.setup_s},
    )
