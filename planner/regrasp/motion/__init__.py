"""The motion primitives of Connect (Sec. III-E: MotionPlan inside one grasp manifold).

* :mod:`~forceplan.planner.regrasp.motion.context`: the shared state (robot, checker,
  stability, rng, options, budgets) and the state checks every primitive uses;
* :mod:`~forceplan.planner.regrasp.motion.closed_chain`: both grippers hold: the tracked
  straight line of object poses, CBiRRT on the grasp-closure manifold
  (:mod:`~forceplan.planner.regrasp.motion.closure`), OMPL over the object pose;
* :mod:`~forceplan.planner.regrasp.motion.transfer`: one gripper holds the object alone and
  carries it;
* :mod:`~forceplan.planner.regrasp.motion.free_arm`: a gripper that holds nothing: its
  straight corridor out of or into a grasp and its joint-space path (OMPL RRTConnect);
* :mod:`~forceplan.planner.regrasp.motion.self_motion`: an arm moves, its gripper stays;
* :mod:`~forceplan.planner.regrasp.motion.holding_projection`: release states projected onto
  the single-grip holding manifold (used by SampleIntersection);
* :mod:`~forceplan.planner.regrasp.motion.release_checks`: the layered search's batched
  corridor, swing and release tests;
* :mod:`~forceplan.planner.regrasp.motion.ompl` (OMPL glue) and
  :mod:`~forceplan.planner.regrasp.motion.util` (densification).

Every primitive checks every state it emits (joint limits, collisions, gravity stability
under the holding grasps).
"""

from __future__ import annotations
