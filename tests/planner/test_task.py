"""Task files: every malformed file is refused naming the file and the field."""

from __future__ import annotations

import json

import pytest

from forceplan.planner.errors import TaskFileError
from forceplan.planner.task import load_task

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
        (lambda d: d.update(pose="automatic"), "pose"),
        (lambda d: d.update(pose="auto", pose_region=[0, 1]), "pose_region"),
        (lambda d: d.update(pose_region={"yaw_deg": [20, -20]}), "pose_region.yaw_deg"),
        (lambda d: d.update(pose_region={"tilt_deg": [-100, 0]}), "pose_region.tilt_deg"),
        (lambda d: d.update(pose_region={"size": 1}), "pose_region.size"),
        (
            lambda d: d.update(pose_region={"position_min": [0.5, 0.0, "x"]}),
            "pose_region.position_min[2]",
        ),
        (
            lambda d: d.update(
                pose_region={"position_min": [0.9, 0, 0], "position_max": [0.5, 0, 0]}
            ),
            "pose_region.position_min[0]",
        ),
        (
            lambda d: d.update(pose_region={"position_max": [0.5, 0, 9.0]}),
            "pose_region.position_max[2]",
        ),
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


def test_pose_auto_and_a_partial_region_load_with_the_defaults(tmp_path):
    from forceplan.planner.config import load_defaults

    d = json.loads(json.dumps(GOOD))
    d.update(pose="auto", pose_region={"tilt_deg": [0, 0]})
    t = load_task(write(tmp_path, d))
    r = load_defaults().pose_region
    assert t.pose_auto and t.pose_region.tilt_deg == (0.0, 0.0)
    assert t.pose_region.position_min == r.position_min and t.pose_region.yaw_deg == r.yaw_deg
    assert t.to_dict()["pose"] == "auto" and t.to_dict()["pose_region"]["tilt_deg"] == [0, 0]
    with pytest.raises(ValueError, match="auto"):
        t.wrenches()


def test_unreadable_and_bad_yaml(tmp_path):
    with pytest.raises(TaskFileError, match="cannot read"):
        load_task(tmp_path / "missing.yaml")
    with pytest.raises(TaskFileError, match="not valid YAML"):
        load_task(write(tmp_path, "forces: [1, 2", "bad.yaml"))


def short_error(p, field: str) -> TaskFileError:
    """load_task(p) fails naming ``field``, with a short message; returns the error."""
    with pytest.raises(TaskFileError) as e:
        load_task(p)
    msg = str(e.value)
    assert e.value.field == field, msg
    assert str(p) in msg
    assert len(msg.encode()) < 2000 and len(msg) - len(str(p)) < 300, msg
    return e.value


def good() -> dict:
    return json.loads(json.dumps(GOOD))


BIG = "x" * 100_000


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d["object"].update(size=[100.0, 100.0, 0.02]), "object.size[0]"),
        (lambda d: d["object"].update(size=[0.6, 0.01, 0.02]), "object.size[1]"),
        (lambda d: d["object"].update(size=[0.6, 0.4, 0.5]), "object.size[2]"),
        (lambda d: d["object"].update(size=[0.6, 0.4, 1e-5]), "object.size[2]"),
        (lambda d: d["object"].update(shape="disc", size=[50.0, 0.02]), "object.size[0]"),
        (lambda d: d["object"].update(shape="disc", size=[0.25, 0.3]), "object.size[1]"),
        (lambda d: d["object"].update(mass=1000.0), "object.mass"),
        (lambda d: d["object"].update(mass=0), "object.mass"),
        (lambda d: d["object"].update(mass="heavy"), "object.mass"),
        (lambda d: d["object"].update(com=[0.0, 0.0, 0.5]), "object.com"),
        (lambda d: d["object"].update(size=[BIG]), "object.size"),
        (lambda d: d["object"].update({7: 1}), "object.7"),
        (lambda d: d["forces"][0].update(force=[0, 0, -1e6]), "forces[0].force"),
        (lambda d: d["forces"][0].update(torque=[0, 1e4, 0]), "forces[0].torque"),
        (lambda d: d["forces"][0].update(force=[0, 0, True]), "forces[0].force[2]"),
        (lambda d: d["forces"][0].update(kind=[BIG]), "forces[0].kind"),
        (lambda d: d["forces"][0].update(point=BIG), "forces[0].point"),
        (lambda d: d.update(forces=d["forces"] * 5001), "forces"),
        (lambda d: d.update(forces=[]), "forces"),
        (lambda d: d.update(forces=[BIG]), "forces[0]"),
        (lambda d: d.update(pose=[1e9, 0, 0.1, 0, 0, 0, 1]), "pose[0]"),
        (lambda d: d.update(pose=[0.6, 0, -4.0, 0, 0, 0, 1]), "pose[2]"),
        (lambda d: d.update(pose=[0.6, 0, 0.1, 0, 0, 0, 1e300]), "pose"),
        (lambda d: d.update(start={"left_s0": 10.0}), "start.left_s0"),
        (lambda d: d.update(start={"right_e1": -1.0}), "start.right_e1"),
        (lambda d: d.update(start={"left_w0": "0.1"}), "start.left_w0"),
        (lambda d: d.update(start=[0.0] * 14), "start"),
        (lambda d: d.update(name=["a", "b"]), "name"),
        (lambda d: d.update(name=12), "name"),
        (lambda d: d.update(name=BIG), "name"),
        (lambda d: d.update(category=["random-drilling"]), "category"),
        (lambda d: d.update(category="hammering"), "category"),
        (lambda d: d.update(category=""), "category"),
        (lambda d: d.update(category=BIG), "category"),
        (lambda d: d.update({BIG: 1}), "x" * 37 + "..."),
    ],
)
def test_implausible_fields_are_named(tmp_path, mutate, field):
    d = good()
    mutate(d)
    short_error(write(tmp_path, d), field)


def test_plausible_extremes_load(tmp_path):
    d = good()
    d["object"] = {"shape": "box", "size": [2.0, 2.0, 0.04], "mass": 20.0}
    d["forces"][0]["force"] = [0, 0, -1000.0]
    d["start"] = {"left_s0": 1.7, "right_s0": -1.7}
    d["name"] = "n" * 200
    d["category"] = "drilling-cutting"
    t = load_task(write(tmp_path, d))
    assert t.name == "n" * 200 and t.category == "drilling-cutting" and t.start["left_s0"] == 1.7


def test_huge_board_is_refused_before_any_work(tmp_path):
    import time

    d = good()
    d["object"]["size"] = [100.0, 100.0, 0.02]
    t0 = time.perf_counter()
    short_error(write(tmp_path, d), "object.size[0]")
    assert time.perf_counter() - t0 < 0.5


@pytest.mark.parametrize(
    "name, content, field, match",
    [
        ("big.yaml", "forces: []\n#" + "x" * 1_100_000 + "\n", "<file>", "over the limit"),
        ("nul.yaml", "forces: []\n\0\n", "<file>", "NUL"),
        ("utf.yaml", b"name: \xc3\x28\n", "<file>", "not UTF-8"),
        ("deep.json", "[" * 100_000 + "]" * 100_000, "<file>", "deeper"),
        ("deep.yaml", "forces: " + "[" * 100_000 + "]" * 100_000, "<file>", "deeper"),
        (
            "nan.json",
            '{"forces": [{"kind": "drill", "point": [0, 0, NaN]}]}',
            "forces[0].point[2]",
            "NaN",
        ),
        ("dup.json", '{"pose": [0.6, 0, 0.1, 0, 0, 0, 1], "pose": null}', "pose", "duplicate"),
        ("dup.yaml", "forces: []\nforces: []\n", "forces", "duplicate key (line 2)"),
        ("alias.yaml", "pose: &p [0.6, 0, 0.1, 0, 0, 0, 1]\nforces: *p\n", "pose", "anchor"),
        ("tag.yaml", "pose: !!python/tuple [0.6, 0, 0.1, 0, 0, 0, 1]\n", "pose", "tag"),
        ("bad.yaml", "forces: [1, 2", "<file>", "not valid YAML"),
        ("bad.json", '{"forces": [1, 2', "<file>", "not valid JSON"),
    ],
)
def test_hostile_files_are_refused(tmp_path, name, content, field, match):
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    e = short_error(p, field)
    assert match in e.reason


def test_alias_bomb_is_refused_quickly(tmp_path):
    import time

    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, cur in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 9) + "]")
    p = tmp_path / "bomb.yaml"
    p.write_text("\n".join(lines) + "\ncategory: *i\n")
    t0 = time.perf_counter()
    short_error(p, "a")
    assert time.perf_counter() - t0 < 0.5


def test_directory_and_fifo(tmp_path):
    import os

    short_error(tmp_path, "<file>")
    os.mkfifo(tmp_path / "f.yaml")
    e = short_error(tmp_path / "f.yaml", "<file>")
    assert "regular file" in e.reason


def test_yaml_exponent_floats_are_numbers(tmp_path):
    t = load_task(
        write(
            tmp_path,
            "forces:\n  - {kind: drill, point: [1e-1, 5e-2, 1e-2], force: [0, 0, -1.2e1]}\n",
            "e.yaml",
        )
    )
    assert t.forces[0].point == (0.1, 0.05, 0.01) and t.forces[0].force[2] == -12.0


def test_shipped_and_generated_tasks_still_load(tmp_path):
    import dataclasses

    import yaml

    from forceplan.planner.config import configs_dir
    from forceplan.planner.taskgen import CATEGORIES, generate_tasks

    shipped = sorted((configs_dir() / "tasks").glob("*.yaml"))
    assert shipped
    for p in shipped:
        load_task(p)
    for cat in CATEGORIES:
        for mass in ("light", "heavy"):
            for t in generate_tasks(cat, 3, 0, mass=mass):
                p = tmp_path / f"{t.name}-{mass}.yaml"
                p.write_text(yaml.safe_dump(t.to_dict(), sort_keys=False))
                back = load_task(p)
                assert dataclasses.replace(back, name=t.name) == t
                assert back.category == cat
