"""The disk cache is never trusted blindly: damaged or wrong entries heal, writes are atomic.

Each cache is triggered the cheapest way: the IK cache with a 14-grasp set and 4 restarts,
the pose tables with a stand-in problem over those arm states and a stand-in computation,
the envmask with two synthetic configurations whose stable set is a cube.
"""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from forceplan.planner import io as fio
from forceplan.planner.config import load_defaults
from forceplan.planner.io import load_npz, save_npz, write_atomic
from forceplan.planner.model import reachability as reach_mod
from forceplan.planner.model.ik import IKOptions
from forceplan.planner.model.robot import ARMS, load_baxter
from forceplan.planner.sequence.problem import grasp_set_for

REPO = Path(__file__).resolve().parents[2]
#: The small IK problem: grasp set arguments of grasp_set_for and the IK options.
GRASPS = ("box", (0.60, 0.40, 0.02), 0.15, 0.04, (0.0,), (1,), 0.12)
IK = IKOptions(max_iterations=200, restarts=4)


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    """An empty disk cache of this test's own, and empty per-process caches."""
    monkeypatch.setenv("FORCEPLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("FORCEPLAN_NO_DISK_CACHE", raising=False)
    monkeypatch.setattr(reach_mod, "_CACHE", {})
    return tmp_path


def _solve():
    robot = load_baxter()
    grasps = grasp_set_for(*GRASPS)
    return reach_mod.reachability(robot, grasps, tuple(load_defaults().pose), IK, 0)


def _states(r) -> dict[str, list[tuple[int, tuple[float, ...]]]]:
    return {arm: [(s.grasp, tuple(s.q)) for s in r.states[arm]] for arm in ARMS}


def _only(folder: Path) -> Path:
    files = sorted(folder.glob("*.npz"))
    assert len(files) == 1, files
    return files[0]


def _warnings(caplog) -> list[logging.LogRecord]:
    return [r for r in caplog.records if r.levelno >= logging.WARNING]


def _assert_healed(caplog, path: Path, why: str) -> None:
    w = _warnings(caplog)
    assert len(w) == 1, [r.getMessage() for r in w]
    assert str(path) in w[0].getMessage() and why in w[0].getMessage(), w[0].getMessage()


@pytest.fixture
def ik_cold(cache):
    """The small IK problem solved cold: (its states, its cache file)."""
    r = _solve()
    path = _only(cache / "ik")
    reach_mod.clear_cache()
    return _states(r), path


def _resolve_counting(monkeypatch) -> list[int]:
    calls: list[int] = []
    solve = reach_mod.ArmKinematics.solve

    def counting(self, *a, **k):
        calls.append(1)
        return solve(self, *a, **k)

    monkeypatch.setattr(reach_mod.ArmKinematics, "solve", counting)
    return calls


# ------------------------------------------------------------------------------ IK cache
def test_ik_entry_is_read_back_without_warning(ik_cold, caplog, monkeypatch) -> None:
    cold, _ = ik_cold
    calls = _resolve_counting(monkeypatch)
    with caplog.at_level(logging.WARNING):
        assert _states(_solve()) == cold
    assert calls == [] and _warnings(caplog) == []


@pytest.mark.parametrize("damage", ["truncated", "random bytes", "empty"])
def test_damaged_ik_entry_heals_with_one_warning(ik_cold, caplog, monkeypatch, damage) -> None:
    cold, path = ik_cold
    data = path.read_bytes()
    bad = {
        "truncated": data[: len(data) // 2],
        "random bytes": np.random.default_rng(0).bytes(len(data)),
        "empty": b"",
    }[damage]
    path.write_bytes(bad)
    calls = _resolve_counting(monkeypatch)
    with caplog.at_level(logging.WARNING):
        assert _states(_solve()) == cold
    assert calls == [1, 1]  # both arms solved again
    _assert_healed(caplog, path, "recomputing")
    # rewritten whole: the next process reads it back silently
    reach_mod.clear_cache()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        assert _states(_solve()) == cold
    assert calls == [1, 1] and _warnings(caplog) == []


def _rewrite(path: Path, edit, version: int | None = reach_mod.CACHE_VERSION) -> None:
    z = load_npz(path, version=reach_mod.CACHE_VERSION)
    assert z is not None
    edit(z)
    assert save_npz(path, z, version=version)


def _shift_joint(z):
    z["left_q"][0, 3] += 0.05  # 3 degrees at the elbow: centimetres at the gripper


def _past_limit(z):
    z["right_q"][0, 1] = load_baxter().arms["right"].upper[1] + 0.01


def _nan(z):
    z["left_q"][-1, 0] = np.nan


def _bad_grasp(z):
    z["right_grasp"][0] = 10_000


@pytest.mark.parametrize(
    "edit, why",
    [
        (_shift_joint, "miss their grasp target"),
        (_past_limit, "outside the limits"),
        (_nan, "not finite"),
        (_bad_grasp, "grasp index out of range"),
    ],
)
def test_well_formed_ik_entry_with_wrong_joints_is_recomputed(ik_cold, caplog, edit, why) -> None:
    cold, path = ik_cold
    _rewrite(path, edit)
    with caplog.at_level(logging.WARNING):
        assert _states(_solve()) == cold
    _assert_healed(caplog, path, why)


def _six_joints(z):
    z["left_q"] = z["left_q"][:, :6]


def _drop_key(z):
    del z["right_grasp"]


def _float_grasps(z):
    z["left_grasp"] = z["left_grasp"].astype(float)


@pytest.mark.parametrize(
    "edit, version, why",
    [
        (lambda z: None, reach_mod.CACHE_VERSION + 1, "format version"),
        (lambda z: None, None, "no format version"),
        (_six_joints, reach_mod.CACHE_VERSION, "shape"),
        (_drop_key, reach_mod.CACHE_VERSION, "keys missing ['right_grasp']"),
        (_float_grasps, reach_mod.CACHE_VERSION, "dtype"),
    ],
)
def test_ik_entry_of_another_version_or_layout_is_dropped(
    ik_cold, caplog, edit, version, why
) -> None:
    cold, path = ik_cold
    _rewrite(path, edit, version)
    with caplog.at_level(logging.WARNING):
        assert _states(_solve()) == cold
    _assert_healed(caplog, path, why)


def test_pickled_objects_are_refused(tmp_path, caplog) -> None:
    path = tmp_path / "x.npz"
    np.savez(path, a=np.array([{"x": 1}], dtype=object), __version__=np.int64(1))
    with caplog.at_level(logging.WARNING):
        assert load_npz(path, version=1) is None
    _assert_healed(caplog, path, "pickle")
    assert not path.exists()


def test_a_missing_entry_is_no_warning(tmp_path, caplog) -> None:
    with caplog.at_level(logging.WARNING):
        assert load_npz(tmp_path / "nothing.npz", version=1) is None
        assert load_npz(None) is None
    assert _warnings(caplog) == []


# ------------------------------------------------------------------------------ pose tables
@pytest.fixture
def tables(cache, monkeypatch):
    """(stand-in problem over the small IK's arm states, stand-in regrasp planner, compute,
    calls to compute)."""
    from forceplan.planner.regrasp import pose_tables as outer
    from forceplan.planner.regrasp.types import RegraspOptions
    from forceplan.planner.task import task_from_dict

    monkeypatch.setattr(outer, "_POSE_TABLES", {})
    r = _solve()
    task = task_from_dict(
        {"forces": [{"kind": "drill", "point": [0, 0, 0.01], "force": [0, 0, -10]}]}
    )
    problem = SimpleNamespace(task=task, reach=r, grasps=r.grasps, box=load_defaults().wrench_box)
    rp = SimpleNamespace(
        options=RegraspOptions.defaults(), checker=SimpleNamespace(scene=("test",))
    )
    calls: list[int] = []

    def compute() -> dict[str, np.ndarray]:
        calls.append(1)
        return {arm: np.arange(len(r.states[arm])) % 3 == 0 for arm in ARMS}

    return outer, problem, rp, compute, calls


def _table(tables):
    outer, problem, rp, compute, _ = tables
    outer._POSE_TABLES.clear()  # a new process: from disk, or computed
    return outer._pose_table("corridor", problem, rp, False, compute)


def _same(a, b) -> None:
    for arm in ARMS:
        assert a[arm].dtype == bool
        np.testing.assert_array_equal(a[arm], b[arm])


@pytest.mark.parametrize("damage", ["truncated", "random bytes"])
def test_damaged_pose_table_heals_with_one_warning(tables, cache, caplog, damage) -> None:
    cold = _table(tables)
    calls = tables[4]
    path = _only(cache / "tables")
    data = path.read_bytes()
    path.write_bytes(
        data[: len(data) // 2]
        if damage == "truncated"
        else np.random.default_rng(1).bytes(len(data))
    )
    with caplog.at_level(logging.WARNING):
        _same(_table(tables), cold)
    assert len(calls) == 2
    _assert_healed(caplog, path, "recomputing")
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        _same(_table(tables), cold)
    assert len(calls) == 2 and _warnings(caplog) == []


@pytest.mark.parametrize(
    "edit, version, why",
    [
        (lambda z: z.update(left=np.append(z["left"], True)), None, "shape"),
        (lambda z: z.update(right=z["right"].astype(np.int8)), None, "dtype"),
        (lambda z: None, 99, "format version"),
        (lambda z: z.update(extra=np.zeros(2)), None, "unexpected ['extra']"),
    ],
)
def test_pose_table_of_another_shape_or_version_is_dropped(
    tables, cache, caplog, edit, version, why
) -> None:
    outer = tables[0]
    cold = _table(tables)
    path = _only(cache / "tables")
    z = load_npz(path, version=outer.TABLE_CACHE_VERSION)
    edit(z)
    save_npz(path, z, version=version or outer.TABLE_CACHE_VERSION)
    with caplog.at_level(logging.WARNING):
        _same(_table(tables), cold)
    assert len(tables[4]) == 2
    _assert_healed(caplog, path, why)


# ------------------------------------------------------------------------------ envmask
def _cube_problem(C: int = 2):
    """C configurations whose two grippers each add any wrench in [-1, 1]^6: in the
    drilling family the stable set is the cube [-2, 2]^3."""
    from forceplan.envs.polytopes import board_families

    W = np.tile(np.hstack([np.eye(6), np.eye(6)]), (C, 1, 1))
    A = np.zeros((C, 14, 12))
    t = np.ones((C, 14))
    lo, hi = -np.ones(12), np.ones(12)
    drill, _ = board_families(np.zeros(6), 0.01)
    return W, A, t, lo, hi, drill


def test_envmask_heals_and_checks_content(cache, caplog) -> None:
    from forceplan.envs.polytopes import CACHE_VERSION, build_polytopes

    args = _cube_problem()
    cold = build_polytopes(*args)
    assert cold.known.all()
    path = _only(cache / "envmask")

    def again_equal() -> None:
        p = build_polytopes(*args)
        for k in ("normals", "inner", "outer", "margin", "known"):
            np.testing.assert_array_equal(getattr(p, k), getattr(cold, k))

    with caplog.at_level(logging.WARNING):
        again_equal()
    assert _warnings(caplog) == []
    good = load_npz(path, version=CACHE_VERSION)
    path.write_bytes(path.read_bytes()[:-40])
    with caplog.at_level(logging.WARNING):
        again_equal()
    _assert_healed(caplog, path, "recomputing")

    def with_(key, value, why, version=CACHE_VERSION) -> None:
        z = {**good, key: value}
        save_npz(path, z, version=version)
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            again_equal()
        _assert_healed(caplog, path, why)

    n = good["normals"].copy()
    n[0, 0] = np.nan
    with_("normals", n, "not finite")
    n = good["normals"].copy()
    n[1, 0] *= 2.0
    with_("normals", n, "neither unit nor zero")
    with_("known", good["known"].astype(np.uint8), "dtype")
    with_("margin", good["margin"][:1], "shape")
    with_("known", np.array([True, False]), "not built with facets")
    inner = good["inner"].copy()
    inner[0, 0] = good["outer"][0, 0] + 1.0
    with_("inner", inner, "outer offsets below inner")
    with_("known", good["known"], "format version", version=CACHE_VERSION + 1)


# ------------------------------------------------------------------------------ MuJoCo model
def test_damaged_mujoco_model_is_rebuilt(cache, caplog, monkeypatch) -> None:
    from forceplan.envs.scene import model as M

    monkeypatch.setattr(M, "_VERIFIED", set())
    xml = M.baxter_mjcf()
    manifest = json.loads((xml.parent / M.MANIFEST).read_text())
    assert str(xml) in manifest["sha256"] and len(manifest["sha256"]) > 5
    good = xml.read_bytes()
    mesh = Path(next(f for f in manifest["sha256"] if f.endswith(".stl")))
    mesh_good = mesh.read_bytes()
    converted: list[Path] = []
    convert = M._convert_mesh
    monkeypatch.setattr(M, "_convert_mesh", lambda s, d: (converted.append(d), convert(s, d)))
    for damaged, data, why in [
        (xml, good[: len(good) // 2], "baxter.xml missing or not of its recorded sha256"),
        (mesh, np.random.default_rng(2).bytes(len(mesh_good)), f"{mesh.name} missing"),
    ]:
        damaged.write_bytes(data)
        M._VERIFIED.clear()  # a new process
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            assert M.baxter_mjcf() == xml
        _assert_healed(caplog, xml, why)
        assert xml.read_bytes() == good and mesh.read_bytes() == mesh_good
    assert set(converted) == {mesh}  # only the damaged mesh was converted again
    M.build_model()  # and the scene compiles
    M._VERIFIED.clear()
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        M.baxter_mjcf()
    assert _warnings(caplog) == []


# ------------------------------------------------------------------------------ writes
@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_honour_the_umask(tmp_path, umask, mode) -> None:
    old = os.umask(umask)
    try:
        assert fio.current_umask() == umask
        p = tmp_path / "sub" / "f.txt"
        write_atomic(p, "one")
        assert p.stat().st_mode & 0o777 == mode
        p.chmod(0o600)
        write_atomic(p, b"two")  # a replaced file gets the umask's mode too
        assert p.stat().st_mode & 0o777 == mode and p.read_bytes() == b"two"
        assert save_npz(tmp_path / "t.npz", {"a": np.zeros(3)}, version=1)
        assert (tmp_path / "t.npz").stat().st_mode & 0o777 == mode
    finally:
        os.umask(old)
    assert sorted(q.name for q in tmp_path.rglob("*")) == ["f.txt", "sub", "t.npz"]


def _env(cache: Path) -> dict[str, str]:
    env = {**os.environ, "FORCEPLAN_CACHE": str(cache), "PYTHONPATH": str(REPO)}
    env.pop("FORCEPLAN_NO_DISK_CACHE", None)
    return env


_TWO_SOLVERS = textwrap.dedent(
    """
    import sys, time, json
    sys.path.insert(0, {tests!r})
    from pathlib import Path
    from test_cache import _solve, _states
    from forceplan.planner.model import reachability
    from forceplan.planner.model.robot import load_baxter
    load_baxter()
    solves = []
    solve = reachability.ArmKinematics.solve
    reachability.ArmKinematics.solve = lambda *a: solves.append(1) or solve(*a)
    Path(sys.argv[1] + ".ready").touch()
    while not Path(sys.argv[2]).exists():  # start together
        time.sleep(0.005)
    print(json.dumps({{"states": _states(_solve()), "solves": len(solves)}}))
    """
)


def test_two_processes_fill_one_cold_ik_entry(cache, tmp_path, caplog) -> None:
    """Two processes computing the same cold entry at once both succeed and leave one
    whole entry (no temporary file) that a third reads back silently."""
    script = _TWO_SOLVERS.format(tests=str(Path(__file__).parent))
    go = tmp_path / "go"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script, str(tmp_path / f"p{i}"), str(go)],
            env=_env(cache),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    try:
        for i in range(2):
            while not (tmp_path / f"p{i}.ready").exists():
                assert procs[i].poll() is None, procs[i].communicate()
                time.sleep(0.01)
        go.touch()
        outs = [p.communicate(timeout=120) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, (_, err) in zip(procs, outs, strict=True):
        assert p.returncode == 0, err
        assert "discarded cache file" not in err, err
    got = [json.loads(o) for o, _ in outs]
    assert [g["solves"] for g in got] == [2, 2]  # both computed the cold entry
    a, b = (g["states"] for g in got)
    assert a == b
    path = _only(cache / "ik")
    assert [q.name for q in (cache / "ik").iterdir()] == [path.name]  # no temporary files
    with caplog.at_level(logging.WARNING):
        got = json.loads(json.dumps(_states(_solve())))
    assert got == a and _warnings(caplog) == []


_WRITER = textwrap.dedent(
    """
    import sys, numpy as np
    from pathlib import Path
    from forceplan.planner.io import save_npz
    k = int(sys.argv[2])
    for i in range(150):
        save_npz(Path(sys.argv[1]), {"a": np.full(200_000, k * 1000 + i, dtype=np.int64)}, 7)
    """
)


def test_a_reader_never_sees_a_partial_entry(tmp_path, caplog) -> None:
    """Two writers replace one entry 150 times each (1.6 MB) while it is read: every read
    is a whole entry of one writer, nothing is ever discarded."""
    path = tmp_path / "tables" / "e.npz"
    save_npz(path, {"a": np.full(200_000, -1, dtype=np.int64)}, 7)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _WRITER, str(path), str(k)],
            env=_env(tmp_path),
            stderr=subprocess.PIPE,
            text=True,
        )
        for k in (1, 2)
    ]
    seen: set[int] = set()
    reads = 0
    with caplog.at_level(logging.WARNING):
        while any(p.poll() is None for p in procs) or reads == 0:
            z = load_npz(path, version=7, schema={"a": ("i", (200_000,))})
            assert z is not None
            v = z["a"]
            assert (v == v[0]).all()
            seen.add(int(v[0]) // 1000)
            reads += 1
        last = load_npz(path, version=7, schema={"a": ("i", (200_000,))})
    for p in procs:
        assert p.wait(timeout=60) == 0, p.stderr.read()
    assert last is not None and int(last["a"][0]) // 1000 in (1, 2)
    assert _warnings(caplog) == [] and reads > 1
    assert sorted(q.name for q in path.parent.iterdir()) == ["e.npz"]


def test_facet_cache_round_trips_and_refuses_a_wrong_entry(cache, caplog):
    """The compact facets read back as written; an entry for other grasp pairs, or one
    whose facets differ from a recomputation of a spot-checked pair, is deleted with one
    warning and not used."""
    from forceplan.planner.stability.table import GraspPairCache

    grasps = grasp_set_for(*GRASPS)
    box = load_defaults().wrench_box
    H = np.array([g.se3.homogeneous for g in grasps.grasps])
    keys = [(i, j) for i in range(4) for j in range(4, 8)]
    path = cache / "facets" / "entry.npz"

    def fresh() -> GraspPairCache:
        c = GraspPairCache(box, n_grasps=len(grasps))
        c.get_many(keys, H[[k[0] for k in keys]], H[[k[1] for k in keys]])
        return c

    a = fresh()
    a.save_compact(path, keys)
    b = fresh()
    assert b.load_compact(path, keys) and b.has_compact(keys)
    for x, y in zip(a.compact_facets(keys), b.compact_facets(keys), strict=True):
        assert np.array_equal(x, y)
    assert not fresh().load_compact(path, keys[1:])  # other pairs: refused, deleted
    assert not path.exists()
    _assert_healed(caplog, path, "keys: shape")
    caplog.clear()
    a.save_compact(path, keys)
    assert not fresh().load_compact(path, [*keys[:-1], (0, 9)])
    _assert_healed(caplog, path, "not the grasp pairs")
    caplog.clear()
    a.save_compact(path, keys)
    z = dict(np.load(path))
    z["halfwidth"] = z["halfwidth"].copy()
    z["halfwidth"][0] *= 0.5  # pair 0 is always spot-checked
    np.savez(path, **z)
    c = fresh()
    assert not c.load_compact(path, keys) and not c.has_compact(keys)
    _assert_healed(caplog, path, "do not match")
