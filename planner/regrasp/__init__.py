"""In-the-air bimanual regrasp planning: Alg. 1 of the paper with motion (layers 2-4 and
the outer loop), module by module.

Line numbers are those of Alg. 1's four procedures.

PlanStableSequence (the outer loop), :mod:`forceplan.planner.regrasp.outer`
(:class:`~forceplan.planner.regrasp.outer.MotionSequencePlanner`, :func:`plan_with_motion`):

* line 1, sample configurations and build the layered graph: layer 1
  (:mod:`forceplan.planner.sequence`), with the regrasp-aware costs of
  :mod:`forceplan.planner.regrasp.pose_tables` and
  :mod:`forceplan.planner.regrasp.release_filter`;
* lines 2-3, GraphSearch and prepend q_0: ``MotionSequencePlanner._search_sequence``
  (:mod:`forceplan.planner.regrasp.configurations`: the configurations' arm states);
* lines 4-5, PlanRegrasp for each consecutive pair:
  :mod:`forceplan.planner.regrasp.sequence_regrasps` (memoised, verified, failures blamed);
* lines 6-8, remove the failing configuration and search again:
  ``MotionSequencePlanner._blame``; line 9, the plan:
  :class:`~forceplan.planner.regrasp.outer.MotionPlan`.

PlanRegrasp (layer 2), :meth:`forceplan.planner.regrasp.connect.RegraspPlanner.plan_regrasp`:

* lines 1-2, sample grasps, build the grasp graph and search it:
  :mod:`forceplan.planner.regrasp.graph` (:class:`~forceplan.planner.regrasp.graph.GraspGraph`);
* lines 3-10, Connect, remove the failing edge, retry up to the attempts:
  ``RegraspPlanner.plan_regrasp`` itself.

SampleIntersection (layer 3), lines 1-8: :mod:`forceplan.planner.regrasp.intersection`
(:meth:`~forceplan.planner.regrasp.intersection.SampleIntersection.sample_intersection`; the
direct and projected releases first, then sampled poses).

Connect (layer 4), :mod:`forceplan.planner.regrasp.connect`:

* lines 1-6 (one grasp throughout): the self-motion in ``RegraspPlanner.plan_regrasp``;
* lines 7-12: :meth:`~forceplan.planner.regrasp.connect.RegraspPlanner.connect`; its
  MotionPlan calls are the primitives of :mod:`forceplan.planner.regrasp.motion`: closed
  chain (both grippers hold), and per unimanual grasp (``RegraspPlanner._unimanual``) the
  free gripper's retreat, the holder's transfer and the free arm's motion to its new grasp.

Also: :mod:`forceplan.planner.regrasp.types` (options, segments, results, typed failures),
:mod:`forceplan.planner.regrasp.common` (seeded IK tracking, SE(3) steps, postures),
:mod:`forceplan.planner.regrasp.verify` (independent trajectory checks,
:func:`~forceplan.planner.regrasp.verify.verify_trajectories`) and
:mod:`forceplan.planner.regrasp.bench` (the Table II timing benchmark).
"""

from __future__ import annotations
