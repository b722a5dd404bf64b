"""load_plan validates every field deeply: a bad value anywhere is one short TaskFileError."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from typing import Any

import pytest

from forceplan.planner.errors import TaskFileError
from forceplan.planner.plan import Plan, load_plan, plan_dict

TASK = {
    "forces": [
        {"kind": "drill", "point": [0.1, 0.05, 0.01], "force": [0, 0, -12.0]},
        {"kind": "drill", "point": [-0.1, 0.0, 0.01], "force": [0, 0, -10.0]},
    ]
}


@pytest.fixture(scope="module")
def plan() -> dict[str, Any]:
    """A real layer-1 plan plus a hand-made timed trajectory between its configurations."""
    from forceplan.planner.sequence import plan_stable_sequence
    from forceplan.planner.task import task_from_dict

    seq, problem = plan_stable_sequence(task_from_dict(TASK), "greedy", 0, samples=200)
    p = plan_dict(problem, seq, "greedy", 0)
    c0, c1 = p["configurations"][0], p["configurations"][-1]
    wp = [
        {
            "joint_positions": dict(c["joint_positions"]),
            "object_pose": list(c["object_pose"]),
            "t": t,
        }
        for c, t in ((c0, 0.0), (c0, 0.5), (c1, 1.0))
    ]
    p["start"] = dict(c0["joint_positions"])
    p["trajectories"] = [
        {
            "from": 1,
            "to": len(p["configurations"]),
            "duration_s": 1.0,
            "segments": [
                {
                    "holding": "left",
                    "grasps": {"left": copy.deepcopy(c0["grasps"]["left"])},
                    "free_grasps": {"right": [copy.deepcopy(c1["grasps"]["right"])]},
                    "waypoints": wp,
                },
                {"holding": "none", "grasps": {}, "waypoints": [copy.deepcopy(wp[-1])]},
            ],
        }
    ]
    return p


def write(tmp_path, d: Any, name: str = "plan.json"):
    p = tmp_path / name
    p.write_text(json.dumps(d) if not isinstance(d, str) else d)
    return p


def refused(path, field: str) -> TaskFileError:
    with pytest.raises(TaskFileError) as e:
        load_plan(path)
    msg = str(e.value)
    assert e.value.field == field, msg
    assert msg.startswith(f"{path}: field '{field}': ")
    assert len(msg.encode()) < 2000 and len(msg) - len(str(path)) < 300, msg
    return e.value


def setpath(d: Any, path: tuple, value: Any) -> None:
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def field_name(path: tuple) -> str:
    out = ""
    for k in path:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else k)
    return out


NUMERIC = [
    ("configurations", 0, "forces", 0),
    ("configurations", 0, "object_pose", 0),
    ("configurations", 0, "object_pose", 6),
    ("configurations", 0, "grasps", "left", "pose_in_object", 3),
    ("configurations", 0, "grasps", "right", "pose_in_object", 0),
    ("configurations", 0, "joint_positions", "left_s0"),
    ("configurations", -1, "joint_positions", "right_w2"),
    ("gripper_moves",),
    ("seed",),
    ("timing_s", "connect"),
    ("start", "left_e1"),
    ("trajectories", 0, "from"),
    ("trajectories", 0, "to"),
    ("trajectories", 0, "duration_s"),
    ("trajectories", 0, "segments", 0, "grasps", "left", "pose_in_object", 2),
    ("trajectories", 0, "segments", 0, "free_grasps", "right", 0, "pose_in_object", 5),
    ("trajectories", 0, "segments", 0, "waypoints", 1, "joint_positions", "left_e1"),
    ("trajectories", 0, "segments", 0, "waypoints", 1, "object_pose", 1),
    ("trajectories", 0, "segments", 0, "waypoints", 2, "t"),
    ("trajectories", 0, "segments", 1, "waypoints", 0, "object_pose", 4),
    ("task", "pose", 0),
    ("task", "forces", 1, "force", 2),
    ("task", "forces", 0, "point", 0),
    ("task", "object", "mass"),
]


def test_valid_plan_loads(tmp_path, plan):
    loaded = load_plan(write(tmp_path, plan))
    assert isinstance(loaded, Plan) and loaded.to_dict() == plan
    plan = copy.deepcopy(plan)
    del plan["trajectories"][0]["segments"][0]["waypoints"][0]["t"]  # t is optional
    bare = {k: v for k, v in plan.items() if k not in ("trajectories", "start", "timing_s")}
    got = load_plan(write(tmp_path, bare))
    assert got.to_dict()["configurations"] == plan["configurations"]
    assert got.trajectories is None and got.start is None and got.timing_s is None


@pytest.mark.parametrize("bad", [math.nan, None, "0.1", True, [0.1, 0.2], {"x": 1}])
@pytest.mark.parametrize("where", NUMERIC, ids=field_name)
def test_bad_number_anywhere_is_named(tmp_path, plan, where, bad):
    d = copy.deepcopy(plan)
    where = tuple(len(d["configurations"]) - 1 if k == -1 else k for k in where)
    setpath(d, where, bad)
    refused(write(tmp_path, d), field_name(where))


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.update(format="forceplan.plan/2"), "format"),
        (lambda d: d.update(planner=["greedy"]), "planner"),
        (lambda d: d.update(planner="g" * 10_000), "planner"),
        (lambda d: d.update(seed=-1), "seed"),
        (lambda d: d.update(gripper_moves=-2), "gripper_moves"),
        (lambda d: d.pop("gripper_moves"), "gripper_moves"),
        (lambda d: d.update(task=[1]), "task"),
        (lambda d: d["task"].update(name=["x"]), "task.name"),
        (lambda d: d["task"]["object"].update(size=[100.0, 1.0, 0.02]), "task.object.size[0]"),
        (lambda d: d.update(configurations=[]), "configurations"),
        (lambda d: d.update(configurations={"0": {}}), "configurations"),
        (lambda d: d["configurations"].append("x" * 100_000), "configurations[2]"),
        (lambda d: d["configurations"][0].pop("grasps"), "configurations[0].grasps"),
        (lambda d: d["configurations"][0].update(forces=[5]), "configurations[0].forces[0]"),
        (lambda d: d["configurations"][0].update(forces=3), "configurations[0].forces"),
        (
            lambda d: d["configurations"][0].update(object_pose=[0.6, 0, 0.1, 0, 0, 0]),
            "configurations[0].object_pose",
        ),
        (
            lambda d: d["configurations"][0].update(object_pose=[0.6, 0, 0.1, 0, 0, 0.1, 1]),
            "configurations[0].object_pose",
        ),
        (
            lambda d: d["configurations"][0].update(object_pose=[1e6, 0, 0.1, 0, 0, 0, 1]),
            "configurations[0].object_pose",
        ),
        (
            lambda d: d["configurations"][0]["grasps"]["left"].update(
                pose_in_object=[0, 0, 0, 0, 0, 0, 2]
            ),
            "configurations[0].grasps.left.pose_in_object",
        ),
        (
            lambda d: d["configurations"][0]["grasps"].pop("right"),
            "configurations[0].grasps.right",
        ),
        (
            lambda d: d["configurations"][0]["grasps"].update(middle={}),
            "configurations[0].grasps.middle",
        ),
        (
            lambda d: d["configurations"][0]["joint_positions"].pop("left_s0"),
            "configurations[0].joint_positions.left_s0",
        ),
        (
            lambda d: d["configurations"][0]["joint_positions"].update(head_pan=0.0),
            "configurations[0].joint_positions.head_pan",
        ),
        (lambda d: d.update(trajectories={"a": 1}), "trajectories"),
        (lambda d: d.update(trajectories=None), "trajectories"),
        (lambda d: d["trajectories"].append(7), "trajectories[1]"),
        (lambda d: d["trajectories"][0].update(to=None), "trajectories[0].to"),
        (lambda d: d["trajectories"][0].update(to=2.0), "trajectories[0].to"),
        (lambda d: d["trajectories"][0].update({"from": -1}), "trajectories[0].from"),
        (lambda d: d["trajectories"][0].pop("segments"), "trajectories[0].segments"),
        (
            lambda d: d["trajectories"][0]["segments"][0].update(holding="middle"),
            "trajectories[0].segments[0].holding",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0].update(holding=["left"]),
            "trajectories[0].segments[0].holding",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0].update(waypoints={}),
            "trajectories[0].segments[0].waypoints",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0].update(grasps=[]),
            "trajectories[0].segments[0].grasps",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0].update(free_grasps={"right": {}}),
            "trajectories[0].segments[0].free_grasps.right",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0]["waypoints"][1].pop("object_pose"),
            "trajectories[0].segments[0].waypoints[1].object_pose",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0]["waypoints"][1].update(t=2.0),
            "trajectories[0].segments[0].waypoints[2].t",
        ),
        (
            lambda d: d["trajectories"][0]["segments"][0]["waypoints"][1]["joint_positions"].pop(
                "right_s1"
            ),
            "trajectories[0].segments[0].waypoints[1].joint_positions.right_s1",
        ),
        (lambda d: d["start"].update(left_s9=0.0), "start.left_s9"),
        (lambda d: d.update(timing_s={"connect": -1.0}), "timing_s.connect"),
    ],
)
def test_malformed_structure_is_named(tmp_path, plan, mutate, field):
    d = copy.deepcopy(plan)
    mutate(d)
    refused(write(tmp_path, d), field)


def test_claims_still_load_for_verify(tmp_path, plan):
    # claims, not format errors: `forceplan verify` reports them (exit 1)
    d = copy.deepcopy(plan)
    d["configurations"][0]["joint_positions"]["right_s0"] = 5.0  # beyond the joint limit
    d["trajectories"][0]["to"] = 99  # outside the chain
    d["trajectories"][0]["segments"][0]["holding"] = "both"  # no right grasp given
    assert load_plan(write(tmp_path, d)).to_dict() == d


def test_file_level_refusals(tmp_path, plan, monkeypatch):
    refused(tmp_path / "missing.json", "<file>")
    refused(tmp_path, "<file>")
    refused(write(tmp_path, "[1, 2]"), "<root>")
    refused(write(tmp_path, '{"format": '), "<file>")
    refused(write(tmp_path, "[" * 100_000 + "]" * 100_000), "<file>")
    text = json.dumps(plan)
    refused(write(tmp_path, text[:-1] + ', "seed": 1}'), "seed")  # a duplicate key
    p = tmp_path / "nul.json"
    p.write_bytes(text.encode() + b"\0")
    refused(p, "<file>")
    p.write_bytes(b"\xff" + text.encode())
    refused(p, "<file>")

    import forceplan.planner.config as cfg

    d = cfg.load_defaults()
    small = dataclasses.replace(d, limits=dataclasses.replace(d.limits, plan_file_bytes=1000))
    monkeypatch.setattr(cfg, "load_defaults", lambda *a: small)
    e = refused(write(tmp_path, plan), "<file>")
    assert "over the limit" in e.reason
