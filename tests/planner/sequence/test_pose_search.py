"""Layer 1 choosing the board's pose: a pose known to work is picked over one that does not,
no working pose is one message naming the force, verify refuses a pose outside the region."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from forceplan.planner.config import load_defaults
from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.model.pose_region import PoseRegion, pose_from, yaw_tilt_roll
from forceplan.planner.plan import plan_dict
from forceplan.planner.sequence import plan_stable_sequence
from forceplan.planner.sequence.pose_search import choose_pose
from forceplan.planner.task import Force
from forceplan.planner.taskgen import generate_tasks
from forceplan.planner.verify import verify_plan


@pytest.fixture(scope="module")
def task():
    t = generate_tasks("tick-drilling", 1, 3)[0]
    return replace(t, forces=t.forces[::8])


def two_poses(defaults, z_lo):
    """A region whose grid is two poses: the default pose and the same at height z_lo."""
    x, y, z = defaults.pose[:3]
    region = PoseRegion((x, y, z_lo), (x, y, z), (0.0, 0.0), (0.0, 0.0))
    return region, replace(
        defaults, pose_search=replace(defaults.pose_search, grid=(1, 1, 2, 1, 1))
    )


def test_region_geometry():
    r = PoseRegion((0.5, -0.1, 0.0), (0.7, 0.1, 0.2), (-30.0, 30.0), (-20.0, 20.0))
    p = pose_from(np.array([0.6, 0.0, 0.1]), 20.0, -10.0)
    assert np.allclose(np.degrees(yaw_tilt_roll(np.array(p[3:]))), [20.0, -10.0, 0.0])
    assert r.violation(p) is None
    assert "yaw" in r.violation(pose_from(np.array([0.6, 0.0, 0.1]), 40.0, 0.0))
    assert "position x" in r.violation((0.8, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0))
    assert "rolled" in r.violation((0.6, 0.0, 0.1, 0.2588190451, 0.0, 0.0, 0.9659258263))
    g = r.grid((3, 1, 3, 1, 1))
    assert len(g) == 9 and g[0] == (0.6, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0)
    assert all(r.violation(p) is None for p in r.grid((2, 2, 2, 2, 2)))


def test_picks_the_pose_that_works(task):
    d = load_defaults()
    # 0.6 m below the default pose the board is out of the arms' useful reach
    region, defaults = two_poses(d, d.pose[2] - 0.6)
    choice = choose_pose(task, np.random.default_rng(0), region, defaults)
    assert choice.task.pose == tuple(d.pose) and choice.task.pose_region == region
    assert [e.gripper_moves is None for e in choice.evaluated].count(True) == 1
    assert choice.sequence.gripper_moves >= 0 and choice.problem.task.pose == tuple(d.pose)
    plan = plan_dict(choice.problem, choice.sequence, "min-regrasp", 0)
    assert plan["task"]["pose_region"] == region.to_dict()
    assert all(c["object_pose"] == list(d.pose) for c in plan["configurations"])
    assert verify_plan(plan) == []


def test_no_pose_works_one_message_naming_the_force(task):
    d = load_defaults()
    region, defaults = two_poses(d, d.pose[2] - 0.6)
    bad = replace(
        task, forces=(*task.forces[:2], Force("drill", (0.0, 0.0, 0.01), (0.0, 0.0, -900.0)))
    )
    with pytest.raises(InfeasibleTaskError) as e:
        choose_pose(bad, np.random.default_rng(0), region, defaults)
    assert e.value.force_index == 2 and "force 2" in str(e.value)
    assert "none of the 2 candidate poses" in str(e.value)


def test_verify_refuses_a_pose_outside_the_region(task):
    seq, problem = plan_stable_sequence(task, "min-regrasp", 0, samples=200)
    x, y, z = task.pose[:3]
    inside = PoseRegion((x - 0.1, y, z), (x + 0.1, y, z), (0.0, 0.0), (0.0, 0.0))
    outside = PoseRegion((x + 0.05, y, z), (x + 0.1, y, z), (0.0, 0.0), (0.0, 0.0))
    problem.task = replace(task, pose_region=inside)
    assert verify_plan(plan_dict(problem, seq, "min-regrasp", 0)) == []
    problem.task = replace(task, pose_region=outside)
    errs = verify_plan(plan_dict(problem, seq, "min-regrasp", 0))
    assert any("outside the task's pose_region" in e for e in errs)
    # a given `pose: auto` task: its region rules, whatever the plan's copy says
    given = replace(task, pose="auto", pose_region=outside)
    problem.task = replace(task, pose_region=inside)
    errs = verify_plan(plan_dict(problem, seq, "min-regrasp", 0), task=given)
    assert any("outside the task's pose_region" in e for e in errs)


def test_bounded_search_makes_the_choice_of_a_full_search(task):
    """The poses ruled out by their bounds could not have won: planning min-regrasp at
    every pose of the grid and taking (fewest moves, largest margin, first) picks the same
    pose, and each pose searched reports the moves a plan there has."""
    from forceplan.planner.sequence.min_regrasp import plan_min_regrasp
    from forceplan.planner.sequence.problem import Layer1Problem

    d = load_defaults()
    x, y, z = d.pose[:3]
    region = PoseRegion((x, y, z), (x, y, z), (0.0, 0.0), (-30.0, 0.0))
    defaults = replace(d, pose_search=replace(d.pose_search, grid=(1, 1, 1, 1, 3)))
    choice = choose_pose(task, np.random.default_rng(0), region, defaults)
    poses = region.grid(defaults.pose_search.grid)
    keys = []
    for i, pose in enumerate(poses):
        problem = Layer1Problem(replace(task, pose=pose), defaults=defaults)
        pairs, exhaustive = problem.candidate_pairs(np.random.default_rng(0))
        assert exhaustive
        moves = plan_min_regrasp(problem, np.random.default_rng(0)).gripper_moves
        certified, _ = problem.table(pairs).decide_cheap(problem.wrenches)
        keys.append((moves, -float(certified.sum(axis=0).min()) / len(pairs), i))
        ev = choice.evaluated[i]
        assert ev.lower_bound is not None and ev.lower_bound <= moves
        if ev.searched:
            assert ev.gripper_moves == moves and ev.margin == -keys[-1][1]
    best = min(keys)
    assert choice.task.pose == poses[best[2]]
    assert choice.sequence.gripper_moves == best[0]


def test_plan_with_motion_at_the_chosen_pose(tmp_path):
    """`forceplan plan --choose-pose` with motion: every configuration and every waypoint
    holds the board at the chosen pose (not the default one), and the plan verifies
    against the task."""
    import json

    import yaml

    from forceplan.cli import main
    from forceplan.planner.regrasp.outer import DEFAULT_START

    pose = [0.62, 0.0, 0.05]
    path = tmp_path / "task.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "pose": "auto",
                "pose_region": {
                    "position_min": list(pose),
                    "position_max": list(pose),
                    "yaw_deg": [0.0, 0.0],
                    "tilt_deg": [0.0, 0.0],
                },
                "start": dict(DEFAULT_START),
                "forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}],
            }
        )
    )
    out = tmp_path / "plan.json"
    assert main(["plan", str(path), "--time-limit", "60", "--out", str(out)]) == 0
    plan = json.loads(out.read_text())
    chosen = [*pose, 0.0, 0.0, 0.0, 1.0]
    assert chosen != list(load_defaults().pose)
    assert plan["task"]["pose"] == chosen
    assert all(np.allclose(c["object_pose"], chosen) for c in plan["configurations"])
    waypoints = [w for t in plan["trajectories"] for s in t["segments"] for w in s["waypoints"]]
    assert waypoints and all(np.allclose(w["object_pose"], chosen) for w in waypoints)
    assert main(["verify", str(out), "--task", str(path)]) == 0
