"""Wall time of ``bench regrasps`` with ``--jobs 1`` against Ray with 2 workers (and
``--jobs 2``), and whether the records are the same (timings aside).

    python benchmarks/dispatch_speedup.py --tasks 4 [--ray-address ADDR]

Without ``--ray-address`` the Ray run starts (and times) a local instance of 2 CPUs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run(out: Path, extra: list[str], a: argparse.Namespace) -> float:
    cmd = [sys.executable, "-m", "forceplan", "bench", "regrasps", "--tasks", str(a.tasks),
           "--seed", str(a.seed), "--categories", a.categories, "--no-density-check",
           "--out", str(out), *extra]  # fmt: skip
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _records(out: Path) -> list[dict]:
    rs = json.loads((out / "results.json").read_text())
    return [{k: v for k, v in r.items() if k != "timing_s"} for r in rs]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--tasks", type=int, default=4, help="tasks per category")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--categories", default="random-drilling,tick-drilling,drilling-cutting")
    p.add_argument("--ray-address", default=None)
    a = p.parse_args()
    ray = ["--backend", "ray", "--jobs", "2"]
    if a.ray_address:
        ray += ["--ray-address", a.ray_address]
    with tempfile.TemporaryDirectory() as d:
        runs = {"--jobs 1": [], "--jobs 2": ["--jobs", "2"], "ray, 2 workers": ray}
        # a first run warms the disk cache (IK tables) so that no run pays for it
        _run(Path(d) / "warm", [], a)
        times = {
            name: _run(Path(d) / str(i), extra, a) for i, (name, extra) in enumerate(runs.items())
        }
        same = [_records(Path(d) / str(i)) == _records(Path(d) / "0") for i in range(len(runs))]
    n = a.tasks * len(a.categories.split(","))
    print(f"bench regrasps, {n} tasks (3 planners each), seed {a.seed}:")
    for (name, t), s in zip(times.items(), same, strict=True):
        print(
            f"  {name:16s} {t:7.1f} s  speed-up {times['--jobs 1'] / t:4.2f}  "
            f"records identical to --jobs 1: {s}"
        )


if __name__ == "__main__":
    main()
