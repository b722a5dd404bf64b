"""A planned motion verifies; plans edited to break each check fail naming the waypoint."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from forceplan.planner.regrasp.outer import DEFAULT_START, plan_with_motion
from forceplan.planner.regrasp.verify import verify_trajectories
from forceplan.planner.task import task_from_dict
from forceplan.planner.verify import verify_plan


@pytest.fixture(scope="module")
def plan() -> dict:
    # with a start q_0 the plan has the approach trajectory (without one it starts at q_1)
    task = task_from_dict(
        {
            "start": dict(DEFAULT_START),
            "forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}],
        }
    )
    mp = plan_with_motion(task, seed=0, time_limit=60.0)
    p = mp.to_plan("min-regrasp", 0).to_dict()
    # the approach ends with a closed-chain hold at the first configuration (both grippers,
    # object at x), three waypoints at its joints
    last = p["trajectories"][-1]["segments"][-1]["waypoints"][-1]
    p["trajectories"][-1]["segments"].append(
        {
            "holding": "both",
            "grasps": copy.deepcopy(p["configurations"][0]["grasps"]),
            "waypoints": [copy.deepcopy(last) for _ in range(3)],
        }
    )
    return p


def test_without_start_the_plan_begins_at_q1() -> None:
    task = task_from_dict(
        {"forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}]}
    )
    p = plan_with_motion(task, seed=0, time_limit=60.0).to_plan_dict()
    assert p["trajectories"] == [] and "start" not in p
    assert {
        "task",
        "planner",
        "seed",
        "configurations",
        "gripper_moves",
        "trajectories",
        "timing_s",
    } <= set(p)


def test_planned_trajectory_verifies(plan: dict) -> None:
    assert plan["trajectories"][0]["segments"]
    assert verify_trajectories(plan) == []
    assert verify_trajectories(plan, complete=True) == []
    assert verify_plan(plan) == []


def test_joint_limit_break_is_named(plan: dict) -> None:
    p = copy.deepcopy(plan)
    p["trajectories"][0]["segments"][0]["waypoints"][3]["joint_positions"]["left_s0"] = 5.0
    msgs = verify_trajectories(p)
    assert any("segment 0 waypoint 3" in m and "left_s0" in m and "outside" in m for m in msgs), (
        msgs
    )


def test_collision_break_is_named(plan: dict) -> None:
    p = copy.deepcopy(plan)
    # the left arm swung in across the board while nobody holds it
    p["trajectories"][0]["segments"][0]["waypoints"][2]["joint_positions"]["left_s0"] = -1.0
    msgs = verify_trajectories(p)
    assert any("segment 0 waypoint 2" in m and "collision" in m for m in msgs), msgs


def test_grasp_drift_break_is_named(plan: dict) -> None:
    p = copy.deepcopy(plan)
    wp = p["trajectories"][-1]["segments"][-1]["waypoints"][1]
    wp["object_pose"][2] += 0.02
    msgs = verify_trajectories(p)
    assert any("waypoint 1" in m and "off its grasp" in m for m in msgs), msgs


def test_gravity_break_is_named(plan: dict) -> None:
    p = copy.deepcopy(plan)
    p["task"]["object"]["mass"] = 5.0
    seg = p["trajectories"][-1]["segments"][-1]
    seg["holding"] = "left"
    seg["free_grasps"] = {"right": [seg["grasps"]["right"]]}  # the right gripper just opened
    seg["grasps"] = {"left": seg["grasps"]["left"]}
    msgs = verify_trajectories(p)
    assert any("waypoint 0" in m and "not stable against gravity" in m for m in msgs), msgs
    assert np.isfinite(p["task"]["object"]["mass"])


def test_a_second_verification_reuses_the_verdicts_and_misses_no_change(plan, monkeypatch):
    """The verdicts are remembered by everything they depend on: verifying the same plan
    again computes no state, and the same states with a far heavier board are checked anew."""
    from forceplan.planner.regrasp import verify as V

    assert verify_trajectories(plan) == []
    calls = []
    real = V._check_states
    monkeypatch.setattr(V, "_check_states", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert verify_trajectories(plan) == []
    assert calls == []
    p = copy.deepcopy(plan)
    p["task"]["object"]["mass"] = 20.0  # beyond what two grips hold
    msgs = verify_trajectories(p)
    assert calls
    assert any("not stable against gravity under the left+right grasp(s)" in m for m in msgs)


def test_a_motion_that_passed_is_skipped_only_while_it_is_the_same(plan, monkeypatch):
    """A segment whose every state passed is not checked again; one waypoint moved by a
    hair, or a failing segment verified twice, is checked (and fails) every time."""
    from forceplan.planner.regrasp import verify as V

    assert verify_trajectories(plan) == []
    looked_up: list[bytes] = []
    monkeypatch.setattr(V, "_VERDICTS", _Spy(V._VERDICTS, looked_up))
    assert verify_trajectories(plan) == []
    assert looked_up == []  # every segment skipped whole
    p = copy.deepcopy(plan)
    seg = p["trajectories"][0]["segments"][0]
    w = seg["waypoints"][len(seg["waypoints"]) // 2]["joint_positions"]
    w["left_e1"] = 1e-12 + float(w["left_e1"])  # another motion, by a hair
    assert verify_trajectories(p) == []
    assert looked_up  # its states were looked up again
    w["left_e1"] = 10.0  # far outside the joint's range
    for _ in range(2):
        msgs = verify_trajectories(p)
        assert any("joint left_e1 = 10.0000 rad outside" in m for m in msgs), msgs


class _Spy(dict):
    """The verdict memo, recording every look-up."""

    def __init__(self, d: dict, log: list) -> None:
        super().__init__(d)
        self._log = log

    def __contains__(self, key) -> bool:
        self._log.append(key)
        return super().__contains__(key)


def test_a_full_memo_is_cleared_and_the_verdicts_stay_right(plan, monkeypatch):
    """With room for only a few states the memo clears itself over and over; every
    verification still gives the full check's answer."""
    from forceplan.planner.regrasp import verify as V

    monkeypatch.setattr(V, "_VERDICTS_MAX", 3)
    V._VERDICTS.clear()
    V._SEGMENTS.clear()
    assert verify_trajectories(plan) == []
    assert len(V._VERDICTS) <= 3 + max(
        len(s["waypoints"]) * 50 for t in plan["trajectories"] for s in t["segments"]
    )
    p = copy.deepcopy(plan)
    p["task"]["object"]["mass"] = 20.0
    assert any("not stable against gravity" in m for m in verify_trajectories(p))
    assert verify_trajectories(plan) == []
