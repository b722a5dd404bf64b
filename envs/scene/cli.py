"""Command-line hooks of the scene for ``forceplan`` (wired by ``forceplan/cli.py``).

``register(subparsers)`` adds ``render``, ``animate`` and ``simulate``;
``add_bench_agreement(bench_subparsers)`` / ``bench_agreement(args)`` serve
``forceplan bench agreement``. Errors are raised as
:class:`forceplan.planner.errors.ForceplanError` (bad files as ``TaskFileError``) for the
main CLI to print; every file is written atomically.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
from typing import TYPE_CHECKING

from forceplan.planner.argtypes import float_range, int_range, seed
from forceplan.planner.errors import ForceplanError

if TYPE_CHECKING:
    from forceplan.planner.plan_types import Plan

log = logging.getLogger(__name__)


def register(subparsers) -> None:
    """Add ``render``, ``animate`` and ``simulate`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "render",
        help="one PNG per configuration of a plan (MuJoCo)",
        description="Render each configuration of PLAN.json: robot, board, "
        "grasps and that configuration's forces, as DIR/config_NNN.png.",
    )
    p.add_argument("plan", type=Path, metavar="PLAN.json")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--width", type=int_range(16, 8192), default=640)
    p.add_argument("--height", type=int_range(16, 8192), default=480)
    p.set_defaults(func=cmd_render)

    p = subparsers.add_parser(
        "animate",
        help="a GIF of a plan (MuJoCo)",
        description="Play PLAN.json's trajectories (or step through its configurations) as a GIF.",
    )
    p.add_argument("plan", type=Path, metavar="PLAN.json")
    p.add_argument("--out", type=Path, required=True, metavar="plan.gif")
    p.add_argument("--fps", type=int_range(1, 240), default=10)
    p.set_defaults(func=cmd_animate)

    p = subparsers.add_parser(
        "simulate",
        help="check each force of a plan in MuJoCo physics",
        description="Replay each configuration of PLAN.json in MuJoCo against "
        "each of its forces (with gravity), grips as virtual joints "
        "limited by the grasp wrench box; the board must stay within "
        "1 cm and 5 degrees. Exit 1 if any force fails.",
    )
    p.add_argument("plan", type=Path, metavar="PLAN.json")
    p.add_argument("--out", type=Path, default=None, metavar="report.json")
    p.add_argument(
        "--horizon", type=float_range(0.0, 600.0), default=2.0, help="simulated seconds per force"
    )
    p.add_argument(
        "--trajectories",
        action="store_true",
        help="also replay the timed regrasps (joint position control, gravity on) and "
        "report each grip's largest slip against the 1 cm / 5 degree rule",
    )
    p.add_argument(
        "--speed",
        type=float_range(0.01, 10.0),
        default=1.0,
        help="replay speed of --trajectories (0.5: twice as slow as planned)",
    )
    p.set_defaults(func=cmd_simulate)


def add_bench_agreement(bench_subparsers) -> argparse.ArgumentParser:
    """Add ``agreement`` to the ``bench`` subparsers (calls :func:`bench_agreement`)."""
    p = bench_subparsers.add_parser(
        "agreement",
        help="LP stability vs MuJoCo simulation",
        description="Draw (configuration, force) pairs, half LP-stable, "
        "simulate each; write DIR/agreement.json.",
    )
    p.add_argument("--pairs", type=int_range(2), default=300)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.set_defaults(func=bench_agreement)
    return p


def cmd_render(args) -> int:
    """``forceplan render PLAN.json --out DIR``."""
    from forceplan.envs.scene.plan import load_plan
    from forceplan.envs.scene.render import render_plan

    plan = load_plan(args.plan)
    paths = render_plan(plan, args.out, width=args.width, height=args.height)
    for p in paths:
        print(p)
    return 0


def cmd_animate(args) -> int:
    """``forceplan animate PLAN.json --out plan.gif``."""
    from forceplan.envs.scene.plan import load_plan
    from forceplan.envs.scene.render import animate_plan

    plan = load_plan(args.plan)
    print(animate_plan(plan, args.out, fps=args.fps))
    return 0


def simulate_plan(plan: Plan, horizon: float = 2.0) -> list[dict]:
    """One record per (configuration, force) of a plan: stable in simulation, displacement.

    Each force is simulated alone with gravity, at its configuration, for ``horizon`` [s].
    """
    from forceplan.envs.scene.plan import board_of, forces_of
    from forceplan.envs.scene.sim import SimOptions, simulate_configuration

    board = board_of(plan)
    forces = forces_of(plan)
    opts = SimOptions(horizon=horizon)
    out = []
    for ci, cfg in enumerate(plan.configurations):
        for fi in cfg.forces:
            r = simulate_configuration(
                board,
                cfg.object_pose,
                dict(cfg.joint_positions),
                cfg.holding_arms,
                [forces[fi]],
                opts,
            )
            out.append(
                {
                    "configuration": ci,
                    "force": fi,
                    "stable": r.stable,
                    "max_displacement_m": r.max_displacement,
                    "max_rotation_deg": r.max_rotation_deg,
                }
            )
    return out


def cmd_simulate(args) -> int:
    """``forceplan simulate PLAN.json [--out report.json]``; 1 if any force fails."""
    from forceplan.envs.scene.plan import load_plan

    if args.horizon <= 0:
        raise ForceplanError(f"--horizon must be positive, got {args.horizon}")
    plan = load_plan(args.plan)
    if getattr(args, "trajectories", False):
        return _simulate_with_trajectories(args, plan)
    recs = simulate_plan(plan, args.horizon)
    for r in recs:
        print(
            f"configuration {r['configuration']} force {r['force']}: "
            f"{'stable' if r['stable'] else 'FAILS'} "
            f"(moved {1000 * r['max_displacement_m']:.2f} mm, {r['max_rotation_deg']:.2f} deg)"
        )
    ok = all(r["stable"] for r in recs)
    if args.out is not None:
        from forceplan.planner.io import write_atomic

        write_atomic(
            Path(args.out),
            json.dumps({"plan": str(args.plan), "stable": ok, "forces": recs}, indent=1),
        )
    if not ok:
        bad = [f"{r['force']}" for r in recs if not r["stable"]]
        print(f"forces failing in simulation: {', '.join(bad)}")
    return 0 if ok else 1


def _simulate_with_trajectories(args, plan: Plan) -> int:
    """``simulate --trajectories``: the forces, then each timed regrasp replayed; for a
    regrasp outside the rule, the fastest of 1/2, 1/4, 1/8 of ``--speed`` within it."""
    from forceplan.envs.scene.plan import board_of
    from forceplan.envs.scene.replay import passing_speed, replay_trajectory
    from forceplan.planner.errors import TaskFileError

    if not plan.trajectories:
        raise TaskFileError(str(args.plan), "trajectories", "no trajectories to replay")
    for ti, traj in enumerate(plan.trajectories):
        for si, seg in enumerate(traj.segments):
            if any(w.t is None for w in seg.waypoints):
                raise TaskFileError(
                    str(args.plan),
                    f"trajectories[{ti}].segments[{si}]",
                    "waypoints without t: the plan is not timed",
                )
    recs = simulate_plan(plan, args.horizon)
    for r in recs:
        print(
            f"configuration {r['configuration']} force {r['force']}: "
            f"{'stable' if r['stable'] else 'FAILS'} "
            f"(moved {1000 * r['max_displacement_m']:.2f} mm, {r['max_rotation_deg']:.2f} deg)"
        )
    board = board_of(plan)
    regrasps = []
    for traj in plan.trajectories:
        rr = replay_trajectory(board, traj, args.speed).to_dict()
        if not rr["within_rule"]:
            s = args.speed
            rr["passing_speed"] = passing_speed(board, traj, (s / 2, s / 4, s / 8))
        regrasps.append(rr)
        slips = ", ".join(
            f"{a} {1000 * rr['slip_m'][a]:.2f} mm {rr['slip_deg'][a]:.2f} deg" for a in rr["slip_m"]
        )
        print(
            f"regrasp {rr['from']}->{rr['to']} ({rr['duration_s']:.2f} s at speed "
            f"{args.speed:g}): {'within 1 cm / 5 deg' if rr['within_rule'] else 'SLIPS'} "
            f"({slips})"
            + (f"; passes at speed {rr['passing_speed']}" if "passing_speed" in rr else "")
        )
    ok = all(r["stable"] for r in recs) and all(r["within_rule"] for r in regrasps)
    if args.out is not None:
        from forceplan.planner.io import write_atomic

        write_atomic(
            Path(args.out),
            json.dumps(
                {
                    "plan": str(args.plan),
                    "stable": ok,
                    "forces": recs,
                    "speed": args.speed,
                    "regrasps": regrasps,
                },
                indent=1,
            ),
        )
    return 0 if ok else 1


def bench_agreement(args) -> int:
    """``forceplan bench agreement --pairs N --seed S --out DIR``."""
    from forceplan.envs.scene.agreement import run_agreement

    if args.pairs < 2:
        raise ForceplanError(f"--pairs must be at least 2, got {args.pairs}")
    s = run_agreement(args.pairs, args.seed, Path(args.out), progress=True)
    print(
        f"{s['pairs']} pairs, agreement {100 * s['agreement']:.1f}% "
        f"({len(s['disagreements'])} disagreements); wrote {Path(args.out) / 'agreement.json'}"
    )
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m forceplan.envs.scene.cli``) for testing the hooks."""
    import sys

    parser = argparse.ArgumentParser(prog="forceplan-scene")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    bench = sub.add_parser("bench").add_subparsers(dest="bench", required=True)
    add_bench_agreement(bench)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except ForceplanError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
