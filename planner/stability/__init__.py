"""Eq. 1 of the paper: is a configuration stable under an external wrench?

Every implementation offers the interface of :mod:`~forceplan.planner.stability.base`:
``check(configs, wrenches) -> verdicts``, with ``configs`` a sequence of configurations
(each the one or two :class:`~forceplan.planner.stability.lp.Grip` holding the board:
object_T_gripper [m], gripper-frame Jacobian (6, 7), effort limits (7,) [N·m]),
``wrenches`` of shape (m, 6) [N, N·m] in the object frame about its origin, the weight
included, and ``verdicts`` of shape (n_configs, m), bool. The bounds
(:class:`~forceplan.planner.stability.base.ConservativeCheck`) add ``decide``: certain
verdicts (:class:`~forceplan.planner.stability.base.Decisions`) for part of the cases.

* :mod:`~forceplan.planner.stability.base`: the interface
  (:class:`~forceplan.planner.stability.base.StabilityCheck`).
* :mod:`~forceplan.planner.stability.lp`: the grip model and the exact LP;
  :class:`~forceplan.planner.stability.lp.LinprogCheck` (``scipy.optimize.linprog``, the
  reference) and :class:`~forceplan.planner.stability.lp.HighsCheck` (per configuration
  :class:`~forceplan.planner.stability.lp.ConfigurationCheck`: closed form, cheap tests,
  warm HiGHS); one or two grips.
* :mod:`~forceplan.planner.stability.table`: the batched check of many grasp pairs
  against many forces (:class:`~forceplan.planner.stability.table.StabilityTable`, the
  planner's hot path); :class:`~forceplan.planner.stability.table.TableCheck`; two grips.
* :mod:`~forceplan.planner.stability.zonotope`: the zonotope facets that decide most
  pairs without an LP; :class:`~forceplan.planner.stability.zonotope.ZonotopeCheck`, a
  bound; two grips.
* :mod:`~forceplan.planner.stability.gravity`: the board against its weight alone
  (regrasps); :class:`~forceplan.planner.stability.gravity.GravityStability`, whose
  ``check`` takes any wrench; one or two grips.
* Outside this package, the environment's: :class:`forceplan.envs.slots.EnvTableCheck`
  (:class:`forceplan.envs.slots.EnvStabilityTable`, exact) and
  :class:`forceplan.envs.polytopes.PolytopeCheck` (the family polytopes, a bound); two grips.
"""
