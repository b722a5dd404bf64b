"""Eq. 1 of the paper: is a configuration stable under an external wrench?

* :mod:`~forceplan.planner.stability.lp`: the grip model and the exact LP (HiGHS), the reference.
* :mod:`~forceplan.planner.stability.table`: the batched check of many grasp pairs against many forces.
* :mod:`~forceplan.planner.stability.zonotope`: the zonotope facets that decide most pairs without an LP.
* :mod:`~forceplan.planner.stability.gravity`: the board against its weight alone (regrasps).
"""
