"""Timed regrasps of planned plans replayed in MuJoCo: how many stay within 1 cm / 5 deg?

Usage: python benchmarks/replay_regrasps.py PLAN.json [PLAN.json ...] [--speed 1.0]
       [--out FILE]

For every trajectory of every (timed) plan: its duration (the robot's time for that
regrasp), the largest slip in each grip at ``--speed`` (1: the TOPP-RA times), and, for a
regrasp outside the rule, the fastest of speed/2, /4, /8 within it
(:mod:`forceplan.envs.scene.replay`). Prints one line per regrasp and the pass rate per
object mass; ``--out`` writes the records as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "osmesa")

from forceplan.envs.scene.replay import passing_speed, replay_trajectory  # noqa: E402
from forceplan.planner.plan import load_plan  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("plans", nargs="+", type=Path)
    ap.add_argument("--speed", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    recs = []
    for p in a.plans:
        plan = load_plan(p)
        board = plan.task_model().board
        for traj in plan.trajectories or ():
            r = replay_trajectory(board, traj, a.speed).to_dict()
            r.update(plan=str(p), mass=board.mass, slowdown=traj.extra.get("slowdown"))
            if not r["within_rule"]:
                s = a.speed
                r["passing_speed"] = passing_speed(board, traj, (s / 2, s / 4, s / 8))
            recs.append(r)
            print(
                f"{p.name} {r['from']}->{r['to']} {r['duration_s']:.2f} s "
                f"slip {json.dumps(r['slip_m'])} m {json.dumps(r['slip_deg'])} deg "
                f"{'ok' if r['within_rule'] else 'SLIPS, passes at ' + str(r['passing_speed'])}",
                flush=True,
            )
    for m in sorted({r["mass"] for r in recs}):
        rs = [r for r in recs if r["mass"] == m]
        ok = sum(r["within_rule"] for r in rs)
        dur = sum(r["duration_s"] for r in rs) / len(rs)
        print(f"mass {m} kg: {ok}/{len(rs)} regrasps within the rule; mean {dur:.1f} s each")
    if a.out:
        a.out.write_text(json.dumps(recs, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
