"""In-the-air bimanual regrasp planning (Alg. 1, layers 2-4 of the paper).

* :mod:`forceplan.planner.regrasp.graph`: layer 2, the grasp graph (PlanRegrasp).
* :mod:`forceplan.planner.regrasp.motion`: layers 3-4, SampleIntersection and Connect.
* :mod:`forceplan.planner.regrasp.outer`: PlanStableSequence with motion, :func:`plan_with_motion`.
* :mod:`forceplan.planner.regrasp.verify`: independent trajectory checks, :func:`verify_trajectories`.
* :mod:`forceplan.planner.regrasp.bench`: the Table II timing benchmark, :func:`bench_timing`.
"""

from __future__ import annotations
