"""Hostile input against the command line: never a traceback, never a wrong plan accepted,
never an input modified, never a partial file left behind.

Property-based (``hypothesis``): valid task and plan files are mutated at a random place
with a random hostile value; the command must either succeed with a plan that verifies,
or refuse with one short message and a non-zero exit, leaving the folder as it was.
"""

from __future__ import annotations

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from forceplan.cli import main

ROOT = Path(__file__).resolve().parents[1]
TASK = ROOT / "configs" / "tasks" / "drilling-cutting.yaml"
GOLDEN_L1 = ROOT / "tests" / "fixtures" / "golden" / "layer1-drilling-cutting.json"

#: Values that do not belong where a number, list or mapping is expected.
HOSTILE = st.sampled_from(
    [
        None,
        float("nan"),
        float("inf"),
        -float("inf"),
        "x" * 5000,
        "1.0",
        True,
        [],
        [1, 2],
        {},
        {"a": 1},
        -1,
        0,
        1e308,
        -1e308,
        10**40,
        100.0,
        -100.0,
        [
            [
                [
                    [
                        [
                            [
                                [
                                    [
                                        [
                                            [
                                                [
                                                    [
                                                        [
                                                            [
                                                                [
                                                                    [
                                                                        [
                                                                            [
                                                                                [
                                                                                    [
                                                                                        [
                                                                                            [
                                                                                                [
                                                                                                    [
                                                                                                        [
                                                                                                            [
                                                                                                                [
                                                                                                                    [
                                                                                                                        [
                                                                                                                            [
                                                                                                                                [
                                                                                                                                    [
                                                                                                                                        [
                                                                                                                                            [
                                                                                                                                                [
                                                                                                                                                    [
                                                                                                                                                        [
                                                                                                                                                            [
                                                                                                                                                                [
                                                                                                                                                                    [
                                                                                                                                                                        [
                                                                                                                                                                            [
                                                                                                                                                                                [
                                                                                                                                                                                    [
                                                                                                                                                                                        [
                                                                                                                                                                                            [
                                                                                                                                                                                                [
                                                                                                                                                                                                    [
                                                                                                                                                                                                        [
                                                                                                                                                                                                            [
                                                                                                                                                                                                                [
                                                                                                                                                                                                                    [
                                                                                                                                                                                                                        [
                                                                                                                                                                                                                            [
                                                                                                                                                                                                                                [
                                                                                                                                                                                                                                    [
                                                                                                                                                                                                                                        [
                                                                                                                                                                                                                                            [
                                                                                                                                                                                                                                                [
                                                                                                                                                                                                                                                    [
                                                                                                                                                                                                                                                        [
                                                                                                                                                                                                                                                            [
                                                                                                                                                                                                                                                                [
                                                                                                                                                                                                                                                                    [
                                                                                                                                                                                                                                                                        [
                                                                                                                                                                                                                                                                            [
                                                                                                                                                                                                                                                                                [
                                                                                                                                                                                                                                                                                    [
                                                                                                                                                                                                                                                                                        [
                                                                                                                                                                                                                                                                                            [
                                                                                                                                                                                                                                                                                                [
                                                                                                                                                                                                                                                                                                    [
                                                                                                                                                                                                                                                                                                        1
                                                                                                                                                                                                                                                                                                    ]
                                                                                                                                                                                                                                                                                                ]
                                                                                                                                                                                                                                                                                            ]
                                                                                                                                                                                                                                                                                        ]
                                                                                                                                                                                                                                                                                    ]
                                                                                                                                                                                                                                                                                ]
                                                                                                                                                                                                                                                                            ]
                                                                                                                                                                                                                                                                        ]
                                                                                                                                                                                                                                                                    ]
                                                                                                                                                                                                                                                                ]
                                                                                                                                                                                                                                                            ]
                                                                                                                                                                                                                                                        ]
                                                                                                                                                                                                                                                    ]
                                                                                                                                                                                                                                                ]
                                                                                                                                                                                                                                            ]
                                                                                                                                                                                                                                        ]
                                                                                                                                                                                                                                    ]
                                                                                                                                                                                                                                ]
                                                                                                                                                                                                                            ]
                                                                                                                                                                                                                        ]
                                                                                                                                                                                                                    ]
                                                                                                                                                                                                                ]
                                                                                                                                                                                                            ]
                                                                                                                                                                                                        ]
                                                                                                                                                                                                    ]
                                                                                                                                                                                                ]
                                                                                                                                                                                            ]
                                                                                                                                                                                        ]
                                                                                                                                                                                    ]
                                                                                                                                                                                ]
                                                                                                                                                                            ]
                                                                                                                                                                        ]
                                                                                                                                                                    ]
                                                                                                                                                                ]
                                                                                                                                                            ]
                                                                                                                                                        ]
                                                                                                                                                    ]
                                                                                                                                                ]
                                                                                                                                            ]
                                                                                                                                        ]
                                                                                                                                    ]
                                                                                                                                ]
                                                                                                                            ]
                                                                                                                        ]
                                                                                                                    ]
                                                                                                                ]
                                                                                                            ]
                                                                                                        ]
                                                                                                    ]
                                                                                                ]
                                                                                            ]
                                                                                        ]
                                                                                    ]
                                                                                ]
                                                                            ]
                                                                        ]
                                                                    ]
                                                                ]
                                                            ]
                                                        ]
                                                    ]
                                                ]
                                            ]
                                        ]
                                    ]
                                ]
                            ]
                        ]
                    ]
                ]
            ]
        ],
    ]
)


def _paths(obj: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / indices) into a nested dict/list, leaves and inner nodes."""
    out = [prefix] if prefix else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out += _paths(v, (*prefix, i))
    return out


def _set(obj: Any, path: tuple, value: Any, delete: bool = False) -> Any:
    obj = copy.deepcopy(obj)
    cur = obj
    for k in path[:-1]:
        cur = cur[k]
    if delete:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return obj


@st.composite
def mutations(draw, base: Any):
    """A copy of ``base`` with one place replaced by a hostile value, deleted, or a key added."""
    paths = _paths(base)
    path = draw(st.sampled_from(paths))
    how = draw(st.sampled_from(["replace", "replace", "replace", "delete", "unknown-key"]))
    if how == "delete":
        return _set(base, path, None, delete=True)
    if how == "unknown-key":
        return {**copy.deepcopy(base), draw(st.sampled_from(["objekt", "", "pose "])): 1}
    return _set(base, path, draw(HOSTILE))


def _dump(d: Any, path: Path, fmt: str) -> None:
    if fmt == "json":
        # allow_nan: the tool must refuse NaN in JSON itself
        path.write_text(json.dumps(d, allow_nan=True))
    else:
        path.write_text(yaml.safe_dump(d, sort_keys=False, allow_unicode=True))


def _folder(p: Path) -> dict[str, bytes]:
    return {q.name: q.read_bytes() for q in sorted(p.iterdir()) if q.is_file()}


def _check_refusal(rc: int, err: str) -> None:
    assert rc != 70, f"internal error: {err[:500]}"
    assert "Traceback" not in err
    assert len(err.encode()) < 2000, f"message of {len(err.encode())} bytes"


TASK_BASE = yaml.safe_load(TASK.read_text())


@settings(
    max_examples=20,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(task=mutations(TASK_BASE), fmt=st.sampled_from(["yaml", "json"]))
def test_mutated_task_is_planned_and_verifies_or_refused_cleanly(
    tmp_path_factory, capsys, task, fmt
):
    d = tmp_path_factory.mktemp("hostile")
    src = d / f"task.{fmt}"
    _dump(task, src, fmt)
    before = _folder(d)
    out = d / "plan.json"
    rc = main(["plan", str(src), "--no-motion", "--samples", "300", "--out", str(out)])
    err = capsys.readouterr().err
    _check_refusal(rc, err)
    assert src.read_bytes() == before[src.name], "the input was modified"
    if rc == 0:
        assert main(["verify", str(out), "--task", str(src)]) == 0, "exit 0 with a bad plan"
        capsys.readouterr()
    else:
        assert rc == 2 and err.strip().count("\n") == 0, err
        assert _folder(d) == before, "files left behind"


PLAN_BASE = None


def _plan_base(tmp_path_factory) -> dict:
    """A valid layer-1 plan of the golden drilling-cutting case (planned once)."""
    global PLAN_BASE
    if PLAN_BASE is None:
        case = json.loads(GOLDEN_L1.read_text())
        d = tmp_path_factory.mktemp("base")
        (d / "t.json").write_text(json.dumps(case["task"]))
        assert (
            main(
                [
                    "plan",
                    str(d / "t.json"),
                    "--no-motion",
                    "--seed",
                    "3",
                    "--out",
                    str(d / "p.json"),
                ]
            )
            == 0
        )
        PLAN_BASE = json.loads((d / "p.json").read_text())
    return PLAN_BASE


@settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_mutated_plan_never_crashes_verify(tmp_path_factory, capsys, data):
    base = _plan_base(tmp_path_factory)
    capsys.readouterr()
    plan = data.draw(mutations(base))
    d = tmp_path_factory.mktemp("plan")
    p = d / "plan.json"
    p.write_text(json.dumps(plan, allow_nan=True))
    before = p.read_bytes()
    rc = main(["verify", str(p)])
    err = capsys.readouterr().err
    assert rc != 70 and "Traceback" not in err, err[:500]
    assert rc in (0, 1, 2)
    if rc == 2:
        assert len(err.encode()) < 2000
    assert p.read_bytes() == before


@settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    data=st.data(),
    delta=st.floats(0.05, 1.0).map(lambda x: x * (1 if x > 0.5 else -1)),
)
def test_a_moved_joint_is_always_rejected(tmp_path_factory, capsys, data, delta):
    """Any joint of any configuration moved by 0.05-1 rad: the gripper leaves its grasp."""
    plan = copy.deepcopy(_plan_base(tmp_path_factory))
    capsys.readouterr()
    ci = data.draw(st.integers(0, len(plan["configurations"]) - 1))
    jp = plan["configurations"][ci]["joint_positions"]
    name = data.draw(st.sampled_from(sorted(jp)))
    jp[name] += delta
    p = tmp_path_factory.mktemp("moved") / "plan.json"
    p.write_text(json.dumps(plan))
    assert main(["verify", str(p)]) == 1
    capsys.readouterr()


def test_a_force_dropped_consistently_is_caught_with_the_task(tmp_path, tmp_path_factory, capsys):
    plan = copy.deepcopy(_plan_base(tmp_path_factory))
    capsys.readouterr()
    case = json.loads(GOLDEN_L1.read_text())
    (tmp_path / "task.json").write_text(json.dumps(case["task"]))
    # drop the last force from the embedded task and from its configuration
    last = len(plan["task"]["forces"]) - 1
    plan["task"]["forces"].pop()
    for c in plan["configurations"]:
        c["forces"] = [f for f in c["forces"] if f != last]
    plan["configurations"] = [c for c in plan["configurations"] if c["forces"]]
    p = tmp_path / "dropped.json"
    p.write_text(json.dumps(plan))
    assert main(["verify", str(p), "--task", str(tmp_path / "task.json")]) == 1
    assert "force" in capsys.readouterr().err


HOSTILE_FILES = {
    "nul-bytes": b"pose: [0.6, 0, 0.1, 0, 0, 0, 1]\x00\nforces: []\n",
    "latin-1": "name: caf\xe9\n".encode("latin-1"),
    "deep-json": b"[" * 100_000 + b"]" * 100_000,
    "deep-yaml": b"a: " + b"[" * 100_000 + b"]" * 100_000,
    "alias-bomb": (
        b'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
        b"b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
        b"d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
        b"f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\ng: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\n"
        b"category: *g\n"
    ),
    "duplicate-key": b"pose: [0.6, 0, 0.1, 0, 0, 0, 1]\npose: [0.6, 0, 0.1, 0, 0, 0, 1]\n",
    "huge": b"name: " + b"x" * (60 * 2**20) + b"\n",
    "not-a-mapping": b"- 1\n- 2\n",
    "empty": b"",
}


@pytest.mark.parametrize("kind", sorted(HOSTILE_FILES))
def test_hostile_task_files_refused_fast_with_one_line(tmp_path, kind):
    src = tmp_path / ("task.json" if kind == "deep-json" else "task.yaml")
    src.write_bytes(HOSTILE_FILES[kind])
    t0 = time.perf_counter()
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "forceplan",
            "plan",
            str(src),
            "--no-motion",
            "--out",
            str(tmp_path / "p.json"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert time.perf_counter() - t0 < 30
    _check_refusal(r.returncode, r.stderr)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr[:500]
    assert str(src) in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [src.name]


PHYSICALLY_ABSURD = {
    "100 m board": (
        "object",
        {"shape": "box", "size": [100.0, 0.4, 0.02], "mass": 0.1},
        "object.size",
    ),
    "100 m thick": (
        "object",
        {"shape": "box", "size": [0.6, 0.4, 100.0], "mass": 0.1},
        "object.size",
    ),
    "mass 1e308": (
        "object",
        {"shape": "box", "size": [0.6, 0.4, 0.02], "mass": 1e308},
        "object.mass",
    ),
    "joint at 100 rad": ("start", {"left_s0": 100.0}, "start.left_s0"),
    "name is a list": ("name", [1, 2], "name"),
}


@pytest.mark.parametrize("case", sorted(PHYSICALLY_ABSURD))
def test_physically_absurd_values_refused_naming_the_field(tmp_path, capsys, case):
    key, value, field = PHYSICALLY_ABSURD[case]
    src = tmp_path / "task.yaml"
    src.write_text(yaml.safe_dump({**TASK_BASE, key: value}))
    t0 = time.perf_counter()
    rc = main(["plan", str(src), "--no-motion", "--out", str(tmp_path / "p.json")])
    err = capsys.readouterr().err
    assert rc == 2 and field in err, err
    assert time.perf_counter() - t0 < 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["task.yaml"]


@pytest.mark.parametrize(
    "argv",
    [
        ["plan", "--seed", "-1"],
        ["plan", "--samples", "0"],
        ["plan", "--time-limit", "0"],
        ["plan", "--time-limit", "-5"],
        ["plan", "--time-limit", "inf"],
        ["bench", "regrasps", "--tasks", "0", "--out", "OUT"],
        ["bench", "regrasps", "--jobs", "0", "--out", "OUT"],
        ["bench", "timing", "--tasks", "0", "--out", "OUT"],
        ["tasks", "random-drilling", "--count", "0", "--out", "OUT"],
        ["tasks", "random-drilling", "--count", "10000000000", "--out", "OUT"],
        ["evaluate", "--tasks", "-3", "--out", "OUT"],
        ["evaluate", "--first", "-1", "--out", "OUT"],
        ["evaluate", "--first", "10000", "--out", "OUT"],
    ],
    ids=lambda a: " ".join(a),
)
def test_bad_flags_refused_by_argparse(tmp_path, capsys, argv):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "error: argument" in err
    assert list(tmp_path.iterdir()) == []


def test_out_that_is_the_input_or_shares_its_picture_is_refused(tmp_path, capsys):
    src = tmp_path / "task.yaml"
    src.write_text(TASK.read_text())
    link = tmp_path / "link.yaml"
    link.symlink_to(src)
    hard = tmp_path / "hard.yaml"
    os.link(src, hard)
    for out in (src, link, hard, tmp_path / "task.png"):
        # task.png: its picture would be task.png; with the task named task.png, the input
        inp = src if out.suffix == ".yaml" else tmp_path / "task.png"
        if out.suffix == ".png":
            inp.write_text(TASK.read_text())
        rc = main(["plan", str(inp), "--no-motion", "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2 and "refusing to overwrite" in err, err
    assert src.read_text() == TASK.read_text()


def test_plan_and_its_picture_never_share_a_path(tmp_path, capsys):
    out = tmp_path / "P.png"
    assert main(["plan", str(TASK), "--no-motion", "--samples", "300", "--out", str(out)]) == 0
    capsys.readouterr()
    assert json.loads(out.read_text())["format"] == "forceplan.plan/1"
    assert (tmp_path / "P.plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("where", ["under-a-file", "a-folder", "proc"])
def test_unwritable_out_refused_before_planning(tmp_path, capsys, where):
    f = tmp_path / "file"
    f.write_text("x")
    out = {"under-a-file": f / "plan.json", "a-folder": tmp_path, "proc": Path("/proc/x.json")}
    t0 = time.perf_counter()
    rc = main(["plan", str(TASK), "--out", str(out[where])])
    err = capsys.readouterr().err
    assert rc == 2 and "--out" in err, err
    assert time.perf_counter() - t0 < 2, "refused only after planning"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_sigterm_ends_like_ctrl_c_without_partial_files(tmp_path):
    # a heavy random-drilling task, whose planning takes many seconds on any machine (a
    # light task can be done before a fixed sleep ends); the signal is sent once planning
    # has begun: at the planner's first log line
    from forceplan.planner.taskgen import generate_tasks

    task = generate_tasks("random-drilling", 57, 400, mass="heavy")[56]
    src = tmp_path / "t.json"
    src.write_text(json.dumps(task.to_dict()))
    env = {**os.environ, "FORCEPLAN_CACHE": str(tmp_path / "cache")}  # cold: planning is slow
    out = tmp_path / "o"
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "forceplan",
            "-v",
            "plan",
            str(src),
            "--out",
            str(out / "plan.json"),
        ],
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    seen = []
    for line in p.stderr:
        seen.append(line)
        if "forceplan.planner" in line:
            break
    p.send_signal(signal.SIGTERM)
    err = "".join(seen) + p.communicate(timeout=60)[1]
    assert p.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    assert not out.exists()


def test_no_nan_constant_survives_a_json_task(tmp_path, capsys):
    d = copy.deepcopy(TASK_BASE)
    d["forces"][0]["force"][2] = math.nan
    src = tmp_path / "t.json"
    src.write_text(json.dumps(d))
    assert main(["plan", str(src), "--no-motion", "--out", str(tmp_path / "p.json")]) == 2
    assert "forces[0].force" in capsys.readouterr().err


@pytest.mark.parametrize("value", [10**30, 1e308, -1e308, "x", None, [], True])
@pytest.mark.parametrize(
    "where",
    [
        ("configurations", 0, "joint_positions", "left_e1"),
        ("configurations", 0, "grasps", "right", "pose_in_object", 2),
        ("trajectories", 0, "segments", 0, "waypoints", 1, "joint_positions", "left_e0"),
        ("trajectories", 0, "segments", 0, "waypoints", 1, "t"),
    ],
)
def test_hostile_number_in_a_timed_motion_plan_is_refused_not_crashed(
    timed_golden_plan, tmp_path, capsys, where, value
):
    # huge ints do not fit a float array, huge floats make interpolation endless: each is
    # a clean refusal (exit 1 or 2), never an internal error
    plan = json.loads(timed_golden_plan.read_text())
    cur = plan
    for k in where[:-1]:
        cur = cur[k]
    cur[where[-1]] = value
    p = tmp_path / "plan.json"
    p.write_text(json.dumps(plan))
    rc = main(["verify", str(p)])
    err = capsys.readouterr().err
    assert rc in (1, 2) and "internal error" not in err, err[:500]


def test_evaluate_past_the_test_split_is_refused(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--tasks", "5", "--first", "9998", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--first 9998 --tasks 5" in err and "Traceback" not in err
    assert not out.exists()
