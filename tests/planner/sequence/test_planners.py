"""Layer-1 planners on real tasks: determinism, optimality, coverage, verification."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.plan import plan_dict
from forceplan.planner.sequence import (
    GreedyOptions,
    MinRegraspOptions,
    plan_greedy,
    plan_min_regrasp,
    plan_random,
    plan_stable_sequence,
)
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.task import Force
from forceplan.planner.taskgen import CATEGORIES, generate_task, generate_tasks
from forceplan.planner.verify import verify_plan


@pytest.fixture(scope="module")
def tick_task():
    return generate_tasks("tick-drilling", 1, 3)[0]


def covers_in_order(seq, m):
    got = [i for c in seq.configurations for i in c.forces]
    return got == list(range(m))


def test_deterministic_under_seed(tick_task):
    for name in ("min-regrasp", "greedy", "random"):
        a, _ = plan_stable_sequence(tick_task, name, 7, samples=400)
        b, _ = plan_stable_sequence(tick_task, name, 7, samples=400)
        assert a.configurations == b.configurations and a.gripper_moves == b.gripper_moves


def test_min_regrasp_is_optimal_on_its_samples_and_beats_greedy(tick_task):
    problem = Layer1Problem(tick_task)
    for seed in range(3):
        mr = plan_min_regrasp(problem, np.random.default_rng(seed), MinRegraspOptions(samples=500))
        gr = plan_greedy(problem, np.random.default_rng(seed), GreedyOptions(samples=500))
        # same samples (same rng stream): greedy's path is one path of the same graph
        assert mr.gripper_moves <= gr.gripper_moves
        assert covers_in_order(mr, 40) and covers_in_order(gr, 40)


def test_random_baseline_counts_samples(tick_task):
    r = plan_random(Layer1Problem(tick_task), np.random.default_rng(0))
    assert covers_in_order(r, 40)
    assert r.samples_per_force >= 1 and r.samples >= len(r.configurations)


def test_plan_verifies_and_tampering_is_caught(tick_task):
    seq, problem = plan_stable_sequence(tick_task, "min-regrasp", 0, samples=400)
    plan = plan_dict(problem, seq, "min-regrasp", 0)
    assert verify_plan(plan) == []
    bad = plan_dict(problem, seq, "min-regrasp", 0)
    bad["gripper_moves"] += 1
    assert any("gripper_moves" in e for e in verify_plan(bad))
    bad = plan_dict(problem, seq, "min-regrasp", 0)
    bad["configurations"][0]["joint_positions"]["left_e1"] += 0.2
    assert any("left gripper is" in e for e in verify_plan(bad))
    bad = plan_dict(problem, seq, "min-regrasp", 0)
    bad["configurations"][-1]["forces"] = bad["configurations"][-1]["forces"][:-1]
    assert any("exactly once" in e for e in verify_plan(bad))
    # claim a configuration resists a force far from its grippers' line: the LP refuses
    bad = plan_dict(problem, seq, "min-regrasp", 0)
    bad["task"]["forces"][0]["force"] = [0.0, 0.0, -400.0]
    assert any("not stable against force 0" in e for e in verify_plan(bad))


def test_impossible_force_is_reported_with_its_index(tick_task):
    from dataclasses import replace

    huge = Force("drill", (0.0, 0.0, 0.01), (0.0, 0.0, -500.0))
    task = replace(tick_task, forces=(*tick_task.forces[:3], huge))
    with pytest.raises(InfeasibleTaskError) as e:
        plan_stable_sequence(task, "min-regrasp", 0, samples=300)
    assert e.value.force_index == 3


def test_unreachable_pose_is_reported(tick_task):
    from dataclasses import replace

    task = replace(tick_task, pose=(3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    with pytest.raises(InfeasibleTaskError, match="no grasp pair is reachable"):
        Layer1Problem(task)


@pytest.mark.parametrize("category", CATEGORIES)
def test_generators_follow_the_paper(category):
    t = generate_task(category, np.random.default_rng(0))
    n = {
        "random-drilling": 10,
        "tick-drilling": 40,
        "drilling-cutting": 10,
        "circle-cutting": 16,
        "disc-drilling": 40,
    }[category]
    assert len(t.forces) == n
    for f in t.forces:
        mag = np.linalg.norm(f.force)
        assert t.board.contains(np.array(f.point))
        if f.kind == "drill":
            assert 10 <= mag <= 15 and f.force[0] == 0 and f.force[1] == 0 and f.force[2] < 0
        else:
            assert 30 <= mag <= 60 and f.force[2] == 0


def test_arm_clearance_bound_never_skips_a_collision(tick_task):
    from forceplan.planner.model.geometry import pose_to_se3
    from forceplan.planner.model.reachability import ARM_CLEARANCE

    r = Layer1Problem(tick_task).reach
    rng = np.random.default_rng(1)
    comp = np.argwhere(r.compatible)
    T = pose_to_se3(np.array(tick_task.pose))
    cc = r._checker()
    for a, b in comp[rng.choice(len(comp), 200, replace=False)]:
        pl, pr = r._arm_points("left")[a], r._arm_points("right")[b]
        far = np.sqrt(((pl[:, None] - pr[None]) ** 2).sum(-1)).min() > ARM_CLEARANCE
        full = cc.collision(
            r.states["left"][a].q, r.states["right"][b].q, T, frozenset({"left", "right"})
        )
        if far:
            assert full is None
        assert r.pair_free(int(a), int(b)) == (full is None)
