"""Layer 1 in a fresh process, as a user runs it: `forceplan plan TASK --no-motion`.

Usage: python benchmarks/layer1_fresh.py [--runs N] [--choose-pose]

Writes a tick-drilling task (40 forces, `forceplan tasks tick-drilling --count 1 --seed
3`) at the default pose and at [0.65, 0, 0.05]; plans each once to fill the disk cache
(IK, free pairs), then N times more, each in a new process, and prints the wall time of
the process and the plan's layer-1 time (`timing_s.stable_sequence`) per run, and the
wall time of `forceplan --help`. With --choose-pose, also a circle-cutting task planned
with `--choose-pose`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml


def forceplan(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "forceplan", *args], check=True, capture_output=True, text=True
    )
    return time.perf_counter() - t0


def plan_times(task: Path, out: Path, runs: int, *extra: str) -> tuple[list[float], list[float]]:
    forceplan("plan", str(task), "--no-motion", *extra, "--out", str(out))  # warm the cache
    wall, layer1 = [], []
    for _ in range(runs):
        wall.append(forceplan("plan", str(task), "--no-motion", *extra, "--out", str(out)))
        layer1.append(json.loads(out.read_text())["timing_s"]["stable_sequence"])
    return wall, layer1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--choose-pose", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        forceplan("tasks", "tick-drilling", "--count", "1", "--seed", "3", "--out", str(d))
        task = next(d.glob("tick-drilling-*.yaml"))
        other = d / "tick-other-pose.yaml"
        t = yaml.safe_load(task.read_text())
        t["pose"] = [0.65, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0]
        other.write_text(yaml.safe_dump(t))
        helps = [forceplan("--help") for _ in range(a.runs + 1)][1:]
        print(f"forceplan --help: {' '.join(f'{h:.2f}' for h in helps)} s")
        for name, path in (("default pose", task), ("pose [0.65, 0, 0.05]", other)):
            wall, l1 = plan_times(path, d / "plan.json", a.runs)
            print(
                f"tick-drilling (40 forces), {name}: layer 1 "
                f"{' '.join(f'{x:.2f}' for x in l1)} s; whole process "
                f"{' '.join(f'{x:.2f}' for x in wall)} s"
            )
        if a.choose_pose:
            forceplan("tasks", "circle-cutting", "--count", "1", "--seed", "3", "--out", str(d))
            cc = next(d.glob("circle-cutting-*.yaml"))
            wall, l1 = plan_times(cc, d / "cc.json", a.runs, "--choose-pose")
            print(
                f"circle-cutting --choose-pose: layer 1 {' '.join(f'{x:.2f}' for x in l1)} s; "
                f"whole process {' '.join(f'{x:.2f}' for x in wall)} s"
            )


if __name__ == "__main__":
    main()
