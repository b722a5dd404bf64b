"""OMPL glue: RRTConnect with path simplification in a box of R^d, and the one seeding of
OMPL's global generator.

Used by the free arm's and the holding arm's joint-space paths
(:meth:`~forceplan.planner.regrasp.motion.free_arm.FreeArmMotion._rrt`) and by the optional
object-pose RRT of the closed chain (``RegraspOptions.closed_chain_rrt``,
:mod:`forceplan.planner.regrasp.motion.closed_chain`).
"""

from __future__ import annotations

import time

import numpy as np

_OMPL_SEEDED = False


def seed_ompl(rng: np.random.Generator) -> None:
    """Seed OMPL's global generator from ``rng``, once per process (OMPL refuses, with an
    error on stderr, to be re-seeded after it has drawn numbers). Every call draws one
    number from ``rng``, the first one only seeds OMPL."""
    global _OMPL_SEEDED
    seed = int(rng.integers(1, 2**31 - 1))
    if _OMPL_SEEDED:
        return
    from ompl import util as ou

    try:
        ou.RNG.setSeed(seed)
    except Exception:  # noqa: BLE001 - OMPL allows one global seed per process
        pass
    _OMPL_SEEDED = True


def rrt_connect(
    lo: np.ndarray,
    hi: np.ndarray,
    start: np.ndarray,
    goal: np.ndarray,
    valid,
    time_limit: float,
    resolution: float,
    max_checks: int = 3000,
) -> list[np.ndarray] | None:
    """OMPL RRTConnect + simplification in a box of R^d; None when no exact solution.

    Both the solve and the simplification stop after a number of validity checks
    (``max_checks`` and half of it), so that with OMPL's seeded generator the result
    does not depend on the machine's speed; ``time_limit`` [s] only caps them when the
    caller's budget is nearly spent.
    """
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    d = len(start)
    space = ob.RealVectorStateSpace(d)
    b = ob.RealVectorBounds(d)
    for i in range(d):
        b.setLow(i, float(lo[i]))
        b.setHigh(i, float(hi[i]))
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    count = [0]

    def check(s) -> bool:
        count[0] += 1
        return bool(valid(np.array([s[i] for i in range(d)])))

    ss.setStateValidityChecker(check)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(max(1e-4, resolution / space.getMaximumExtent()))
    a, g = space.allocState(), space.allocState()
    for i in range(d):
        a[i] = float(start[i])
        g[i] = float(goal[i])
    ss.setStartAndGoalStates(a, g)
    ss.setPlanner(og.RRTConnect(si))
    t_end = time.perf_counter() + float(time_limit)

    def stop_after(n: int):
        limit = count[0] + n
        return ob.PlannerTerminationCondition(
            lambda: count[0] >= limit or time.perf_counter() >= t_end
        )

    ss.solve(stop_after(max_checks))
    if not ss.haveExactSolutionPath():
        return None
    p = ss.getSolutionPath()
    ss.getPathSimplifier().simplify(p, stop_after(max_checks // 2))
    return [np.array([p.getState(k)[i] for i in range(d)]) for k in range(p.getStateCount())]
