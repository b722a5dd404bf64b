"""Where one gripper alone holds the board (hand-computed cases), and the moving-arm
collision check against the full one."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.planner.config import load_defaults
from forceplan.planner.model.board import Board
from forceplan.planner.model.collision import collision_checker
from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.model.robot import load_baxter
from forceplan.planner.regrasp.connect import RegraspPlanner
from forceplan.planner.sequence.problem import default_grasp_set

SIZE = (0.60, 0.40, 0.02)
X = pose_to_se3(np.array([0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0]))  # horizontal board


def _planner(mass: float) -> RegraspPlanner:
    robot = load_baxter()
    d = load_defaults()
    board = Board("box", SIZE, mass)
    grasps = default_grasp_set("box", SIZE, d)
    checker = collision_checker(robot, "box", SIZE)
    return RegraspPlanner(robot, board, grasps, d.wrench_box, checker, np.random.default_rng(0))


def _bimanual_states(n: int) -> list[tuple[dict[str, np.ndarray], dict[str, int]]]:
    """The first n layer-1 pairs (seed 0) of a one-drill task at X: (joints, grasps) each."""
    from forceplan.planner.sequence.problem import Layer1Problem
    from forceplan.planner.task import task_from_dict

    task = task_from_dict(
        {"forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}]}
    )
    problem = Layer1Problem(task)
    pair = problem.sample_pairs(40, np.random.default_rng(0))
    L, R = problem.reach.states["left"], problem.reach.states["right"]
    return [
        ({"left": L[a].q, "right": R[b].q}, {"left": L[a].grasp, "right": R[b].grasp})
        for a, b in pair[:n]
    ]


def _mid_long_edge(rp: RegraspPlanner) -> int:
    """A yaw-0 grasp next to the middle of a long edge, at (0.015, -0.2): the centre of
    mass lies 0.2 m along gripper z and 0.015 m along gripper x."""
    for g in rp.grasps.grasps:
        if abs(g.yaw) < 1e-9 and np.allclose(g.position[:2], [0.015, -0.2], atol=1e-6):
            return g.index
    raise AssertionError("no mid-edge grasp")


def test_light_board_is_held_alone_at_the_mid_edge_while_horizontal() -> None:
    # weight 0.98 N along the board normal (gripper y), lever (0.015, 0, 0.2) m:
    # |Mx| = 0.196 N·m <= 0.3, |Mz| = 0.015 N·m <= 0.1: the grip holds it as it is
    rp = _planner(0.1)
    g = _mid_long_edge(rp)
    assert rp.release_angle(g, X * rp.grasp_se3(g)) < 0.06  # the sphere's spacing
    assert rp.stability.box_ok(X, rp.grasp_se3(g))


def test_heavy_board_must_be_turned_about_81_degrees() -> None:
    # 9.81 N at r = (0.015, 0, 0.2): gravity u (gripper frame) needs
    # |0.2·u_y|·9.81 <= 0.3 (Mx) and |0.2·u_x - 0.015·u_z|·9.81 <= 0.05 (My), so
    # |u_y| <= 0.153: at least acos(0.153) = 81.2° from the horizontal board's u = ±y
    rp = _planner(1.0)
    g = _mid_long_edge(rp)
    assert not rp.stability.box_ok(X, rp.grasp_se3(g))
    good = rp.holding_directions(g)
    assert len(good) > 0
    assert np.all(np.abs(good[:, 1]) <= 0.3 / (0.2 * 9.81) + 1e-9)
    assert np.all(np.abs(0.2 * good[:, 0] - 0.015 * good[:, 2]) <= 0.05 / 9.81 + 1e-9)
    assert np.degrees(rp.release_angle(g, X * rp.grasp_se3(g))) == pytest.approx(81.2, abs=3.0)


def test_heavy_board_directions_refined_to_the_caps_area(monkeypatch) -> None:
    # the 1.0 kg board's directions above are the band |u_y| <= a = 0.153 crossed with the
    # band |n·u| <= b = 0.00510 / |(0.2, 0, -0.015)| = 0.0254, n ⟂ y: for bands this narrow
    # the crossing's area is 8·b·asin(a), a share 2·b·asin(a)/π = 0.248% of the sphere,
    # about 10 points of the 4,000-point sphere: refined until at least
    # MIN_HOLDING_DIRECTIONS are found, within the box scaled by k = REFINED_BOX_SHARE
    # (both bands narrowed by k), and the share is that cap's area
    # (this grip has about 10 directions on the first sphere, above MIN_COARSE_DIRECTIONS:
    # the threshold is raised so that it is refined)
    from forceplan.planner.regrasp import intersection
    from forceplan.planner.regrasp.intersection import (
        MIN_HOLDING_DIRECTIONS,
        REFINED_BOX_SHARE,
        SPHERE_POINTS,
    )

    rp = _planner(1.0)
    g = _mid_long_edge(rp)
    monkeypatch.setattr(intersection, "MIN_COARSE_DIRECTIONS", MIN_HOLDING_DIRECTIONS)
    a = 0.3 / (0.2 * 9.81)
    b = 0.05 / 9.81 / np.hypot(0.2, 0.015)
    assert 2 * b * np.arcsin(a) / np.pi * SPHERE_POINTS < MIN_HOLDING_DIRECTIONS  # too coarse
    k = REFINED_BOX_SHARE
    share = 2 * (k * b) * np.arcsin(k * a) / np.pi
    good = rp.holding_directions(g)
    assert len(good) >= MIN_HOLDING_DIRECTIONS
    assert rp.holding_share(g) == pytest.approx(share, rel=0.1)
    # every refined direction keeps the margin: the moments within k of their bounds
    assert np.all(np.abs(good[:, 1]) <= k * a + 1e-9)
    assert np.all(np.abs(0.2 * good[:, 0] - 0.015 * good[:, 2]) <= k * 0.05 / 9.81 + 1e-9)
    # the light board's grip holds it for a share the first sphere resolves: not refined
    light = _planner(0.1)
    n = len(light.holding_directions(g))
    assert n >= MIN_HOLDING_DIRECTIONS
    assert light.holding_share(g) == pytest.approx(n / SPHERE_POINTS)


@pytest.mark.parametrize("mass", [0.1, 1.0])
def test_nearest_holding_poses_hold(mass: float) -> None:
    rp = _planner(mass)
    g = _mid_long_edge(rp)
    for _ in range(20):
        Y = rp._nearest_holding_pose(g, X)
        assert Y is not None
        assert rp.stability.box_ok(Y, rp.grasp_se3(g))


def test_moving_arm_check_equals_the_full_check() -> None:
    robot = load_baxter()
    c = collision_checker(robot, "box", SIZE)
    rng = np.random.default_rng(3)
    lo, hi = robot.arms["left"].lower, robot.arms["left"].upper
    qr = np.array([-0.6, -0.9, 0.0, 1.8, 0.0, 0.6, 0.0])  # right arm out to the side
    base_left = np.array([0.6, -0.9, 0.0, 1.8, 0.0, 0.6, 0.0])
    assert c.collision(base_left, qr, X) is None
    hits = 0
    for _ in range(150):
        ql = rng.uniform(lo, hi)
        full = c.collision(ql, qr, X)
        fast = c.collision(ql, qr, X, moving="left")
        assert (full is None) == (fast is None), (full, fast)
        hits += full is not None
    assert 0 < hits < 150  # both kinds of states were drawn


def test_batched_corridor_check_agrees_with_the_one_by_one_corridor() -> None:
    from forceplan.planner.regrasp.common import joints_arrays
    from forceplan.planner.regrasp.outer import DEFAULT_START
    from forceplan.planner.sequence.problem import Layer1Problem
    from forceplan.planner.task import task_from_dict

    task = task_from_dict(
        {"forces": [{"kind": "drill", "point": [0.0, 0.0, 0.01], "force": [0, 0, -10.0]}]}
    )
    problem = Layer1Problem(task)
    rp = _planner(0.1)
    side = joints_arrays(DEFAULT_START)
    Xt = pose_to_se3(np.array(task.pose))
    for arm, o in (("left", "right"), ("right", "left")):
        st = problem.reach.states[arm][:40]
        fast = rp.corridors_ok(arm, np.array([s.q for s in st]), Xt, [s.grasp for s in st], side[o])
        for s, f in zip(st, fast, strict=True):
            c = rp.corridor(arm, s.q, Xt, s.grasp)
            ok = c is not None
            if ok:
                for x in (c[len(c) // 2], c[-1]):
                    pair = (x, side[o]) if arm == "left" else (side[o], x)
                    ok = ok and rp.checker.collision(*pair, Xt, frozenset({arm})) is None
            assert f == ok
        assert 0 < fast.sum() < len(st)  # both kinds among the states


def test_release_is_ok_at_once_where_the_holder_holds_alone() -> None:
    # the light board held by the right gripper alone at mid-edge, as above: releasing the
    # other gripper needs no intermediate pose, so the filter passes without sampling
    from forceplan.planner.model.ik import IKOptions

    rp = _planner(0.1)
    g = _mid_long_edge(rp)
    sols = rp.kin["right"].solve(
        (X * rp.grasp_se3(g)).homogeneous[None], np.random.default_rng(0), IKOptions()
    )[0]
    held = [q for q in sols if rp.stable({"right": q}, X, {"right": g})]
    assert held, "some IK solution of the mid-edge grasp holds the light board alone"
    q = {"left": np.zeros(7), "right": held[0]}
    checks = rp.checks
    assert rp.release_ok(q, X, {"left": 0, "right": g}, "right")
    assert rp.checks == checks  # decided by the closed form, no state sampled


def test_intersection_samples_leave_the_free_gripper_a_clear_corridor() -> None:
    # every sample of SampleIntersection lets the free gripper retreat straight out of its
    # grasp (and so approach it): release poses where it cannot were the heavy board's most
    # common failure (two in five, its arm at the edge of its workspace)
    import itertools

    rp = _planner(0.3)
    rp._start_regrasp_budget()
    seen = 0
    for q, g in _bimanual_states(3):
        for first in ([(q, X)], None):
            for qs, Xs in itertools.islice(rp.sample_intersection(g, "left", first=first), 2):
                assert rp.stable(qs, Xs, {"left": g["left"]})
                assert rp._retreat("left", g, qs, Xs) is not None
                seen += 1
    assert seen > 0


def test_turning_about_the_vertical_keeps_a_heavy_board_held_on_the_way() -> None:
    # a rotation about the world's vertical leaves gravity where it is in the gripper's
    # frame: from a pose where one grip holds the 0.4 kg board alone, the first quarter of
    # the candidate poses (turned about the vertical through the grip, shifted) hold it
    # too, and so does every pose of the straight line to them
    from forceplan.planner.regrasp.common import interpolate_se3

    rp = _planner(0.4)
    g = _mid_long_edge(rp)
    G = rp.grasp_se3(g)
    Y = rp._nearest_holding_pose(g, X)
    assert Y is not None and rp.stability.box_ok(Y, G)
    poses = rp._candidate_poses(64, g, Y)
    for Z in poses[:16]:  # n // 4 of them (none leaves the workspace box from here)
        assert np.allclose((Z.rotation @ Y.rotation.T)[2], [0.0, 0.0, 1.0], atol=1e-9)
        for t in np.linspace(0.0, 1.0, 9):
            assert rp.stability.box_ok(interpolate_se3(Y, Z, t), G)


def test_projected_releases_hold_the_heavy_board_alone_and_start_where_the_arms_are() -> None:
    # each projected release (0.4 kg board): the holder's grip alone holds it (exact
    # single-grip check, efforts included), the free gripper is exactly at its grasp, and
    # the projection's joint path starts at the current joints and ends at the release's
    rp = _planner(0.4)
    rp._start_regrasp_budget()
    seen = 0
    for q, g in _bimanual_states(4):
        assert not rp.stable(q, X, {"left": g["left"]})  # heavy: no direct release at x
        for (q1, X1), _, path in rp.projected_releases((q, X), g, "left", n=3):
            assert rp.stable(q1, X1, {"left": g["left"]})
            for arm in ("left", "right"):
                T = rp.kin[arm].pose(q1[arm])
                np.testing.assert_allclose(T, (X1 * rp.grasp_se3(g[arm])).homogeneous, atol=1e-4)
            np.testing.assert_allclose(path[0], np.concatenate([q["left"], q["right"]]))
            np.testing.assert_allclose(path[-1], np.concatenate([q1["left"], q1["right"]]))
            seen += 1
    assert seen > 0


def test_an_empty_intersection_is_sampled_once() -> None:
    # a 20 kg board: its weight (196 N) is beyond the wrench box of one grip at any
    # orientation, so no pose of SampleIntersection holds it alone. The first call samples
    # all pose_tries poses and records the intersection as empty; a later call, from
    # another state, samples none (it still tries its own first states)
    rp = _planner(20.0)
    rp._start_regrasp_budget()
    (q, g), (q2, _) = _bimanual_states(2)
    assert len(rp.holding_directions(g["left"])) == 0
    calls: list[int] = []
    orig = rp._candidate_poses

    def counted(n, *a, **k):
        calls.append(n)
        return orig(n, *a, **k)

    rp._candidate_poses = counted
    assert list(rp.sample_intersection(g, "left", first=[(q, X)])) == []
    assert sum(calls) == rp.options.pose_tries
    assert (g["left"], g["right"], "left") in rp.empty_intersections
    calls.clear()
    assert list(rp.sample_intersection(g, "left", first=[(q2, X)])) == []
    assert calls == []
    # the other holder's intersection is a different one
    assert list(rp.sample_intersection(g, "right")) == []
    assert sum(calls) == rp.options.pose_tries


def test_releases_decided_together_equal_one_at_a_time() -> None:
    # the release filter decides a sequence's releases in one batch of closed chains: the
    # verdicts and the random draws must be those of one release_ok call per state in turn
    states = [(q, g, h) for q, g in _bimanual_states(6) for h in ("left", "right")]
    one = _planner(0.4)
    alone = [one.release_ok(q, X, g, h) for q, g, h in states]
    many = _planner(0.4)
    together = many.releases_ok(states, X)
    assert together == alone
    assert any(alone) and not all(alone)  # both verdicts among the states
    assert many.rng.random() == one.rng.random()  # the same draws, in the same order
    assert many.checks == one.checks


def test_only_barely_resolved_grips_are_refined() -> None:
    # the first 40 grasps: at 1.0 kg most grips have under MIN_COARSE_DIRECTIONS on the
    # first sphere and are refined; at 0.4 kg nearly none (4 of all 348), whose
    # directions then are those of the first sphere itself
    from forceplan.planner.regrasp.intersection import MIN_COARSE_DIRECTIONS, SPHERE_POINTS

    for mass, most in ((1.0, True), (0.4, False)):
        rp = _planner(mass)
        refined = 0
        for g in range(40):
            good, n = rp._holding(g)
            if n > SPHERE_POINTS:
                refined += 1
                assert len(good) > 0
            else:  # left as it was: enough directions on the first sphere
                assert len(good) >= MIN_COARSE_DIRECTIONS
        assert (refined > 20) == most, (mass, refined)
