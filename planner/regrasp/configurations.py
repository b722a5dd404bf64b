"""The stable sequence's configurations as the end states of the regrasps: their arm
states and grasps, postures kept across configurations, and the layer-1 sample behind each."""

from __future__ import annotations

import numpy as np

from forceplan.planner.model.robot import ARMS
from forceplan.planner.sequence.problem import Layer1Problem, SelectedConfiguration


def state_of(
    problem: Layer1Problem, c: SelectedConfiguration
) -> tuple[dict[str, np.ndarray], tuple[int, int]]:
    """({arm: joints (7,)} [rad], (left grasp, right grasp)) of configuration c."""
    sl = problem.reach.states["left"][c.left]
    sr = problem.reach.states["right"][c.right]
    return {"left": sl.q.copy(), "right": sr.q.copy()}, (sl.grasp, sr.grasp)


def reuse_postures(
    problem: Layer1Problem, confs: tuple[SelectedConfiguration, ...]
) -> tuple[SelectedConfiguration, ...]:
    """Where a gripper keeps its grasp but layer 1 switched its arm to another IK
    solution, keep the previous posture if the configuration stays collision-free and
    stable against the same forces (exact check); such a switch would need a release.

    Never adds a gripper move; merges configurations that become identical.
    """
    from forceplan.planner.stability.lp import ConfigurationCheck

    out: list[SelectedConfiguration] = [confs[0]]
    st = problem.reach.states
    for b in confs[1:]:
        a = out[-1]
        for arm in ARMS:
            sa, sb = getattr(a, arm), getattr(b, arm)
            if sa == sb or st[arm][sa].grasp != st[arm][sb].grasp:
                continue
            cand = (sa, b.right) if arm == "left" else (b.left, sa)
            if not problem.reach.compatible[cand] or not problem.reach.pair_free(*cand):
                continue
            chk = ConfigurationCheck(problem.grips(*cand), problem.box)
            if chk.check(problem.wrenches[list(b.forces)]).all():
                b = SelectedConfiguration(cand[0], cand[1], b.forces)
        if (b.left, b.right) == (a.left, a.right):
            out[-1] = SelectedConfiguration(a.left, a.right, a.forces + b.forces)
        else:
            out.append(b)
    return tuple(out)


def replaced_sample(
    nodes: np.ndarray, pairs: np.ndarray, forces: tuple[int, ...]
) -> tuple[int, int]:
    """The layer-1 sample the search chose for the first of ``forces``."""
    p = pairs[nodes[forces[0]]]
    return int(p[0]), int(p[1])
