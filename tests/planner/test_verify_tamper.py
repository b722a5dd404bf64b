"""`forceplan verify` refuses every incomplete or edited motion plan, naming where.

The plan is tests/fixtures/light_drills_with_start.plan.json (how it was made: the
README beside it): 5 configurations q_1..q_5 and 5 trajectories 0->1 (the approach
from the start q_0) .. 4->5. Each test edits a copy of its dict (``Plan.to_dict``): the
verifier takes a :class:`Plan` or, as here, a plan file's raw (hand-edited) content.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Callable
from pathlib import Path

import pytest

from forceplan.planner.plan import Plan, load_plan
from forceplan.planner.task import Task, load_task
from forceplan.planner.verify import verify_plan

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
PLAN = FIXTURES / "light_drills_with_start.plan.json"
TASK = FIXTURES / "light_drills_with_start.yaml"


@pytest.fixture(scope="module")
def loaded() -> Plan:
    return load_plan(PLAN)


@pytest.fixture(scope="module")
def plan(loaded: Plan) -> dict:
    return loaded.to_dict()


@pytest.fixture(scope="module")
def task() -> Task:
    return load_task(TASK)


@pytest.fixture
def p(plan: dict) -> dict:
    return copy.deepcopy(plan)


def has(msgs: list[str], *parts: str) -> bool:
    """Whether one message contains every part."""
    return any(all(x in m for x in parts) for m in msgs)


def drop_force(p: dict, k: int) -> None:
    """Remove force k from the plan's task and its configurations, renumbering the rest."""
    del p["task"]["forces"][k]
    for c in p["configurations"]:
        c["forces"] = [f - (f > k) for f in c["forces"] if f != k]


def test_fixture_is_a_full_motion_plan(plan: dict) -> None:
    assert [(t["from"], t["to"]) for t in plan["trajectories"]] == [(i, i + 1) for i in range(5)]
    assert len(plan["configurations"]) == 5 and plan["task"]["start"]


def test_untampered_plan_verifies(loaded: Plan, plan: dict, task: Task) -> None:
    assert [(t.from_index, t.to_index) for t in loaded.trajectories] == [
        (i, i + 1) for i in range(5)
    ]
    assert verify_plan(loaded, str(PLAN)) == []
    assert verify_plan(loaded, str(PLAN), task=task) == []
    assert verify_plan(plan, str(PLAN), task=task) == []


@pytest.mark.parametrize(
    ("drop", "missing"),
    [
        (0, "missing trajectory 0->1 (start to configuration 0)"),
        (4, "missing trajectory 4->5"),
        (2, "missing trajectory 2->3 (configuration 1 to configuration 2)"),
    ],
    ids=["first", "last", "middle"],
)
def test_removed_trajectory_is_missing(p: dict, drop: int, missing: str) -> None:
    del p["trajectories"][drop]
    msgs = verify_plan(p)
    assert has(msgs, missing), msgs


def test_all_trajectories_removed(p: dict) -> None:
    p["trajectories"] = []
    msgs = verify_plan(p)
    assert [m for m in msgs if m.startswith("missing trajectory")] == [
        f"missing trajectory {k}->{k + 1} ({a} to configuration {k})"
        for k, a in enumerate(["start", *(f"configuration {i}" for i in range(4))])
    ], msgs


def test_without_the_key_it_is_a_layer1_plan(p: dict) -> None:
    # no ``trajectories`` key: the plan claims no motion (what --no-motion writes)
    del p["trajectories"]
    assert verify_plan(p) == []


def test_cut_short_with_to_null(p: dict) -> None:
    seg = p["trajectories"][-1]["segments"]
    del seg[-1]
    seg[-1]["waypoints"] = seg[-1]["waypoints"][: len(seg[-1]["waypoints"]) // 2]
    p["trajectories"][-1]["to"] = None
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 4", "from and to must be integers"), msgs
    assert has(msgs, "missing trajectory 4->5"), msgs


def test_cut_short_keeping_to(p: dict) -> None:
    wps = p["trajectories"][3]["segments"][1]["waypoints"]
    del wps[len(wps) // 2 :]
    del p["trajectories"][3]["segments"][2]
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 3 (3->4) segment 1 waypoint", "configuration 3's joints"), msgs


def test_last_waypoint_off_target(p: dict) -> None:
    wp = p["trajectories"][2]["segments"][-1]["waypoints"][-1]
    wp["joint_positions"]["right_w2"] += 1e-4
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 2 (2->3) segment 2 waypoint 0", "configuration 2's joints"), msgs


def test_first_waypoint_off_the_start(p: dict) -> None:
    p["trajectories"][0]["segments"][0]["waypoints"][0]["joint_positions"]["left_s1"] += 0.05
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 0 (0->1) segment 0 waypoint 0", "not start's end"), msgs


def test_segments_not_continuous(p: dict) -> None:
    p["trajectories"][1]["segments"][2]["waypoints"][0]["joint_positions"]["left_e0"] += 0.01
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 1 (1->2) segment 2 waypoint 0", "segment 1's end"), msgs


def test_from_to_swapped(p: dict) -> None:
    t = p["trajectories"][2]
    t["from"], t["to"] = t["to"], t["from"]
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 2 (3->2)", "not one step"), msgs
    assert has(msgs, "missing trajectory 2->3"), msgs


def test_trajectories_out_of_order(p: dict) -> None:
    tr = p["trajectories"]
    tr[1], tr[2] = tr[2], tr[1]
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 2 (1->2): comes after trajectory 1 (2->3)"), msgs


def test_trajectory_duplicated(p: dict) -> None:
    p["trajectories"].insert(2, copy.deepcopy(p["trajectories"][1]))
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 2 (1->2): duplicates trajectory 1"), msgs


def test_out_of_range(p: dict) -> None:
    p["trajectories"].append({"from": 5, "to": 6, "segments": []})
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 5 (5->6): outside the chain 0..5"), msgs


def test_first_segment_holding_grasp_changed(p: dict) -> None:
    # trajectory 2 leaves configuration 1 holding with both: give its left another grasp
    seg = p["trajectories"][2]["segments"][0]
    seg["grasps"]["left"] = copy.deepcopy(p["configurations"][0]["grasps"]["left"])
    assert seg["grasps"]["left"] != p["configurations"][1]["grasps"]["left"]
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 2 (2->3) segment 0", "left holds", "configuration 1's"), msgs


def test_last_segment_holding_grasp_changed(p: dict) -> None:
    seg = p["trajectories"][1]["segments"][-1]
    seg["grasps"]["right"] = copy.deepcopy(p["configurations"][2]["grasps"]["right"])
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 1 (1->2) segment 4", "right", "configuration 1's"), msgs


def test_grasp_changed_while_held(p: dict) -> None:
    seg = p["trajectories"][2]["segments"][1]
    assert seg["holding"] == "left"
    seg["grasps"]["left"] = copy.deepcopy(p["configurations"][0]["grasps"]["left"])
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 2 (2->3) segment 1", "left grasp changes while it holds"), msgs


def test_holding_changed(p: dict) -> None:
    seg = p["trajectories"][3]["segments"][1]
    seg["holding"] = "both"
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 3 (3->4) segment 1", "holding both but grasps given"), msgs


def test_free_grasp_elsewhere_is_refused(p: dict) -> None:
    # a free gripper's fingers may touch the board only on the approach lines of its free
    # grasps: a made-up one there would exempt it anywhere
    seg = p["trajectories"][3]["segments"][1]
    (arm,) = seg["free_grasps"]
    seg["free_grasps"][arm].append(copy.deepcopy(p["configurations"][0]["grasps"][arm]))
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 3 (3->4) segment 1", f"free_grasps.{arm}"), msgs


def test_board_moves_while_nobody_holds_it(p: dict) -> None:
    p["trajectories"][0]["segments"][1]["waypoints"][5]["object_pose"][1] += 0.05
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 0 (0->1) segment 1", "nobody holds the board"), msgs


def test_force_dropped_consistently_needs_the_task(p: dict, task: Task) -> None:
    drop_force(p, 1)
    # the plan agrees with itself ...
    assert not [m for m in verify_plan(p) if "forces" in m]
    # ... but not with the task it claims to solve
    msgs = verify_plan(p, task=task)
    assert has(msgs, "task.forces: the plan has 4 forces, the task 5", "forces[1]"), msgs
    assert has(msgs, "forces covered", "exactly once"), msgs


def test_force_edited_is_named(p: dict, task: Task) -> None:
    p["task"]["forces"][3]["force"][2] = -11.0
    p["task"]["forces"][0]["kind"] = "cut"
    msgs = verify_plan(p, task=task)
    assert has(msgs, "task.forces[3].force"), msgs
    assert has(msgs, "task.forces[0].kind"), msgs


def test_board_and_start_edited_are_named(p: dict, task: Task) -> None:
    p["task"]["object"]["mass"] = 0.05
    p["task"]["object"]["com"] = [0.01, 0.0, 0.0]
    p["task"]["start"] = None
    msgs = verify_plan(p, task=task)
    for f in ("task.object.mass", "task.object.com", "task.start"):
        assert has(msgs, f), (f, msgs)


def test_object_pose_changed(p: dict) -> None:
    p["configurations"][2]["object_pose"][2] += 0.01
    msgs = verify_plan(p)
    assert has(msgs, "configuration 2: object_pose"), msgs
    assert has(msgs, "trajectory 2 (2->3)", "configuration 2's object_pose"), msgs


def test_pose_moved_consistently_needs_the_task(p: dict, task: Task) -> None:
    p["task"]["pose"][0] += 0.01
    for c in p["configurations"]:
        c["object_pose"][0] += 0.01
    msgs = verify_plan(p, task=task)
    assert has(msgs, "task.pose"), msgs
    assert has(msgs, "configuration 0: object_pose"), msgs


def test_start_key_edited(p: dict) -> None:
    p["start"]["right_e1"] = 1.5
    msgs = verify_plan(p)
    assert has(msgs, "start: the plan's start joints are not the task's start"), msgs


def test_motion_is_still_checked_densely(p: dict) -> None:
    # the left arm swung in across the board while nobody holds it
    p["trajectories"][0]["segments"][0]["waypoints"][2]["joint_positions"]["left_s0"] = -1.0
    msgs = verify_plan(p)
    assert has(msgs, "trajectory 0 (0->1) segment 0 waypoint 2", "collision"), msgs


def _set(path: str, value: object) -> Callable[[dict], None]:
    def edit(p: dict) -> None:
        *head, key = path.split("/")
        d = p
        for k in head:
            d = d[int(k)] if isinstance(d, list) else d[k]
        d[int(key) if isinstance(d, list) else key] = value

    return edit


@pytest.mark.parametrize(
    "edit",
    [
        _set("trajectories", {"0": 1}),
        _set("trajectories/1", "1->2"),
        _set("trajectories/1/from", -1),
        _set("trajectories/1/to", True),
        _set("trajectories/1/segments", []),
        _set("trajectories/1/segments/1", []),
        _set("trajectories/1/segments/1/holding", "middle"),
        _set("trajectories/1/segments/1/grasps", {"middle": {"pose_in_object": [0] * 7}}),
        _set("trajectories/1/segments/1/grasps/right/pose_in_object", [0] * 7),
        _set("trajectories/1/segments/1/free_grasps", {"head": []}),
        _set("trajectories/1/segments/1/free_grasps/left", [{"pose": 1}]),
        _set("trajectories/1/segments/1/waypoints", []),
        _set("trajectories/1/segments/1/waypoints/3", {"joint_positions": {}}),
        _set("trajectories/1/segments/1/waypoints/3/object_pose", [0, 0, 0, 0, 0, 0, 0]),
        _set("configurations/1/forces", [99, -3]),
        _set("configurations/1/grasps/left/pose_in_object", [0.0] * 7),
        _set("start", {"left_s0": 0.0}),
        _set("task/object/mass", -1.0),
        _set("task/forces/2/point", [5.0, 0.0, 0.0]),
    ],
)
def test_wrong_values_are_messages_not_exceptions(p: dict, edit: Callable[[dict], None]) -> None:
    edit(p)
    assert verify_plan(p)


def test_cli_verify_with_task(tmp_path: Path) -> None:
    from forceplan.cli import main

    assert main(["verify", str(PLAN), "--task", str(TASK)]) == 0
    d = json.loads(PLAN.read_text())
    drop_force(d, 4)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    assert main(["verify", str(bad), "--task", str(TASK)]) == 1
