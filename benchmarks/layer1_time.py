"""Layer-1 time of min-regrasp on tick-drilling tasks, cold and warm, in one process.

Usage: python benchmarks/layer1_time.py [N_TASKS]

The first task runs with no IK cache (the disk cache is disabled and the process
caches are cleared), so its time includes IK for every grasp of the pose; later
tasks reuse IK and the per-grasp-pair factorisations, as the bench commands do.
"""

from __future__ import annotations

import os
import sys

os.environ["FORCEPLAN_NO_DISK_CACHE"] = "1"
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp  # noqa: E402
from forceplan.planner.sequence.problem import Layer1Problem, clear_caches  # noqa: E402
from forceplan.planner.taskgen import generate_tasks  # noqa: E402


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    tasks = generate_tasks("tick-drilling", n, 1)
    clear_caches()
    ts = []
    for i, t in enumerate(tasks):
        s = plan_min_regrasp(
            Layer1Problem(t), np.random.default_rng([0, 1, i, 1]), MinRegraspOptions(samples=1500)
        )
        ts.append(s.timing_s["stable_sequence"])
    print(
        f"tick-drilling layer 1, {len(ts)} tasks, 1500 samples: cold (first task, no IK cache) {ts[0]:.2f} s; "
        f"warm median {np.median(ts[1:]):.3f} s; median of the second half {np.median(ts[len(ts) // 2 :]):.3f} s"
    )


if __name__ == "__main__":
    main()
