"""The outer loop's pose tables: per arm state at the object pose x, what makes a regrasp
there cheap to plan (the regrasp-aware layered search's costs, see
:mod:`forceplan.planner.regrasp.outer`).

* :func:`holdable_at_pose`: does the gripper alone hold the board at x (exact closed form);
* :func:`swing_ok_at_pose`: else, can its arm turn the board to a pose where it does;
* :func:`corridor_ok_at_pose`: can the gripper retreat straight from its grasp at x.

The last two are batched heuristics
(:class:`~forceplan.planner.regrasp.motion.release_checks.ReleaseChecks`), cached in the
process and on disk (:func:`_pose_table`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from forceplan.planner.io import disk_cache_path, load_npz, save_npz
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import DEFAULT_START, joints_arrays, other
from forceplan.planner.regrasp.connect import RegraspPlanner
from forceplan.planner.sequence.problem import Layer1Problem

log = logging.getLogger(__name__)

#: Seed of the swing table's own draws (the table is a function of pose and board only).
_TABLE_SEED = 2018


def holdable_at_pose(problem: Layer1Problem, X: pin.SE3) -> dict[str, np.ndarray]:
    """Per arm state, whether its gripper alone holds the board against gravity at X
    (wrench box and joint efforts, exact closed form).

    Returns:
        arm -> shape (n_states,) bool, indexed like ``problem.reach.states[arm]``.
    """
    from forceplan.planner.stability.gravity import GravityStability

    st = GravityStability(problem.robot, problem.task.board, problem.box)
    return {
        arm: np.array(
            [
                st.stable(X, {arm: (problem.grasps.grasps[s.grasp].se3, s.q)})
                for s in problem.reach.states[arm]
            ],
            dtype=bool,
        )
        for arm in ARMS
    }


def corridor_ok_at_pose(
    problem: Layer1Problem, rp: RegraspPlanner, X: pin.SE3
) -> dict[str, np.ndarray]:
    """Per arm state, whether its gripper can retreat from (and so approach) its grasp at X
    along the straight corridor: IK tracks it and the arm clears the board and the scene
    (the other arm out at :data:`DEFAULT_START`'s side posture).

    Returns:
        arm -> shape (n_states,) bool, indexed like ``problem.reach.states[arm]``.
    """

    def compute() -> dict[str, np.ndarray]:
        side = joints_arrays(DEFAULT_START)
        out = {}
        for arm in ARMS:
            st = problem.reach.states[arm]
            if not st:
                out[arm] = np.zeros(0, dtype=bool)
                continue
            qs = np.array([s.q for s in st])
            out[arm] = rp.corridors_ok(arm, qs, X, [s.grasp for s in st], side[other(arm)])
        return out

    return _pose_table("corridor", problem, rp, False, compute)


def swing_ok_at_pose(
    problem: Layer1Problem, rp: RegraspPlanner, X: pin.SE3, holdable: dict[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """Per arm state that does not hold the board alone at X, whether its arm can turn the
    board to a pose where it does
    (:meth:`~forceplan.planner.regrasp.motion.release_checks.ReleaseChecks.swings_ok`); True
    where it holds at X already.

    Returns:
        arm -> shape (n_states,) bool, indexed like ``problem.reach.states[arm]``.
    """

    def compute() -> dict[str, np.ndarray]:
        rng = np.random.default_rng(_TABLE_SEED)
        out = {}
        for arm in ARMS:
            st = problem.reach.states[arm]
            ok = holdable[arm].copy()
            todo = np.flatnonzero(~ok)
            if todo.size:
                qs = np.array([st[i].q for i in todo])
                ok[todo] = rp.swings_ok(arm, qs, X, [st[i].grasp for i in todo], rng)
            out[arm] = ok
        return out

    return _pose_table("swing", problem, rp, True, compute)


def success_features_at_pose(
    problem: Layer1Problem,
    rp: RegraspPlanner,
    X: pin.SE3,
    holdable: dict[str, np.ndarray],
    swing: dict[str, np.ndarray],
    corridor: dict[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """The regrasp-success prior's arm-state features at X
    (:func:`~forceplan.planner.regrasp.success_model.arm_state_features`), cached like the
    other pose tables: at 1.0 kg most grips' holding directions need the finer spheres
    (about 2 s for every grasp of the box board).

    Returns:
        arm -> shape (n_states, F) float, indexed like ``problem.reach.states[arm]``.
    """
    from forceplan.planner.regrasp.success_model import FEATURES, arm_state_features

    def compute() -> dict[str, np.ndarray]:
        return arm_state_features(problem, rp, X, holdable, swing, corridor)

    return _pose_table("success_features", problem, rp, True, compute, width=len(FEATURES))


#: Per-process tables that depend only on the pose, the board and the arm states:
#: the direct-regrasp heuristics of :func:`corridor_ok_at_pose` and :func:`swing_ok_at_pose`.
_POSE_TABLES: dict[tuple, dict[str, np.ndarray]] = {}
#: Version of the pose tables on disk: bump it when what they compute changes.
TABLE_CACHE_VERSION = 1


def _pose_table(
    kind: str,
    problem: Layer1Problem,
    rp: RegraspPlanner,
    mass_matters: bool,
    compute: Callable[[], dict[str, np.ndarray]],
    width: int | None = None,
) -> dict[str, np.ndarray]:
    """A pose table (arm -> shape (n_states,) bool, or (n_states, width) float when
    ``width`` is given), cached in the process and on disk (``$FORCEPLAN_CACHE/tables``,
    like the IK: ``FORCEPLAN_NO_DISK_CACHE=1`` disables it).

    The disk key holds everything the table is a function of: the board (its mass only when
    ``mass_matters``), the pose, every arm state's grasp and joints, the grasps, the wrench
    box, the regrasp options, the scene and :data:`TABLE_CACHE_VERSION`. About 7 s of a cold
    start of the heavy board's plan. A disk entry is used only when it holds this version's
    array of the right kind and shape per arm (:func:`forceplan.planner.io.load_npz`).
    """
    bk = _board_key(problem)
    key = (kind, bk if mass_matters else bk[:2], tuple(problem.task.pose))
    if key in _POSE_TABLES:
        return _POSE_TABLES[key]
    b = problem.task.board
    head = (TABLE_CACHE_VERSION, kind, b.shape, tuple(b.size), tuple(b.com))
    head += (float(b.mass),) if mass_matters else ()
    head += (tuple(problem.task.pose), problem.box, rp.options, rp.checker.scene, _TABLE_SEED)
    raw = [repr(head).encode()]
    for arm in ARMS:
        st = problem.reach.states[arm]
        raw.append(np.array([s.grasp for s in st], dtype=np.int64).tobytes())
        raw.append(np.round(np.array([s.q for s in st]), 9).tobytes())
    raw.append(np.round(np.array([g.se3.homogeneous for g in problem.grasps.grasps]), 9).tobytes())
    path = disk_cache_path("tables", b"".join(raw))
    n = {arm: len(problem.reach.states[arm]) for arm in ARMS}
    # a bool vector (or float rows) per arm, one entry per arm state, of this version:
    # anything else (damaged, another version, another shape) is deleted with a warning
    # and recomputed
    kind_shape = {
        arm: ("b", (f"n_{arm}",)) if width is None else ("f", (f"n_{arm}", width)) for arm in ARMS
    }
    z = load_npz(
        path,
        version=TABLE_CACHE_VERSION,
        schema=kind_shape,
        dims={f"n_{arm}": n[arm] for arm in ARMS},
    )
    if z is not None and all(np.all(np.isfinite(z[arm])) for arm in ARMS):
        out = {arm: z[arm] for arm in ARMS}
    else:
        dtype = bool if width is None else float
        out = {arm: np.asarray(v, dtype=dtype) for arm, v in compute().items()}
        if path is not None and not save_npz(path, out, version=TABLE_CACHE_VERSION):
            log.debug("pose table not written: %s", path)
    _POSE_TABLES[key] = out
    return out


def _board_key(problem: Layer1Problem) -> tuple:
    b = problem.task.board
    n = {arm: len(problem.reach.states[arm]) for arm in ARMS}
    return (b.shape, tuple(b.size), float(b.mass), tuple(b.com), n["left"], n["right"])
