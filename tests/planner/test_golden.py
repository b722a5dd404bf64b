"""Golden plans: the planner's answers for a fixed set of tasks stay exactly the same.

The fixtures (tests/fixtures/golden/, written by scripts/make_golden.py) hold, for each
case, the configurations (forces, grasps, joints), the gripper moves and, for plans with
motion, every segment's holding arm(s), grasps and waypoints. Timing is left out.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "fixtures" / "golden"
CASES = sorted(GOLDEN.glob("*.json"))


def plan_case(case: dict[str, Any]) -> dict[str, Any]:
    """Plan one golden case; the plan file's dict."""
    from forceplan.planner.plan import plan_dict
    from forceplan.planner.sequence import plan_stable_sequence
    from forceplan.planner.task import task_from_dict

    task = task_from_dict(case["task"])
    if not case["motion"]:
        seq, problem = plan_stable_sequence(task, case["planner"], case["seed"])
        return plan_dict(problem, seq, case["planner"], case["seed"])
    from forceplan.planner.regrasp.outer import plan_with_motion

    mp = plan_with_motion(task, case["planner"], case["seed"], time_limit=600.0)
    return mp.to_plan_dict()


def summary(plan: dict[str, Any]) -> dict[str, Any]:
    """What a golden plan pins: everything but timing and statistics."""
    return {
        "gripper_moves": plan["gripper_moves"],
        "configurations": [
            {k: c[k] for k in ("forces", "object_pose", "grasps", "joint_positions")}
            for c in plan["configurations"]
        ],
        "trajectories": [
            {
                "from": t["from"],
                "to": t["to"],
                "segments": [
                    {
                        "holding": s["holding"],
                        "grasps": s.get("grasps", {}),
                        "waypoints": [w["joint_positions"] for w in s["waypoints"]],
                    }
                    for s in t["segments"]
                ],
            }
            for t in plan.get("trajectories") or []
        ],
    }


def _assert_same(got: Any, want: Any, where: str) -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), f"{where}: keys differ"
        for k in want:
            _assert_same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), f"{where}: lengths differ"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert np.isclose(got, want, rtol=0, atol=1e-9), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def test_golden_cases_are_present():
    names = {p.stem for p in CASES}
    assert {
        f"layer1-{c}"
        for c in (
            "random-drilling",
            "tick-drilling",
            "drilling-cutting",
            "circle-cutting",
            "disc-drilling",
        )
    } <= names
    assert {"motion-light-tick-drilling", "motion-heavy-drilling-cutting"} <= names


def _plan_in_a_fresh_process(path: Path) -> dict[str, Any]:
    """Plans with motion draw from OMPL's process-wide generator, seeded once per process:
    each is planned in a process of its own, as `forceplan plan` does."""
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); from test_golden import plan_case, "
        "summary; print(json.dumps(summary(plan_case(json.load(open(sys.argv[2]))))))"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, str(Path(__file__).parent), str(path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_plan_is_the_golden_plan(path: Path):
    case = json.loads(path.read_text())
    got = _plan_in_a_fresh_process(path) if case["motion"] else summary(plan_case(case))
    _assert_same(got, case["expected"], case["name"])
