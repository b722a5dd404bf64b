"""Golden plans: the planner's answers for a fixed set of tasks stay exactly the same.

The fixtures (tests/fixtures/golden/, written by scripts/make_golden.py) hold, for each
case, the configurations (forces, grasps, joints), the gripper moves and, for plans with
motion, every segment's holding arm(s), grasps and waypoints. Timing is left out.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "fixtures" / "golden"
CASES = sorted(GOLDEN.glob("*.json"))


def plan_case(case: dict[str, Any]) -> dict[str, Any]:
    """Plan one golden case; the plan file's dict."""
    from forceplan.planner.plan import plan_dict
    from forceplan.planner.planners import plan_stable_sequence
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


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_plan_is_the_golden_plan(path: Path):
    case = json.loads(path.read_text())
    plan = plan_case(case)
    _assert_same(summary(plan), case["expected"], case["name"])
