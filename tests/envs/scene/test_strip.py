"""The regrasp strip (Fig. 9) of a plan with trajectories."""

from __future__ import annotations

import io

import pytest

import forceplan.envs.scene  # noqa: F401  (headless GL first)
from forceplan.envs.scene.strip import regrasp_strip_png
from forceplan.planner.plan import plan_dict
from forceplan.planner.sequence import plan_stable_sequence
from forceplan.planner.taskgen import generate_tasks


def test_strip_has_one_frame_per_segment_end_and_refuses_plans_without_motion():
    from PIL import Image

    task = generate_tasks("tick-drilling", 1, 3)[0]
    seq, problem = plan_stable_sequence(task, "min-regrasp", 0, samples=300)
    plan = plan_dict(problem, seq, "min-regrasp", 0)
    with pytest.raises(ValueError, match="no trajectories"):
        regrasp_strip_png(plan)
    c = plan["configurations"][0]
    lifted = [
        c["object_pose"][0],
        c["object_pose"][1],
        c["object_pose"][2] + 0.1,
        *c["object_pose"][3:],
    ]
    wp = [
        {"joint_positions": c["joint_positions"], "object_pose": c["object_pose"]},
        {"joint_positions": c["joint_positions"], "object_pose": lifted},
    ]
    plan["trajectories"] = [
        {
            "from": 1,
            "to": 2,
            "segments": [
                {"holding": "both", "grasps": c["grasps"], "waypoints": wp},
                {"holding": "left", "grasps": {"left": c["grasps"]["left"]}, "waypoints": wp[::-1]},
            ],
        }
    ]
    img = Image.open(io.BytesIO(regrasp_strip_png(plan, width=160, height=120)))
    assert img.size == (3 * 160, 120)  # start + 2 segment ends
    assert max(img.convert("L").getextrema()) > 0
