"""A real in-the-air regrasp of the light board: one gripper moves, the plan verifies."""

from __future__ import annotations

import argparse
import os

import numpy as np
import pytest

from forceplan.planner.model.collision import collision_checker
from forceplan.planner.model.geometry import pose_to_se3, se3_to_pose
from forceplan.planner.regrasp.cli import add_bench_timing
from forceplan.planner.regrasp.common import joints_dict
from forceplan.planner.regrasp.connect import RegraspPlanner
from forceplan.planner.regrasp.types import reversed_regrasp, segment_to_dict
from forceplan.planner.regrasp.verify import verify_trajectories
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.task import task_from_dict


def _conf(problem: Layer1Problem, left: int, right: int) -> dict:
    sl, sr = problem.reach.states["left"][left], problem.reach.states["right"][right]
    g = problem.grasps.grasps
    return {
        "forces": [0],
        "object_pose": list(problem.task.pose),
        "grasps": {
            "left": {"pose_in_object": se3_to_pose(g[sl.grasp].se3)},
            "right": {"pose_in_object": se3_to_pose(g[sr.grasp].se3)},
        },
        "joint_positions": joints_dict({"left": sl.q, "right": sr.q}),
    }


@pytest.mark.slow
def test_light_board_regrasp_in_the_air_verifies() -> None:
    task = task_from_dict(
        {
            "object": {"mass": 0.1},
            "forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}],
        }
    )
    problem = Layer1Problem(task)
    rng = np.random.default_rng(0)
    X = pose_to_se3(np.array(task.pose))
    checker = collision_checker(problem.robot, task.board.shape, tuple(task.board.size))
    rp = RegraspPlanner(problem.robot, task.board, problem.grasps, problem.box, checker, rng)
    L, R = problem.reach.states["left"], problem.reach.states["right"]
    # the right gripper alone holds the light board at x (so the left may let go there)
    holders = [
        j
        for j, s in enumerate(R)
        if rp.stable({"left": L[0].q, "right": s.q}, X, {"right": s.grasp})
    ]
    assert holders
    found = None
    for j in holders:
        lefts = [
            i
            for i, s in enumerate(L)
            if problem.reach.compatible[i, j] and problem.reach.pair_free(i, j)
        ]
        for a in lefts:
            for b in lefts:
                if (
                    L[a].grasp != L[b].grasp
                    and np.linalg.norm(
                        problem.grasps.grasps[L[a].grasp].position
                        - problem.grasps.grasps[L[b].grasp].position
                    )
                    > 0.1
                ):
                    found = (a, b, j)
                    break
            if found:
                break
        if found:
            break
    assert found is not None
    a, b, j = found
    s = ({"left": L[a].q, "right": R[j].q}, X)
    t = ({"left": L[b].q, "right": R[j].q}, X)
    res = rp.plan_regrasp(s, (L[a].grasp, R[j].grasp), t, (L[b].grasp, R[j].grasp))
    holding = [seg.holding for seg in res.segments]
    assert "right" in holding  # the left gripper really let go
    plan = {
        "task": task.to_dict(),
        "configurations": [_conf(problem, a, j), _conf(problem, b, j)],
        "trajectories": [
            {
                "from": 1,
                "to": 2,
                "segments": [segment_to_dict(seg, problem.grasps) for seg in res.segments],
            }
        ],
    }
    assert verify_trajectories(plan) == []
    # the plan starts and ends with the object at x
    assert np.allclose(res.segments[0].states[0][1].homogeneous, X.homogeneous)
    assert np.allclose(res.segments[-1].states[-1][1].homogeneous, X.homogeneous)
    # the regrasp back, b -> a, is the same motion reversed, and it verifies too
    back = reversed_regrasp(res)
    assert back.grasp_path[0] == ("S",) and back.grasp_path[-1] == ("T",)
    assert back.grasp_path[1:-1] == tuple(reversed(res.grasp_path[1:-1]))
    for sb, sf in zip(back.segments, reversed(res.segments), strict=True):
        assert sb.holding == sf.holding and sb.grasps == sf.grasps
        assert [id(x) for x in sb.states] == [id(x) for x in reversed(sf.states)]
    plan["configurations"] = plan["configurations"][::-1]
    plan["trajectories"][0]["segments"] = [
        segment_to_dict(seg, problem.grasps) for seg in back.segments
    ]
    assert verify_trajectories(plan) == []


def test_bench_timing_parser() -> None:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="bench")
    add_bench_timing(sub)
    args = p.parse_args(
        ["timing", "--tasks", "2", "--seed", "3", "--jobs", "1", "--time-limit", "9", "--out", "x"]
    )
    assert (args.tasks, args.seed, args.jobs, args.time_limit, args.out) == (2, 3, 1, 9.0, "x")
    assert args.objects == "light,heavy"
    assert p.parse_args(["timing", "--objects", "heavy", "--out", "x"]).objects == "heavy"
    assert callable(args.func)


def test_motion_tasks_each_run_in_a_process_of_their_own(tmp_path) -> None:
    """OMPL's stream carries over within a process: with ``fresh_process`` every task gets
    a process of its own (even with one job), and the results keep the tasks' order."""
    from forceplan.planner.dispatch import DispatchOptions, run_tasks, worker_pid

    for jobs in (1, 2):
        pids = run_tasks(
            list(range(3)),
            worker_pid,
            ["a", "b", "c"],
            DispatchOptions(jobs=jobs, progress=False),
            fresh_process=True,
        )
        assert len(set(pids)) == 3 and os.getpid() not in pids
