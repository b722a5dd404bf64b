"""The MuJoCo scene: model, pictures, the physics check of stability, CLI hooks."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco  # a required dependency: tests/conftest.py selects headless OpenGL before it
import numpy as np
import pinocchio as pin
import pytest

from forceplan.envs.scene.agreement import lp_margin, make_configuration
from forceplan.envs.scene.model import build_model, set_joint_positions
from forceplan.envs.scene.render import render_plan, render_rgb
from forceplan.envs.scene.sim import TaskForce, simulate_configuration
from forceplan.planner.model.board import Board
from forceplan.planner.model.geometry import se3_to_pose
from forceplan.planner.model.grasps import grasp_rotation
from forceplan.planner.model.robot import load_baxter
from forceplan.planner.plan_types import Plan
from forceplan.planner.stability.lp import force_wrench

POSE = [0.70, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0]


def _grasp(p, inward, flip=1) -> pin.SE3:
    return pin.SE3(grasp_rotation(np.asarray(inward, float), flip, 0.0), np.asarray(p, float))


#: Two grippers at the midpoints of the long edges (y = ±0.2) of the 0.6 x 0.4 board.
GRASPS = {"left": _grasp([0, 0.2, 0], [0, -1, 0]), "right": _grasp([0, -0.2, 0], [0, 1, 0])}


@pytest.fixture(scope="module")
def config():
    jp, check2 = make_configuration(
        Board("box", (0.6, 0.4, 0.02), 0.1), POSE, GRASPS, np.random.default_rng(0)
    )
    _, check1 = make_configuration(
        Board("box", (0.6, 0.4, 0.02), 0.1),
        POSE,
        {"left": GRASPS["left"]},
        np.random.default_rng(0),
    )
    return jp, check2, check1


def _lp(check, board, forces=()):
    w = board.gravity_wrench(POSE) + sum(
        (force_wrench(f.point, f.force) for f in forces), np.zeros(6)
    )
    return bool(check.check(w[None])[0])


def test_scene_compiles_and_matches_pinocchio_kinematics():
    m = build_model()
    assert m.nu == 0 and m.neq == 2
    d = mujoco.MjData(m)
    robot = load_baxter()
    q = np.random.default_rng(1).uniform(-1, 1, 7)
    set_joint_positions(m, d, dict(zip(robot.arms["right"].joint_names, q, strict=True)))
    mujoco.mj_kinematics(m, d)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "right_gripper")
    T = robot.gripper_pose("right", q)
    np.testing.assert_allclose(d.xpos[b], T.translation, atol=1e-6)
    np.testing.assert_allclose(d.xmat[b].reshape(3, 3), T.rotation, atol=1e-6)


def test_render_rgb_is_nonblank(config):
    jp, _, _ = config
    img = render_rgb(
        jp,
        POSE,
        [{"point": [0.1, 0.05, 0.01], "force": [0, 0, -12.0]}],
        grasps={a: se3_to_pose(g) for a, g in GRASPS.items()},
        width=160,
        height=120,
    )
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    assert img.std() > 10.0 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_light_board_two_grippers_stays_put(config):
    jp, check2, _ = config
    board = Board("box", (0.6, 0.4, 0.02), 0.1)
    assert _lp(check2, board)
    r = simulate_configuration(board, POSE, jp, ("left", "right"))
    assert r.stable and r.max_displacement < 1e-3 and r.max_rotation_deg < 0.5


def test_heavy_board_one_gripper_far_from_com_falls(config):
    jp, _, check1 = config
    board = Board("box", (0.6, 0.4, 0.02), 1.0)
    assert not _lp(check1, board)  # 9.81 N x 0.2 m = 2 N·m >> 0.3 N·m
    r = simulate_configuration(board, POSE, jp, ("left",))
    assert not r.stable


def test_palm_bears_a_push_but_fingers_do_not_hold_a_pull(config):
    """SPEC §1: 50 N into the palm of one gripper is resisted; the same load pulling out is not."""
    jp, _, check1 = config
    board = Board("box", (0.6, 0.4, 0.02), 0.1)
    # left gripper at (0, 0.2, 0), z along -y of the board: pushing into the palm is +y
    push = [TaskForce((0.0, 0.19, 0.0), (0.0, 50.0, 0.0))]
    pull = [TaskForce((0.0, 0.19, 0.0), (0.0, -50.0, 0.0))]
    assert _lp(check1, board, push) and not _lp(check1, board, pull)
    assert simulate_configuration(board, POSE, jp, ("left",), push).stable
    assert not simulate_configuration(board, POSE, jp, ("left",), pull).stable


def test_60n_pull_out_of_two_grippers_fails(config):
    jp, check2, _ = config
    board = Board("box", (0.6, 0.4, 0.02), 0.1)
    f = [TaskForce((0.0, 0.0, 0.0), (60.0, 0.0, 0.0))]  # along the grippers' x: 2 x 13 N < 60 N
    assert not _lp(check2, board, f)
    assert not simulate_configuration(board, POSE, jp, ("left", "right"), f).stable


def test_lp_margin_brackets_the_boundary(config):
    _, check2, _ = config
    board = Board("box", (0.6, 0.4, 0.02), 0.1)
    g = board.gravity_wrench(POSE)
    w = force_wrench([0.0, 0.0, 0.0], [60.0, 0.0, 0.0])
    s = lp_margin(check2, g, w)
    assert 0.2 < s < 1.0
    assert (
        check2.check((g + 0.99 * s * w)[None])[0] and not check2.check((g + 1.02 * s * w)[None])[0]
    )


def _plan(jp) -> dict:
    return {
        "format": "forceplan.plan/1",
        "task": {
            "object": {"shape": "box", "size": [0.6, 0.4, 0.02], "mass": 0.1, "com": [0, 0, 0]},
            "pose": POSE,
            "forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0.0, 0.0, -10.0]}],
        },
        "planner": "min-regrasp",
        "seed": 0,
        "configurations": [
            {
                "forces": [0],
                "object_pose": POSE,
                "joint_positions": jp,
                "grasps": {a: {"pose_in_object": se3_to_pose(g)} for a, g in GRASPS.items()},
            }
        ],
        "gripper_moves": 0,
    }


def test_plan_renders_to_png(config, tmp_path: Path):
    jp, _, _ = config
    paths = render_plan(Plan.from_dict(_plan(jp)), tmp_path / "pics", width=160, height=120)
    assert [p.name for p in paths] == ["config_000.png"]
    assert paths[0].stat().st_size > 1000
    from PIL import Image

    assert Image.open(paths[0]).size == (160, 120)


def test_cli_simulate_and_bad_file(config, tmp_path: Path, capsys):
    from forceplan.envs.scene.cli import main

    jp, _, _ = config
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(_plan(jp)))
    report = tmp_path / "report.json"
    assert main(["simulate", str(plan), "--out", str(report), "--horizon", "1.0"]) == 0
    rep = json.loads(report.read_text())
    assert rep["stable"] and rep["forces"][0]["stable"]
    assert main(["render", str(tmp_path / "missing.json"), "--out", str(tmp_path / "x")]) == 2
    assert "missing.json" in capsys.readouterr().err
    bad = _plan(jp)
    bad["configurations"][0]["object_pose"] = [0.7, 0, 0.05, 0, 0, 0, 2.0]
    plan.write_text(json.dumps(bad))
    assert main(["simulate", str(plan)]) == 2
    assert "object_pose" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


#: The README's figure: the simulation agrees with the LP on 99.0% of 300 pairs.
CLAIMED_AGREEMENT = 0.99


def min_agreements(n: int, p: float, false_alarm: float = 1e-3) -> int:
    """The most agreements k such that, if the true rate is p, fewer than k of n pairs
    agree with probability at most ``false_alarm`` (one-sided binomial bound)."""
    from scipy.stats import binom

    return max(k for k in range(n + 1) if binom.cdf(k - 1, n, p) <= false_alarm)


def test_min_agreements_bound():
    assert min_agreements(10, 0.99) == 8  # P(X <= 7) = 1.1e-4, P(X <= 8) = 4.3e-3
    assert min_agreements(50, 0.99) == 46
    assert min_agreements(300, 0.99) == 290


@pytest.mark.slow
def test_agreement_benchmark_small(tmp_path: Path):
    """The claimed agreement, on as many pairs as fit in ~12 s: at 99% on 50 pairs, fewer
    than 46 agreements happen with probability below 1e-3."""
    from forceplan.envs.scene.agreement import run_agreement

    n = 50
    s = run_agreement(n, 3, tmp_path)
    assert s["pairs"] == n
    rec = json.loads((tmp_path / "agreement.json").read_text())
    assert len(rec["records"]) == n and sum(r["lp_stable"] for r in rec["records"]) == n // 2
    agree = sum(r["lp_stable"] == r["sim_stable"] for r in rec["records"])
    assert s["agreement"] == pytest.approx(agree / n)
    assert agree >= min_agreements(n, CLAIMED_AGREEMENT), (agree, s["disagreements"])


def test_gif_frames_follow_the_chain():
    # trajectory from/to index Q = (q_0, q_1 ...): q_k is configurations[k - 1], q_0 the start
    from forceplan.envs.scene.render import _frames_of_plan
    from forceplan.planner.plan import load_plan

    p = load_plan(Path(__file__).parents[2] / "fixtures" / "light_drills_with_start.plan.json")
    frames = _frames_of_plan(p, 2)
    t0 = p.trajectories[0]
    first = t0.segments[0].waypoints[0]
    assert frames[0][0] == dict(first.joint_positions)  # the start: no configuration held
    n0 = sum(len(s.waypoints) for s in t0.segments)
    c0, last = p.configurations[0], p.configurations[-1]
    assert [f[0] for f in frames[n0 : n0 + 4]] == [dict(c0.joint_positions)] * 4
    assert [f[0] for f in frames[-4:]] == [dict(last.joint_positions)] * 4
    assert frames[-1][2] and len(frames[-1][2]) == len(last.forces)


def test_configuration_from_plan(config):
    from forceplan.envs.scene.plan import configuration_from_plan

    jp, _, _ = config
    board, pose, joints, holding, forces = configuration_from_plan(Plan.from_dict(_plan(jp)), 0)
    assert board.shape == "box" and pose == POSE and joints == jp
    assert holding == ("left", "right") and forces == [
        TaskForce((0.0, 0.0, 0.01), (0.0, 0.0, -10.0))
    ]
