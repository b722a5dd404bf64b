"""Test-session setup: headless OpenGL, and a disk cache of the suite's own.

The planner caches IK, per-pose tables, the environment's polytopes and the converted
MuJoCo model on disk (``$FORCEPLAN_CACHE``, default ``~/.cache/forceplan``). The suite
must not read what an earlier run, or the user's own planning, left there: a warm cache
hides a regression in what it caches (IK, tables), and tests that compare two processes
would compare a cache write with its read. So the session gets a fresh temporary
``FORCEPLAN_CACHE``, set here before any forceplan module is imported and removed at
exit. ``FORCEPLAN_TEST_CACHE=DIR`` reuses DIR instead (kept; quicker reruns, warm).
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


def _session_cache() -> str:
    """The session's cache folder, exported as ``FORCEPLAN_CACHE``."""
    keep = os.environ.get("FORCEPLAN_TEST_CACHE")
    if keep:
        os.makedirs(keep, exist_ok=True)
        path = os.path.abspath(keep)
    else:
        path = tempfile.mkdtemp(prefix="forceplan-test-cache-")
        atexit.register(shutil.rmtree, path, ignore_errors=True)
    os.environ["FORCEPLAN_CACHE"] = path
    return path


SESSION_CACHE = _session_cache()


@pytest.fixture(scope="session")
def smoke_proposer(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A proposer checkpoint trained in seconds (``configs/training_smoke.yaml``, 64 steps,
    32 slot pairs); for tests of what consumes a checkpoint (evaluate, bench proposer)."""
    from forceplan.training.config import load_config
    from forceplan.training.train import train

    out = tmp_path_factory.mktemp("smoke_proposer")
    return train(
        load_config("configs/training_smoke.yaml").with_overrides(steps=64), out
    ).checkpoint


@pytest.fixture(scope="session")
def timed_golden_plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A timed plan file with motion in seconds: the golden heavy drilling-cutting plan's
    configurations and trajectories (tests/fixtures/golden, joint values as planned; object
    poses along the trajectories set to the task's pose) timed by
    :func:`forceplan.planner.regrasp.timing.time_plan`."""
    import json

    from forceplan.planner.io import write_json
    from forceplan.planner.plan_types import Configuration, Plan, Trajectory
    from forceplan.planner.regrasp.timing import time_plan

    root = Path(__file__).parent / "fixtures" / "golden"
    case = json.loads((root / "motion-heavy-drilling-cutting.json").read_text())
    exp = case["expected"]
    pose = list(case["task"]["pose"])
    trajs = [
        Trajectory.from_dict(
            {
                "from": t["from"],
                "to": t["to"],
                "segments": [
                    {
                        "holding": s["holding"],
                        "grasps": s["grasps"],
                        "waypoints": [
                            {"joint_positions": w, "object_pose": pose} for w in s["waypoints"]
                        ],
                    }
                    for s in t["segments"]
                ],
            }
        )
        for t in exp["trajectories"]
    ]
    plan = Plan.from_parts(
        case["task"],
        case["planner"],
        case["seed"],
        [Configuration.from_dict(c) for c in exp["configurations"]],
        exp["gripper_moves"],
        trajectories=trajs,
    )
    out = tmp_path_factory.mktemp("timed_plan") / "plan.json"
    write_json(out, time_plan(plan).to_dict())
    return out
