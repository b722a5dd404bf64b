"""Write the golden plans of tests/planner/test_golden.py (tests/fixtures/golden/).

The golden plans pin what the planner answers for a fixed set of tasks: layer 1 in all
five categories (min-regrasp, and greedy on one), and two plans with motion (light and
heavy board). Rerun only when a change is meant to change plans, and say so.

    python scripts/make_golden.py [--only layer1|motion]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "tests" / "fixtures" / "golden"


def cases() -> list[dict]:
    """The golden cases: (name, task dict, planner, seed, motion)."""
    from forceplan.planner.taskgen import CATEGORIES, generate_tasks

    out = []
    for ci, cat in enumerate(CATEGORIES):
        t = generate_tasks(cat, 1, 100 + ci)[0]
        out.append(
            {
                "name": f"layer1-{cat}",
                "task": t.to_dict(),
                "planner": "min-regrasp",
                "seed": 3,
                "motion": False,
            }
        )
    t = generate_tasks("random-drilling", 1, 100)[0]
    out.append(
        {
            "name": "layer1-random-drilling-greedy",
            "task": t.to_dict(),
            "planner": "greedy",
            "seed": 3,
            "motion": False,
        }
    )
    t = generate_tasks("tick-drilling", 9, 0, mass="light")[8]
    out.append(
        {
            "name": "motion-light-tick-drilling",
            "task": t.to_dict(),
            "planner": "min-regrasp",
            "seed": 0,
            "motion": True,
        }
    )
    t = generate_tasks("drilling-cutting", 2, 0, mass="heavy")[1]
    out.append(
        {
            "name": "motion-heavy-drilling-cutting",
            "task": t.to_dict(),
            "planner": "min-regrasp",
            "seed": 0,
            "motion": True,
        }
    )
    return out


def main() -> int:
    sys.path.insert(0, str(ROOT / "tests" / "planner"))
    from test_golden import _plan_in_a_fresh_process, plan_case, summary

    OUT.mkdir(parents=True, exist_ok=True)
    from forceplan.planner.errors import InfeasibleTaskError
    from forceplan.planner.taskgen import generate_tasks

    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None
    for c in cases():
        if only is not None and c["name"].split("-")[0] != only:
            continue
        if c["motion"]:  # one process each, as the test plans them
            tmp = OUT / f".{c['name']}.json"
            tmp.write_text(json.dumps(c))
            expected = _plan_in_a_fresh_process(tmp)
            tmp.unlink()
        else:
            for k in range(1, 50):
                try:
                    expected = summary(plan_case(c))
                    break
                except InfeasibleTaskError:  # a cut no configuration resists: the next task
                    cat = c["task"]["category"]
                    c["task"] = generate_tasks(cat, 1, 100 + 1000 * k)[0].to_dict()
        (OUT / f"{c['name']}.json").write_text(
            json.dumps({**c, "expected": expected}, indent=1) + "\n"
        )
        print(c["name"], expected["gripper_moves"], "moves")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
