"""Task files: every malformed file is refused naming the file and the field."""

from __future__ import annotations

import json

import pytest

from planner.errors import TaskFileError
from planner.task import load_task

GOOD = {
    "object": {"shape": "box", "size": [0.6, 0.4, 0.02], "mass": 0.1, "com": [0, 0, 0]},
    "pose": [0.62, 0.0, 0.15, 0, 0, 0, 1],
    "start": None,
    "forces": [
        {"kind": "drill", "point": [0.1, 0.05, 0.01], "force": [0, 0, -12.0]},
        {"kind": "cut", "point": [-0.1, 0.0, 0.01], "force": [40.0, 0, 0]},
    ],
}


def write(tmp_path, d, name="t.json"):
    p = tmp_path / name
    p.write_text(json.dumps(d) if name.endswith(".json") else d)
    return p


def test_good_task_loads(tmp_path):
    t = load_task(write(tmp_path, GOOD))
    assert len(t.forces) == 2 and t.board.mass == 0.1
    assert t.wrenches().shape == (2, 6)


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.pop("forces"), "forces"),
        (lambda d: d["forces"][0].pop("point"), "forces[0].point"),
        (lambda d: d["forces"][1].update(point=[0.1, 0.2]), "forces[1].point"),
        (lambda d: d["forces"][0].update(force=[0, 0, float("nan")]), "forces[0].force[2]"),
        (lambda d: d["forces"][0].update(point=[0.5, 0.0, 0.01]), "forces[0].point"),
        (lambda d: d.update(pose=[0.6, 0, 0.1, 0, 0, 0.1, 1]), "pose"),
        (lambda d: d["object"].update(shape="triangle"), "object.shape"),
        (lambda d: d["forces"][0].update(kind="hammer"), "forces[0].kind"),
        (lambda d: d["object"].update(mass=-1), "object.mass"),
        (lambda d: d.update(start={"left_s9": 0.0}), "start.left_s9"),
    ],
)
def test_malformed_fields_are_named(tmp_path, mutate, field):
    d = json.loads(json.dumps(GOOD))
    mutate(d)
    p = write(tmp_path, d)
    with pytest.raises(TaskFileError) as e:
        load_task(p)
    assert e.value.field == field
    assert str(p) in str(e.value)


def test_unreadable_and_bad_yaml(tmp_path):
    with pytest.raises(TaskFileError, match="cannot read"):
        load_task(tmp_path / "missing.yaml")
    with pytest.raises(TaskFileError, match="not valid YAML"):
        load_task(write(tmp_path, "forces: [1, 2", "bad.yaml"))
