"""The parts of a plan that the scene needs: its board, its forces, one configuration.

Plans are read as :class:`forceplan.planner.plan_types.Plan` (:func:`load_plan`, the
planner's reader with its deep validation), so every field used here is well formed.
"""

from __future__ import annotations

from pathlib import Path

from forceplan.envs.scene.sim import TaskForce
from forceplan.planner.model.board import Board
from forceplan.planner.plan_types import Configuration, Plan


def load_plan(path: Path | str) -> Plan:
    """Read and check a plan file (the planner's reader: size, nesting and every field).

    Raises:
        TaskFileError: Missing file, not JSON, or a malformed field.
    """
    from forceplan.planner.plan import load_plan as read_plan

    return read_plan(path)


def board_of(plan: Plan) -> Board:
    """The board of a plan's task (``task.object``; the task file's defaults for missing keys)."""
    return plan.task_model().board


def forces_of(plan: Plan) -> list[TaskForce]:
    """The task forces of a plan (``task.forces``), in order, in the object frame."""
    return [
        TaskForce(
            tuple(map(float, f.point)), tuple(map(float, f.force)), tuple(map(float, f.torque))
        )
        for f in plan.task_model().forces
    ]


def holding_arms(cfg: Configuration) -> tuple[str, ...]:
    """Arms that grip the board in a configuration, in ARMS order."""
    return cfg.holding_arms


def configuration_from_plan(
    plan: Plan, index: int
) -> tuple[Board, list[float], dict[str, float], tuple[str, ...], list[TaskForce]]:
    """The simulation inputs of configuration ``index`` of a plan
    (for :func:`forceplan.envs.scene.sim.simulate_configuration`).

    Returns:
        (board, object_pose [x y z qx qy qz qw], joint_positions {name: rad}, holding arms,
        task forces of the configuration).
    """
    cfg = plan.configurations[index]
    all_forces = forces_of(plan)
    return (
        board_of(plan),
        list(cfg.object_pose),
        dict(cfg.joint_positions),
        cfg.holding_arms,
        [all_forces[i] for i in cfg.forces],
    )


__all__ = ["board_of", "configuration_from_plan", "forces_of", "holding_arms", "load_plan"]
