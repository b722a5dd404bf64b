"""Agreement of the LP stability check (Eq. 1) with the MuJoCo simulation.

:func:`run_agreement` draws (configuration, force) pairs on the default board
pose, stable and unstable by the LP in equal numbers, simulates each with
:func:`forceplan.envs.scene.sim.simulate_configuration` and compares verdicts. The LP is
the authority; a disagreement is reported with the pair's *LP margin*: the
largest scale s such that gravity + s·force is still stable (bisection with
the LP; s > 1 means the LP calls the pair stable). Disagreements cluster at
margins near 1, where the simulation's verdict depends on its horizon, servo
stiffness and the soft constraints (see the module doc of :mod:`forceplan.envs.scene.sim`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from forceplan.envs.scene.sim import SimOptions, TaskForce, simulate_configuration
from forceplan.planner.config import load_defaults
from forceplan.planner.io import write_json
from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import pose_to_se3, se3_to_pose
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.model.ik import ArmKinematics
from forceplan.planner.model.robot import ARMS, load_baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.lp import ConfigurationCheck, Grip, force_wrench

log = logging.getLogger(__name__)

DEFAULT_POSE = (0.70, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Pair:
    """One drawn (configuration, force) pair and its verdicts.

    Attributes:
        mass: Board mass [kg].
        holding: Holding arms.
        grasps: {arm: pose_in_object [x y z qx qy qz qw]}.
        joint_positions: Arm joint angles {name: rad}.
        kind: ``drill`` or ``cut``.
        point: Object frame [m].
        force: Object frame [N].
        lp_stable: LP verdict (gravity + force).
        lp_margin: Largest s with gravity + s·force LP-stable (capped at ``MARGIN_CAP``).
        sim_stable: Simulation verdict.
        sim_displacement: Largest board displacement [m].
        sim_rotation_deg: Largest board rotation [deg].
    """

    mass: float
    holding: tuple[str, ...]
    grasps: dict
    joint_positions: dict
    kind: str
    point: tuple[float, float, float]
    force: tuple[float, float, float]
    lp_stable: bool
    lp_margin: float
    sim_stable: bool
    sim_displacement: float
    sim_rotation_deg: float


MARGIN_CAP = 20.0


def lp_margin(
    check: ConfigurationCheck,
    gravity: np.ndarray,
    wrench: np.ndarray,
    cap: float = MARGIN_CAP,
    tol: float = 1e-3,
) -> float:
    """Largest s in [0, cap] with ``gravity + s·wrench`` LP-stable (0 if gravity alone is not).

    The stable wrenches form a convex set, so the stable scales are an interval
    containing 0 when gravity alone is stable; bisection to ``tol`` (relative).
    """
    if not check.check(gravity[None])[0]:
        return 0.0
    if check.check((gravity + cap * wrench)[None])[0]:
        return cap
    lo, hi = 0.0, cap
    while hi - lo > tol * max(1.0, lo):
        mid = 0.5 * (lo + hi)
        if check.check((gravity + mid * wrench)[None])[0]:
            lo = mid
        else:
            hi = mid
    return lo


def make_configuration(
    board: Board, pose, grasps: dict, rng: np.random.Generator, box: WrenchBox | None = None
) -> tuple[dict[str, float], ConfigurationCheck]:
    """Joint positions (by IK) and the LP check of a configuration.

    Args:
        board: The board (its mass is not used here).
        pose: Board pose in ``base`` [x y z qx qy qz qw].
        grasps: {arm: object_T_gripper (pin.SE3)}.
        rng: Source of the IK restarts.
        box: Grasp wrench box.

    Returns:
        ({joint name: rad}, ConfigurationCheck of the holding grips).

    Raises:
        ValueError: An arm cannot reach its grasp.
    """
    robot = load_baxter()
    box = box or load_defaults().wrench_box
    X = pose_to_se3(np.asarray(pose, dtype=float))
    jp: dict[str, float] = {}
    grips = []
    for arm, g in grasps.items():
        sols = ArmKinematics(robot, arm).solve((X * g).homogeneous[None], rng)[0]
        if not sols:
            raise ValueError(f"the {arm} arm cannot reach its grasp")
        q = sols[0]
        jp.update(zip(robot.arms[arm].joint_names, map(float, q), strict=True))
        grips.append(Grip(g, robot.gripper_jacobian(arm, q), robot.arms[arm].effort))
    return jp, ConfigurationCheck(grips, box)


def _draw_force(board: Board, rng: np.random.Generator) -> tuple[str, np.ndarray, np.ndarray]:
    """A drill (10-15 N along ∓z) or a cut (30-60 N in the plane) at a point 5 cm inside the edge."""
    while True:
        xy = rng.uniform(-0.5, 0.5, 2) * np.asarray(
            board.size[:2] if board.shape == "box" else (2 * board.size[0],) * 2
        )
        if board.inset(xy, 0.05):
            break
    t = board.thickness / 2
    if rng.random() < 0.5:
        s = 1.0 if rng.random() < 0.8 else -1.0  # mostly drilling from above
        return (
            "drill",
            np.array([xy[0], xy[1], s * t]),
            np.array([0.0, 0.0, -s * rng.uniform(10, 15)]),
        )
    a = rng.uniform(0, 2 * np.pi)
    return (
        "cut",
        np.array([xy[0], xy[1], t]),
        rng.uniform(30, 60) * np.array([np.cos(a), np.sin(a), 0.0]),
    )


def _reachable(robot, grasp_set: GraspSet, pose: np.ndarray, rng: np.random.Generator) -> dict:
    """{arm: {grasp index: q (7,)}} for the grasps each arm reaches at the pose."""
    X = pose_to_se3(pose)
    out: dict[str, dict[int, np.ndarray]] = {}
    targets = np.array([(X * g.se3).homogeneous for g in grasp_set.grasps])
    for arm in ARMS:
        sols = ArmKinematics(robot, arm).solve(targets, rng)
        out[arm] = {i: s[0] for i, s in enumerate(sols) if s}
        log.info("%s arm reaches %d of %d grasps", arm, len(out[arm]), len(grasp_set))
    return out


def run_agreement(
    pairs: int,
    seed: int,
    out_dir: Path,
    options: SimOptions | None = None,
    unimanual_fraction: float = 0.3,
    masses: tuple[float, ...] = (0.1, 1.0),
    progress: bool = False,
) -> dict:
    """Draw pairs, balanced LP-stable / LP-unstable, simulate each, write ``agreement.json``.

    Args:
        pairs: Number of pairs (half LP-stable, half LP-unstable).
        seed: Seed of the ``numpy.random.Generator`` drawing everything.
        out_dir: Folder of ``agreement.json`` (created; written atomically).
        options: Simulation options (default :class:`SimOptions`).
        unimanual_fraction: Share of configurations held by one gripper.
        masses: Board masses drawn from [kg].
        progress: Show a tqdm progress bar.

    Returns:
        {pairs, agreement, lp_stable, sim_stable, disagreements: [records], seconds, options}.
    """
    options = options or SimOptions()
    rng = np.random.default_rng(seed)
    robot = load_baxter()
    box = load_defaults().wrench_box
    pose = np.asarray(DEFAULT_POSE, dtype=float)
    shape_board = Board("box", load_defaults().box_size, masses[0])
    gs = GraspSet(
        shape_board,
        spacing=0.05,
        corner_margin=0.04,
        yaws_deg=(-45.0, 0.0, 45.0),
        flips=(1, -1),
        min_separation=0.12,
    )
    reach = _reachable(robot, gs, pose, rng)
    want = {True: pairs - pairs // 2, False: pairs // 2}
    got = {True: 0, False: 0}
    records: list[Pair] = []
    t0 = time.perf_counter()
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=pairs, desc="agreement", unit="pair")
    draws = 0
    while got[True] < want[True] or got[False] < want[False]:
        draws += 1
        if draws > 200 * max(1, pairs):
            raise RuntimeError("could not draw balanced pairs")
        board = Board("box", shape_board.size, float(rng.choice(masses)))
        if rng.random() < unimanual_fraction:
            arm = ARMS[int(rng.integers(2))]
            if not reach[arm]:
                continue
            held = {arm: int(rng.choice(list(reach[arm])))}
        else:
            if not reach["left"] or not reach["right"]:
                continue
            li = int(rng.choice(list(reach["left"])))
            ri = int(rng.choice(list(reach["right"])))
            if not gs.compatible(li, ri):
                continue
            held = {"left": li, "right": ri}
        grips = []
        jp: dict[str, float] = {}
        for arm, gi in held.items():
            q = reach[arm][gi]
            jp.update(zip(robot.arms[arm].joint_names, map(float, q), strict=True))
            grips.append(
                Grip(gs.grasps[gi].se3, robot.gripper_jacobian(arm, q), robot.arms[arm].effort)
            )
        check = ConfigurationCheck(grips, box)
        gravity = board.gravity_wrench(pose)
        kind, point, force = _draw_force(board, rng)
        w = force_wrench(point, force)
        margin = lp_margin(check, gravity, w)
        if margin <= 0.0:
            continue  # gravity alone breaks the grasp: never a configuration of a plan
        lp = bool(check.check((gravity + w)[None])[0])
        if got[lp] >= want[lp]:
            continue
        got[lp] += 1
        res = simulate_configuration(
            board, pose, jp, tuple(held), [TaskForce(tuple(point), tuple(force))], options
        )
        records.append(
            Pair(
                mass=board.mass,
                holding=tuple(held),
                grasps={a: se3_to_pose(gs.grasps[i].se3) for a, i in held.items()},
                joint_positions=jp,
                kind=kind,
                point=tuple(map(float, point)),
                force=tuple(map(float, force)),
                lp_stable=lp,
                lp_margin=float(margin),
                sim_stable=res.stable,
                sim_displacement=float(res.max_displacement),
                sim_rotation_deg=float(res.max_rotation_deg),
            )
        )
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    agree = [r.lp_stable == r.sim_stable for r in records]
    dis = [_record(r) for r, a in zip(records, agree, strict=True) if not a]
    summary = {
        "pairs": len(records),
        "agreement": float(np.mean(agree)) if records else float("nan"),
        "lp_stable": int(sum(r.lp_stable for r in records)),
        "sim_stable": int(sum(r.sim_stable for r in records)),
        "disagreements": dis,
        "seconds": time.perf_counter() - t0,
        "seed": seed,
        "options": {
            k: (v if not isinstance(v, WrenchBox) else asdict(v))
            for k, v in asdict(options).items()
        },
    }
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "agreement.json", {**summary, "records": [_record(r) for r in records]})
    return summary


def _record(r: Pair) -> dict:
    d = asdict(r)
    d["holding"] = list(r.holding)
    return d


__all__ = ["MARGIN_CAP", "Pair", "lp_margin", "make_configuration", "run_agreement"]
