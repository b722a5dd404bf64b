"""The typed plan: every plan file reads into a Plan and writes back the same bytes."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest

from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.robot import ARM_JOINTS, ARMS
from forceplan.planner.plan import layer1_plan, load_plan
from forceplan.planner.plan_types import (
    FORMAT,
    Configuration,
    Grasp,
    Plan,
    Segment,
    Trajectory,
    Waypoint,
    validate_plan,
)
from forceplan.planner.task import task_from_dict

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
PLAN_FILES = sorted(FIXTURES.glob("*.plan.json"))

TASK = {
    "forces": [
        {"kind": "drill", "point": [0.1, 0.05, 0.01], "force": [0, 0, -12.0]},
        {"kind": "drill", "point": [-0.1, 0.0, 0.01], "force": [0, 0, -10.0]},
    ]
}
POSE = (0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0)
JOINTS = {n: 0.1 * i for i, n in enumerate(n for a in ARMS for n in ARM_JOINTS[a])}
LEFT = Grasp((0.0, 0.2, 0.0, 0.7071067811865476, 0.0, 0.0, 0.7071067811865476))
RIGHT = Grasp((0.0, -0.2, 0.0, -0.7071067811865476, 0.0, 0.0, 0.7071067811865476))


def written(d: Any) -> str:
    """A plan file's text, as ``forceplan plan`` writes it (forceplan.planner.io.write_json)."""
    return json.dumps(d, indent=2) + "\n"


def test_there_are_plan_files():
    assert PLAN_FILES


@pytest.mark.parametrize("path", PLAN_FILES, ids=[p.name for p in PLAN_FILES])
def test_every_plan_file_round_trips(path: Path):
    text = path.read_text()
    d = json.loads(text)
    p = Plan.from_dict(d, str(path))
    assert p.to_dict() == d
    assert list(p.to_dict()) == list(d)  # key order too
    assert written(p.to_dict()) == written(d)
    assert json.dumps(p.to_dict(), separators=(",", ":")) == text.strip()
    assert load_plan(path) == p


def test_motion_plan_file_reads_typed():
    p = load_plan(FIXTURES / "light_drills_with_start.plan.json")
    assert p.has_motion and p.format == FORMAT and p.planner == "min-regrasp" and p.seed == 0
    assert [(t.from_index, t.to_index) for t in p.trajectories] == [(i, i + 1) for i in range(5)]
    assert p.start is not None and set(p.start) == set(JOINTS)
    assert p.stats is None and p.extra == {}
    seg = p.trajectories[0].segments[0]
    assert seg.holding == "none" and seg.holding_arms == () and seg.grasps == {}
    assert all(len(w.object_pose) == 7 and w.t is None for w in seg.waypoints)
    c = p.configurations[0]
    assert c.holding_arms == ("left", "right") and len(c.grasps["left"].pose_in_object) == 7
    assert len(p.task_model().forces) == 5


@pytest.fixture(scope="module")
def layer1() -> Plan:
    from forceplan.planner.sequence import plan_stable_sequence

    seq, problem = plan_stable_sequence(task_from_dict(TASK), "greedy", 0, samples=200)
    return layer1_plan(problem, seq, "greedy", 0)


def test_layer1_plan_round_trips(layer1: Plan):
    d = layer1.to_dict()
    assert list(d) == [
        "format",
        "task",
        "planner",
        "seed",
        "configurations",
        "gripper_moves",
        "timing_s",
        "stats",
    ]
    assert not layer1.has_motion and "trajectories" not in d and "start" not in d
    text = written(d)
    back = Plan.from_dict(json.loads(text))
    assert written(back.to_dict()) == text
    assert back == Plan.from_dict(d)


def test_to_dict_is_a_fresh_copy(layer1: Plan):
    d = layer1.to_dict()
    d["task"]["forces"].clear()
    d["configurations"][0]["joint_positions"]["left_s0"] = 99.0
    d["stats"]["samples"] = -1
    assert layer1.to_dict() != d
    assert layer1.task["forces"] and layer1.configurations[0].joint_positions["left_s0"] != 99.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        layer1.gripper_moves = 0  # type: ignore[misc]


def hand_built() -> Plan:
    """Two configurations and a timed regrasp between them, built from parts."""
    q1 = dict(JOINTS, left_s0=0.3)
    wps = (
        Waypoint(JOINTS, POSE, t=0.0),
        Waypoint(q1, POSE, t=0.5),
    )
    return Plan.from_parts(
        task_from_dict(TASK),
        "min-regrasp",
        7,
        [
            Configuration((0,), POSE, {"left": LEFT, "right": RIGHT}, JOINTS),
            Configuration((1,), POSE, {"left": LEFT, "right": RIGHT}, q1),
        ],
        0,
        trajectories=[
            Trajectory(
                1,
                2,
                (
                    Segment("right", {"right": RIGHT}, {"left": (LEFT,)}, wps),
                    Segment("both", {"left": LEFT, "right": RIGHT}, None, wps[1:]),
                ),
                duration_s=0.5,
            )
        ],
        timing_s={"stable_sequence": 0.1, "sample_intersections": 0.0, "connect": 0.2},
        start={},
    )


def test_hand_built_plan():
    p = hand_built()
    d = p.to_dict()
    validate_plan(d)
    assert list(d) == [
        "format",
        "task",
        "planner",
        "seed",
        "configurations",
        "gripper_moves",
        "trajectories",
        "timing_s",
    ]  # an empty start is no start
    assert d["format"] == FORMAT and d["seed"] == 7
    assert list(d["configurations"][0]) == ["forces", "object_pose", "grasps", "joint_positions"]
    tr = d["trajectories"][0]
    assert list(tr) == ["from", "to", "duration_s", "segments"]
    assert list(tr["segments"][0]) == ["holding", "grasps", "free_grasps", "waypoints"]
    assert list(tr["segments"][1]) == ["holding", "grasps", "waypoints"]
    assert tr["segments"][0]["waypoints"][1] == {
        "joint_positions": dict(JOINTS, left_s0=0.3),
        "object_pose": list(POSE),
        "t": 0.5,
    }
    assert Plan.from_dict(d) == p
    assert Plan.from_dict(json.loads(written(d))) == p


def test_numbers_and_unknown_keys_are_kept():
    d = hand_built().to_dict()
    d["configurations"][0]["object_pose"] = [1, 0, 0, 0, 0, 0, 1]  # integers stay integers
    d["trajectories"][0]["segments"][0]["waypoints"][0]["t"] = 0
    d["note"] = {"by": "hand"}
    d["configurations"][1]["label"] = "second"
    d["trajectories"][0]["segments"][0]["waypoints"][1]["velocity"] = [0.0] * 14
    d["trajectories"][0]["segments"][0]["grasps"]["right"]["width_m"] = 0.02
    p = Plan.from_dict(d)
    assert p.extra == {"note": {"by": "hand"}}
    assert p.configurations[1].extra == {"label": "second"}
    assert written(p.to_dict()) == written(d)


def refused(d: Any, field: str, build=Plan.from_dict, **kw) -> None:
    with pytest.raises(TaskFileError) as e:
        build(d, "bad.json", **kw)
    assert e.value.field == field, str(e.value)
    assert str(e.value).startswith(f"bad.json: field '{field}': ")


def test_bad_plans_are_refused_with_the_field_named():
    good = hand_built().to_dict()
    for edit, field in [
        (lambda d: d.update(format="forceplan.plan/0"), "format"),
        (lambda d: d.pop("gripper_moves"), "gripper_moves"),
        (lambda d: d.update(seed=1.5), "seed"),
        (lambda d: d["configurations"][1].update(forces=[2]), "configurations[1].forces[0]"),
        (lambda d: d["configurations"][0]["grasps"].pop("left"), "configurations[0].grasps.left"),
        (lambda d: d["trajectories"][0].update(segments={}), "trajectories[0].segments"),
        (
            lambda d: d["trajectories"][0]["segments"][1]["waypoints"][0].update(t=0.25),
            "trajectories[0].segments[1].waypoints[0].t",
        ),
        (lambda d: d["task"].update(pose=[0.6, 0, 0.1, 0, 0, 0, 3]), "task.pose"),
    ]:
        d = copy.deepcopy(good)
        edit(d)
        refused(d, field)
    refused([good], "<root>")


def test_bad_parts_are_refused_with_the_field_named():
    c = hand_built().to_dict()["configurations"][0]
    refused(dict(c, forces=[-1]), "configuration.forces[0]", Configuration.from_dict)
    refused(dict(c, forces=[2]), "c.forces[0]", Configuration.from_dict, where="c", n_forces=2)
    assert Configuration.from_dict(c) == hand_built().configurations[0]
    refused({"pose_in_object": [0.0] * 7}, "grasp.pose_in_object", Grasp.from_dict)
    w = {"joint_positions": dict(JOINTS), "object_pose": list(POSE)}
    assert Waypoint.from_dict(w) == Waypoint(JOINTS, POSE)
    refused(dict(w, t=-1.0), "waypoint.t", Waypoint.from_dict)
    refused({"object_pose": list(POSE)}, "waypoint.joint_positions", Waypoint.from_dict)
    s = {"holding": "middle", "waypoints": [w]}
    refused(s, "segment.holding", Segment.from_dict)
    assert Segment.from_dict(dict(s, holding="none")).holding_arms == ()
    tr = {"from": -1, "to": 0, "segments": []}
    refused(tr, "trajectory.from", Trajectory.from_dict)
    assert Trajectory.from_dict(dict(tr, **{"from": 0, "to": 1})).segments == ()
