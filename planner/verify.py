"""`forceplan verify`: re-check a plan's claims independently of the planner.

Task. With a task given separately (``forceplan verify PLAN --task TASK``), the
plan's embedded task must agree with it (board shape, size, mass and centre of
mass; pose, unless the task leaves it to the planner; start; every force in
order: kind, point, force, torque; numbers within :data:`TASK_TOL`), and every
check below is made against the given task, so a plan edited consistently (a
force dropped from its task and its configurations) is caught. Without one, the
plan's own task is used.

Layer-1 claims are re-derived from the file alone: the robot model, the
joint positions and the task. For each configuration: joint limits; forward
kinematics puts each gripper at its stated grasp on the object at the stated
pose; the object sits at the task's pose x (inside the task's ``pose_region`` when it
has one: the region the planner chose the pose in); the reference ``linprog``
formulation of Eq. 1 (not the planner's fast check) resists each of its forces
with the weight; the forces are covered exactly once, in order; the gripper
move count is right.

Motion. A plan without a ``trajectories`` key claims no motion (a layer-1 plan,
as ``forceplan plan --no-motion`` writes it) and is complete as such. A plan
with the key, even an empty list, claims the whole motion: the trajectories
must form the chain from the start (q_1 when the task has no start) to the last
configuration, one per step that moves, each continuous and held as its end
configurations say (:func:`forceplan.planner.regrasp.verify.verify_trajectories` with
``complete=True``). Their dense interpolation (collisions, grasp, gravity) runs
only when every other check holds: a malformed plan is refused on the cheap
checks' messages alone. Timed trajectories' stamps, velocities and accelerations:
:func:`forceplan.planner.regrasp.timing_verify.verify_timing`.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.model.robot import ARM_JOINTS, ARMS, load_baxter
from forceplan.planner.plan_types import Plan
from forceplan.planner.stability.lp import Grip, is_stable_linprog
from forceplan.planner.task import Task, task_from_dict

log = logging.getLogger(__name__)

POS_TOL = 1e-3  # [m]
ROT_TOL = 1e-2  # [rad]
#: Tolerance of the comparison of the plan's task with a given task [SI units].
TASK_TOL = 1e-9
#: Largest deviation of a grasp quaternion's norm from 1.
QUAT_TOL = 1e-6


def _close(a: Any, b: Any) -> bool:
    """Equal length and every entry within :data:`TASK_TOL`."""
    a, b = np.atleast_1d(np.asarray(a, dtype=float)), np.atleast_1d(np.asarray(b, dtype=float))
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= TASK_TOL))


def _pose_chosen_by_planner(task: Task) -> bool:
    """Whether the task leaves the object pose to the planner (``pose: auto``)."""
    return task.pose is None or task.pose_auto


def task_differences(planned: Task, given: Task) -> list[str]:
    """Where the plan's embedded task disagrees with the given one, one message per field.

    Args:
        planned: The plan's ``task``.
        given: The task file given to the verifier.

    Returns:
        Messages naming the field (``task.object.mass``, ``task.forces[2].point`` …).
    """
    out: list[str] = []
    pb, gb = planned.board, given.board
    if pb.shape != gb.shape:
        out.append(f"task.object.shape: the plan has {pb.shape!r}, the task {gb.shape!r}")
    else:
        for name in ("size", "mass", "com"):
            a, b = getattr(pb, name), getattr(gb, name)
            if not _close(a, b):
                out.append(f"task.object.{name}: the plan has {a}, the task {b}")
    if not _pose_chosen_by_planner(given) and not _close(planned.pose, given.pose):
        out.append(f"task.pose: the plan has {list(planned.pose)}, the task {list(given.pose)}")
    from forceplan.planner.regrasp.verify import start_joints

    qp, qg = start_joints(planned), start_joints(given)
    if (qp is None) != (qg is None):
        out.append(
            "task.start: "
            + (
                "the plan has a start, the task none"
                if qg is None
                else "the task has a start, the plan none"
            )
        )
    elif qp is not None and qg is not None:
        bad = [
            n
            for a in ARMS
            for n, x, y in zip(ARM_JOINTS[a], qp[a], qg[a], strict=True)
            if abs(x - y) > TASK_TOL
        ]
        if bad:
            out.append(f"task.start: the plan's start differs from the task's at {', '.join(bad)}")
    fp, fg = planned.forces, given.forces
    if len(fp) != len(fg):
        diff = next(
            (i for i, (a, b) in enumerate(zip(fp, fg, strict=False)) if _force_fields(a, b)),
            min(len(fp), len(fg)),
        )
        out.append(
            f"task.forces: the plan has {len(fp)} forces, the task {len(fg)} "
            f"(first difference at forces[{diff}])"
        )
    else:
        for i, (a, b) in enumerate(zip(fp, fg, strict=True)):
            for name in _force_fields(a, b):
                out.append(
                    f"task.forces[{i}].{name}: the plan has {getattr(a, name)}, "
                    f"the task {getattr(b, name)}"
                )
    return out


def _force_fields(a: Any, b: Any) -> list[str]:
    """The fields (kind, point, force, torque) in which two forces differ."""
    out = ["kind"] if a.kind != b.kind else []
    return out + [
        n for n in ("point", "force", "torque") if not _close(getattr(a, n), getattr(b, n))
    ]


def _grasp_se3(g: Any) -> pin.SE3 | None:
    """A ``{"pose_in_object": [7 numbers]}`` with a unit quaternion as SE3, else None."""
    v = g.get("pose_in_object") if isinstance(g, dict) else None
    if not isinstance(v, list) or len(v) != 7:
        return None
    if abs(float(np.linalg.norm(v[3:])) - 1.0) > QUAT_TOL:
        return None
    return pose_to_se3(np.array(v, dtype=float))


def verify_plan(
    plan: Plan | dict[str, Any], path: str = "<plan>", task: Task | None = None
) -> list[str]:
    """Every violated claim of a plan, as messages (empty list: the plan holds).

    Never raises on a :class:`~forceplan.planner.plan_types.Plan` (as
    :func:`forceplan.planner.plan.load_plan` returns it), however wrong its values: each
    problem is a message. A plan file's raw dict is accepted too, as the file gives it
    (edited by hand, say): its values are checked where they are read.

    Args:
        plan: The plan, or the plan file's content.
        path: The plan's file, for messages about its embedded task.
        task: The task given separately (``forceplan verify --task``, loaded with
            :func:`forceplan.planner.task.load_task`): the plan's embedded task must agree with it
            and everything is checked against it (its pose, when the task leaves the pose
            to the planner, is the plan's). None: the plan's own task.

    Returns:
        One short message per problem, naming the configuration, trajectory, segment or
        waypoint, or the task field.
    """
    if isinstance(plan, Plan):
        plan = plan.to_dict()
    errors: list[str] = []
    try:
        own: Task | None = task_from_dict(plan.get("task"), f"{path}:task")
    except TaskFileError as e:
        own = None
        errors.append(f"task.{e.field}: {e.reason}")
    given = task
    if task is None:
        if own is None:
            return errors
        task = own
    elif own is not None:
        errors += task_differences(own, task)
        if _pose_chosen_by_planner(task):
            task = replace(task, pose=own.pose)
    elif _pose_chosen_by_planner(task):
        return errors  # no pose to check against
    # the region the pose had to be chosen in: a given task's own (the configured default
    # when it says only `pose: auto`), else the one the plan's task copy carries
    if given is not None and given.pose_auto:
        from forceplan.planner.config import load_defaults

        region = given.pose_region or load_defaults().pose_region
    else:
        region = task.pose_region or (own.pose_region if own is not None else None)
    if region is not None:
        why = region.violation(task.pose)
        if why is not None:
            errors.append(f"task.pose: {list(task.pose)} is outside the task's pose_region: {why}")
    errors += _verify_configurations(plan, task)
    if "trajectories" in plan:
        from forceplan.planner.regrasp.verify import verify_trajectories

        errors += verify_trajectories(plan, task=task, complete=True, dense=not errors)
        from forceplan.planner.regrasp.timing_verify import verify_timing

        errors += verify_timing(plan, task.board)
    return errors


def _verify_configurations(plan: dict[str, Any], task: Task) -> list[str]:
    """The layer-1 checks of every configuration, the coverage of F and the move count."""
    from forceplan.planner.config import load_defaults

    robot = load_baxter()
    box = load_defaults().wrench_box
    errors: list[str] = []
    covered: list[int] = []
    prev: tuple[tuple, tuple] | None = None
    moves = 0
    counted = True
    gw = task.board.gravity_wrench(np.array(task.pose))
    confs = plan.get("configurations")
    if not isinstance(confs, list):
        return ["configurations: expected a list"]
    for i, c in enumerate(confs):
        where = f"configuration {i}"
        if not _close(c["object_pose"], task.pose):
            errors.append(
                f"{where}: object_pose {c['object_pose']} is not the task's pose {list(task.pose)}"
            )
        T_obj = pose_to_se3(np.array(c["object_pose"], dtype=float))
        grips = []
        key = []
        for arm in ARMS:
            a = robot.arms[arm]
            q = np.array([c["joint_positions"][n] for n in ARM_JOINTS[arm]], dtype=float)
            for n, v, lo, hi in zip(ARM_JOINTS[arm], q, a.lower, a.upper, strict=True):
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    errors.append(f"{where}: joint {n} = {v:.4f} rad outside [{lo:.4f}, {hi:.4f}]")
            G = _grasp_se3(c["grasps"].get(arm))
            if G is None:
                errors.append(f"{where}: {arm} grasp is not a pose with a unit quaternion")
                continue
            want = T_obj * G
            got = robot.gripper_pose(arm, q)
            dp = float(np.linalg.norm(got.translation - want.translation))
            dr = float(np.linalg.norm(pin.log3(got.rotation.T @ want.rotation)))
            if dp > POS_TOL or dr > ROT_TOL:
                errors.append(
                    f"{where}: {arm} gripper is {dp * 1000:.1f} mm / {dr:.3f} rad from its grasp"
                )
            if not task.board.contains(G.translation, tol=1e-4):
                errors.append(f"{where}: {arm} grasp {list(G.translation)} is not on the board")
            grips.append(Grip(G, robot.gripper_jacobian(arm, q), a.effort))
            key.append(
                (
                    tuple(np.round(np.asarray(c["grasps"][arm]["pose_in_object"], float), 9)),
                    tuple(np.round(np.asarray(q, float), 9)),
                )
            )
        for fi in c["forces"]:
            if not 0 <= fi < len(task.forces):
                errors.append(f"{where}: force index {fi} out of range")
                continue
            if len(grips) < len(ARMS):
                continue  # a malformed grasp, named above
            w = task.forces[fi].wrench() + gw
            if not is_stable_linprog(grips, w, box):
                errors.append(
                    f"{where}: not stable against force {fi} (Eq. 1 infeasible, weight included)"
                )
        covered.extend(c["forces"])
        if len(key) < len(ARMS):
            counted = False  # a malformed grasp, named above: no move count to compare
        elif prev is not None:
            moves += int(prev[0] != key[0]) + int(prev[1] != key[1])
        if len(key) == len(ARMS):
            prev = (key[0], key[1])
    if covered != list(range(len(task.forces))):
        errors.append(
            f"forces covered {covered} are not every force exactly once in order "
            f"(0..{len(task.forces) - 1})"
        )
    if counted and moves != plan.get("gripper_moves"):
        errors.append(
            f"gripper_moves is {plan.get('gripper_moves')} but the configurations imply {moves}"
        )
    return errors


__all__ = ["task_differences", "verify_plan"]
