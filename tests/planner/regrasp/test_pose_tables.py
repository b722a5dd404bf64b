"""The outer loop's pose tables, cached on disk: read back unchanged, keyed by what they depend on."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from forceplan.planner.model.collision import load_scene
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp import pose_tables
from forceplan.planner.regrasp.types import RegraspOptions
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.task import task_from_dict


@pytest.fixture
def problem() -> Layer1Problem:
    return Layer1Problem(
        task_from_dict(
            {"forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}]}
        )
    )


def test_a_pose_table_is_read_back_from_disk(problem, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("FORCEPLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("FORCEPLAN_NO_DISK_CACHE", raising=False)
    monkeypatch.setattr(pose_tables, "_POSE_TABLES", {})
    rp = SimpleNamespace(
        options=RegraspOptions.defaults(), checker=SimpleNamespace(scene=load_scene())
    )
    calls: list[int] = []

    def compute() -> dict[str, np.ndarray]:
        calls.append(1)
        return {
            arm: np.arange(len(problem.reach.states[arm])) % (3 + len(calls)) == 0 for arm in ARMS
        }

    first = pose_tables._pose_table("swing", problem, rp, True, compute)
    assert calls == [1] and len(list((tmp_path / "tables").glob("*.npz"))) == 1
    pose_tables._POSE_TABLES.clear()  # a new process: the table comes from disk, not compute()
    again = pose_tables._pose_table("swing", problem, rp, True, compute)
    assert calls == [1]
    for arm in ARMS:
        assert again[arm].dtype == bool
        np.testing.assert_array_equal(again[arm], first[arm])
    # other options, or another board mass (the swing table depends on it), another table
    pose_tables._POSE_TABLES.clear()
    rp2 = SimpleNamespace(options=RegraspOptions.defaults(approach_depth=0.06), checker=rp.checker)
    pose_tables._pose_table("swing", problem, rp2, True, compute)
    assert len(calls) == 2
    pose_tables._POSE_TABLES.clear()
    heavy = Layer1Problem(
        task_from_dict(
            {**problem.task.to_dict(), "object": {**problem.task.to_dict()["object"], "mass": 0.4}}
        )
    )
    pose_tables._pose_table("swing", heavy, rp, True, compute)
    assert len(calls) == 3
    # the corridor table does not depend on the mass: the same file for both boards
    pose_tables._POSE_TABLES.clear()
    pose_tables._pose_table("corridor", problem, rp, False, compute)
    pose_tables._POSE_TABLES.clear()
    pose_tables._pose_table("corridor", heavy, rp, False, compute)
    assert len(calls) == 4
    assert len(list((tmp_path / "tables").glob("*.npz"))) == 4


def test_no_disk_cache_writes_nothing(problem, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("FORCEPLAN_CACHE", str(tmp_path))
    monkeypatch.setenv("FORCEPLAN_NO_DISK_CACHE", "1")
    monkeypatch.setattr(pose_tables, "_POSE_TABLES", {})
    rp = SimpleNamespace(
        options=RegraspOptions.defaults(), checker=SimpleNamespace(scene=load_scene())
    )
    n = {arm: len(problem.reach.states[arm]) for arm in ARMS}
    out = pose_tables._pose_table(
        "corridor", problem, rp, False, lambda: {a: np.ones(n[a], bool) for a in ARMS}
    )
    assert all(out[a].all() for a in ARMS)
    assert not (tmp_path / "tables").exists()


def test_a_float_table_is_read_back_and_a_bad_entry_recomputed(
    problem, tmp_path, monkeypatch
) -> None:
    """Rows of floats per arm state (the success prior's features): read back from disk
    exactly; an entry with a non-finite value is recomputed, not used."""
    monkeypatch.setenv("FORCEPLAN_CACHE", str(tmp_path))
    monkeypatch.delenv("FORCEPLAN_NO_DISK_CACHE", raising=False)
    monkeypatch.setattr(pose_tables, "_POSE_TABLES", {})
    rp = SimpleNamespace(
        options=RegraspOptions.defaults(), checker=SimpleNamespace(scene=load_scene())
    )
    calls: list[int] = []
    nan = [False]

    def compute() -> dict[str, np.ndarray]:
        calls.append(1)
        out = {}
        for arm in ARMS:
            a = np.arange(len(problem.reach.states[arm]) * 3, dtype=float).reshape(-1, 3) / 7
            if nan[0]:
                a[0, 1] = np.nan
            out[arm] = a
        return out

    nan[0] = True  # the first entry written holds a NaN
    pose_tables._pose_table("feat", problem, rp, True, compute, width=3)
    pose_tables._POSE_TABLES.clear()
    nan[0] = False
    again = pose_tables._pose_table("feat", problem, rp, True, compute, width=3)
    assert calls == [1, 1]  # the NaN entry was not used
    assert all(np.isfinite(again[arm]).all() for arm in ARMS)
    pose_tables._POSE_TABLES.clear()
    third = pose_tables._pose_table("feat", problem, rp, True, compute, width=3)
    assert calls == [1, 1]
    for arm in ARMS:
        assert third[arm].dtype == float and third[arm].shape == (len(problem.reach.states[arm]), 3)
        np.testing.assert_array_equal(third[arm], again[arm])
