"""The physical model: the Baxter (pinocchio), the board, grasps, IK, wrenches, collisions.

* :mod:`~forceplan.planner.model.robot`: the Baxter URDF as a pinocchio model, joint limits and efforts.
* :mod:`~forceplan.planner.model.board`: the board (size, mass, drill points, cut lines).
* :mod:`~forceplan.planner.model.grasps`: the grasp set on the board's edges.
* :mod:`~forceplan.planner.model.ik`: damped least-squares IK of each arm.
* :mod:`~forceplan.planner.model.reachability`: which grasps each arm reaches at a board pose.
* :mod:`~forceplan.planner.model.wrench`: the grasp wrench box and grasp maps.
* :mod:`~forceplan.planner.model.geometry`: SE(3) helpers and wrench adjoints.
* :mod:`~forceplan.planner.model.collision`: the scene and the robot's collision checker (coal).
"""
