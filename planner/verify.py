"""`forceplan verify`: re-check a plan's claims independently of the planner.

Layer-1 claims are re-derived from the file alone: the robot model, the
joint positions and the task. For each configuration: joint limits; forward
kinematics puts each gripper at its stated grasp on the object at the stated
pose; the object sits at the task's pose x; the reference ``linprog``
formulation of Eq. 1 (not the planner's fast check) resists each of its forces
with the weight; the forces are covered exactly once, in order; the gripper
move count is right. Trajectories, when present, go to
:mod:`planner.regrasp.verify` if available.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from planner.geometry import pose_to_se3
from planner.robot import ARM_JOINTS, ARMS, load_baxter
from planner.stability import Grip, is_stable_linprog
from planner.task import task_from_dict

POS_TOL = 1e-3  # [m]
ROT_TOL = 1e-2  # [rad]


def verify_plan(plan: dict[str, Any], path: str = "<plan>") -> list[str]:
    """Every violated claim of a plan, as messages (empty list: the plan holds).

    Raises:
        TaskFileError: the plan's task is malformed.
    """
    robot = load_baxter()
    task = task_from_dict(plan["task"], f"{path}:task")
    from planner.config import load_defaults

    box = load_defaults().wrench_box
    errors: list[str] = []
    covered: list[int] = []
    prev: tuple[tuple, tuple] | None = None
    moves = 0
    gw = task.board.gravity_wrench(np.array(task.pose))
    for i, c in enumerate(plan["configurations"]):
        where = f"configuration {i}"
        if not np.allclose(c["object_pose"], task.pose, atol=1e-9):
            errors.append(
                f"{where}: object_pose {c['object_pose']} is not the task's pose {list(task.pose)}"
            )
        T_obj = pose_to_se3(np.array(c["object_pose"]))
        grips = []
        key = []
        for arm in ARMS:
            a = robot.arms[arm]
            q = np.array([c["joint_positions"][n] for n in ARM_JOINTS[arm]], dtype=float)
            for n, v, lo, hi in zip(ARM_JOINTS[arm], q, a.lower, a.upper, strict=True):
                if not lo - 1e-9 <= v <= hi + 1e-9:
                    errors.append(f"{where}: joint {n} = {v:.4f} rad outside [{lo:.4f}, {hi:.4f}]")
            G = pose_to_se3(np.array(c["grasps"][arm]["pose_in_object"]))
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
                (tuple(np.round(c["grasps"][arm]["pose_in_object"], 9)), tuple(np.round(q, 9)))
            )
        for fi in c["forces"]:
            if not 0 <= fi < len(task.forces):
                errors.append(f"{where}: force index {fi} out of range")
                continue
            w = task.forces[fi].wrench() + gw
            if not is_stable_linprog(grips, w, box):
                errors.append(
                    f"{where}: not stable against force {fi} (Eq. 1 infeasible, weight included)"
                )
        covered.extend(c["forces"])
        if prev is not None:
            moves += int(prev[0] != key[0]) + int(prev[1] != key[1])
        prev = (key[0], key[1])
    if covered != list(range(len(task.forces))):
        errors.append(
            f"forces covered {covered} are not every force exactly once in order "
            f"(0..{len(task.forces) - 1})"
        )
    if moves != plan["gripper_moves"]:
        errors.append(
            f"gripper_moves is {plan['gripper_moves']} but the configurations imply {moves}"
        )
    if plan.get("trajectories"):
        try:
            from planner.regrasp.verify import verify_trajectories
        except ImportError:
            errors.append("plan has trajectories but the trajectory verifier is not installed")
        else:
            errors.extend(verify_trajectories(plan))
    return errors


__all__ = ["verify_plan"]
