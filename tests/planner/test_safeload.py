"""The safe file reader: limits before parsing, no YAML aliases, no duplicate keys, no NaN."""

from __future__ import annotations

import os
import time

import pytest

from forceplan.planner import safeload
from forceplan.planner.errors import TaskFileError


def refused(fn, *args, field: str | None = None, match: str | None = None) -> TaskFileError:
    """Call fn(*args), expect a short TaskFileError naming ``field``; return it."""
    with pytest.raises(TaskFileError) as e:
        fn(*args)
    msg = str(e.value)
    assert len(msg.encode()) < 2000 and len(msg) < 400, msg
    if field is not None:
        assert e.value.field == field, msg
    if match is not None:
        assert match in msg, msg
    return e.value


@pytest.fixture(params=safeload.LOADERS, ids=lambda c: c.__name__)
def yaml_loads(request):
    return lambda text, path="t.yaml": safeload.loads_yaml(text, path, 64, loader=request.param)


def test_file_checks(tmp_path):
    refused(safeload.read_text, tmp_path / "missing", 100, field="<file>", match="no such file")
    refused(safeload.read_text, tmp_path, 100, field="<file>", match="directory")
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    refused(safeload.read_text, fifo, 100, field="<file>", match="not a regular file")
    assert time.perf_counter() - t0 < 1.0  # never opened for a blocking read
    refused(safeload.read_text, "/dev/zero", 100, match="not a regular file")
    big = tmp_path / "big.yaml"
    big.write_text("x" * 101)
    refused(safeload.read_text, big, 100, field="<file>", match="over the limit")
    assert safeload.read_text(big, 101) == "x" * 101


def test_text_checks(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_bytes(b"forces: []\n\x00\x00")
    refused(safeload.read_text, p, 1000, field="<file>", match="NUL byte on line 2")
    p.write_bytes(b"name: \xff\xfe\xfa\n")
    refused(safeload.read_text, p, 1000, field="<file>", match="not UTF-8")
    p.write_bytes("name: 'é'\n".encode("utf-16"))
    refused(safeload.read_text, p, 1000, field="<file>")
    p.write_bytes(b"\xef\xbb\xbfname: x\n")  # a byte-order mark is fine
    assert safeload.read_text(p, 1000) == "name: x\n"


def test_deep_json_is_refused_quickly():
    t0 = time.perf_counter()
    refused(safeload.loads_json, "[" * 100_000 + "]" * 100_000, "t.json", 64, match="deeper")
    refused(safeload.loads_json, '{"a":' * 100_000 + "1" + "}" * 100_000, "t.json", 64)
    assert time.perf_counter() - t0 < 1.0
    # brackets inside strings do not count
    assert safeload.loads_json('{"a": "' + "[" * 1000 + '"}', "t.json", 4) == {"a": "[" * 1000}
    assert safeload.json_depth('[[{"a": [1, "]]]"]}]]') == 4
    # escaped quotes with no closing quote: still linear
    t0 = time.perf_counter()
    assert safeload.json_depth("[" + '"\\' * 500_000) == 1
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize(
    "text",
    [
        "[" * 100_000 + "]" * 100_000,
        "a: " + "{b: " * 100_000 + "1" + "}" * 100_000,
        "- " * 50_000 + "1\n",
        "".join("  " * i + "k:\n" for i in range(300)),
    ],
    ids=["flow-seq", "flow-map", "block-seq", "indent"],
)
def test_deep_yaml_is_refused_quickly(yaml_loads, text):
    t0 = time.perf_counter()
    refused(yaml_loads, text, field="<file>", match="deeper than 64")
    assert time.perf_counter() - t0 < 2.0


BOMB = "".join(
    [
        'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n',
        "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n",
        "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n",
        "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n",
        "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n",
    ]
)


def test_yaml_anchors_and_aliases_are_refused(yaml_loads):
    t0 = time.perf_counter()
    refused(yaml_loads, BOMB, field="a", match="anchor")
    assert time.perf_counter() - t0 < 0.5
    refused(yaml_loads, "pose: &p [1, 2]\n", field="pose", match="line 1")
    refused(yaml_loads, "x: 1\ncategory: *p\n", field="category", match="alias")
    refused(yaml_loads, "forces:\n  - &f {kind: drill}\n", field="forces[0]", match="line 2")


def test_yaml_tags_and_duplicates(yaml_loads):
    refused(yaml_loads, "pose: !!python/object/apply:os.system [ls]\n", field="pose", match="tag")
    refused(yaml_loads, "pose: !custom [1]\n", field="pose", match="tag")
    assert yaml_loads("name: !!str 12\n") == {"name": "12"}
    refused(yaml_loads, "forces: []\npose: 1\nforces: [1]\n", field="forces", match="line 3")
    refused(
        yaml_loads,
        "forces:\n  - {kind: drill, point: [0, 0, 0], kind: cut}\n",
        field="forces[0].kind",
        match="duplicate key",
    )


def test_yaml_numbers_and_errors(yaml_loads):
    assert yaml_loads("f: [1e3, -1.5E-2, +2e+1, 1.0]\n") == {"f": [1000.0, -0.015, 20.0, 1.0]}
    assert yaml_loads("name: 1e3x\n") == {"name": "1e3x"}
    refused(yaml_loads, "forces: [1, 2", field="<file>", match="not valid YAML")
    refused(yaml_loads, "a: 1\n---\nb: 2\n", field="<file>", match="not valid YAML")
    refused(yaml_loads, "name: a\x07b\n", field="<file>", match="#x0007")
    refused(yaml_loads, "pose: [" + "9" * 5000 + "]\n", field="<file>", match="not valid YAML")
    refused(yaml_loads, "name: 2018-13-45\n", field="<file>", match="not valid YAML")


def test_json_duplicates_and_constants():
    refused(
        safeload.loads_json,
        '{"forces": [{"kind": "drill", "kind": "cut"}]}',
        "t.json",
        64,
        field="forces[0].kind",
        match="duplicate key",
    )
    # the outer duplicate discards the inner one's dict: the outer is named
    refused(safeload.loads_json, '{"a": {"b": 1, "b": 2}, "a": 3}', "t.json", 64, field="a")
    for lit in ("NaN", "Infinity", "-Infinity"):
        refused(
            safeload.loads_json,
            '{"pose": [0, 1, {"x": [2, ' + lit + "]}]}",
            "t.json",
            64,
            field="pose[2].x[1]",
            match=lit,
        )
    refused(safeload.loads_json, "NaN", "t.json", 64, field="<root>")
    refused(safeload.loads_json, '{"a": 1', "t.json", 64, field="<file>", match="not valid JSON")
    refused(safeload.loads_json, "[" + "9" * 5000 + "]", "t.json", 64, field="<file>")


def test_short_is_bounded():
    huge = {"k" * 10_000: ["v" * 10_000] * 10_000}
    assert len(safeload.short(huge)) <= 80
    assert len(safeload.short("x" * 10**6, 50)) <= 50
    assert safeload.short([1, 2]) == "[1, 2]"


def test_load_data_by_suffix(tmp_path):
    (tmp_path / "a.json").write_text('{"x": [1, 2]}')
    (tmp_path / "a.yaml").write_text("x: [1, 2]\n")
    assert safeload.load_data(tmp_path / "a.json", 100) == {"x": [1, 2]}
    assert safeload.load_data(tmp_path / "a.yaml", 100) == {"x": [1, 2]}


def test_deep_field_paths_are_capped(yaml_loads):
    key = "k" * 40
    doc = f'{{"{key}": ' * 60 + '{"a": NaN}' + "}" * 60
    e = refused(safeload.loads_json, doc, "t.json", 64)
    assert e.field.endswith(".a") and len(e.field) <= 200
    ydoc = "".join(" " * i + f"{key}{i}:\n" for i in range(60)) + " " * 60 + "a: &x 1\n"
    e = refused(yaml_loads, ydoc)
    assert e.field.endswith(".a") and len(e.field) <= 200
