"""The collision checker: hand cases, and the broadphase against the exhaustive pair loop."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from forceplan.planner.model.board import Board
from forceplan.planner.model.collision import CollisionChecker
from forceplan.planner.model.robot import Baxter


@pytest.fixture(scope="module")
def checker() -> CollisionChecker:
    return CollisionChecker(Baxter(), Board("box", (0.60, 0.40, 0.02), 1.0))


def _mid(c: CollisionChecker, arm: str) -> np.ndarray:
    a = c.robot.arms[arm]
    return (a.lower + a.upper) / 2


def _exhaustive(c: CollisionChecker, ql: np.ndarray, qr: np.ndarray, X: pin.SE3, exempt, moving):
    """Every active pair, one by one (pinocchio's plain loop), in the checker's mode."""
    c.collision(ql, qr, X, exempt, moving)  # sets the placements and the active pairs
    return bool(pin.computeCollisions(c.gm, c.gd, False))


def test_board_hand_cases(checker: CollisionChecker) -> None:
    ql, qr = _mid(checker, "left"), _mid(checker, "right")
    assert checker.collision(ql, qr, None) is None  # mid-range posture, no board: free
    # the board inside the torso (base origin) collides with it
    inside = checker.collision(ql, qr, pin.SE3(np.eye(3), np.zeros(3)))
    assert inside is not None and "board" in inside
    # the board sunk into the table (top at z = -0.10, from x = 0.45 m)
    sunk = checker.collision(ql, qr, pin.SE3(np.eye(3), np.array([0.85, 0.0, -0.12])))
    assert sunk is not None and "table" in sunk
    # the board 2 m overhead touches nothing
    assert checker.collision(ql, qr, pin.SE3(np.eye(3), np.array([0.6, 0.0, 2.0]))) is None


def test_no_pair_of_two_fixed_geometries_is_checked(checker: CollisionChecker) -> None:
    m, gm = checker.model, checker.gm

    def fixed(i: int) -> bool:
        if i == checker.board_id:
            return False
        go = gm.geometryObjects[i]
        return go.parentJoint == 0 and m.frames[go.parentFrame].parentJoint == 0

    for j, p in enumerate(gm.collisionPairs):
        if fixed(p.first) and fixed(p.second):
            assert not checker._base[j], (gm.geometryObjects[p.first].name, p.second)


def test_broadphase_agrees_with_the_exhaustive_loop(checker: CollisionChecker) -> None:
    rng = np.random.default_rng(7)
    lo = {a: checker.robot.arms[a].lower for a in ("left", "right")}
    hi = {a: checker.robot.arms[a].upper for a in ("left", "right")}
    modes = [(frozenset(), None), (frozenset({"left"}), "left"), (frozenset({"right"}), None)]
    hits = 0
    for k in range(150):
        ql, qr = rng.uniform(lo["left"], hi["left"]), rng.uniform(lo["right"], hi["right"])
        X = pin.SE3(pin.exp3(rng.normal(0, 1, 3)), rng.uniform([0.2, -0.6, -0.2], [1.0, 0.6, 0.6]))
        exempt, moving = modes[k % 3]
        fast = checker.collision(ql, qr, X, exempt, moving)
        assert (fast is not None) == _exhaustive(checker, ql, qr, X, exempt, moving)
        hits += fast is not None
    assert 20 < hits < 130  # both verdicts occur in the sample


@pytest.mark.slow
def test_collision_geometry_alone_is_the_full_builds(
    checker: CollisionChecker, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The checker builds the URDF's collision geometry alone (no visual meshes); a checker
    whose geometry comes from the full build (collision and visual) has the same objects,
    pairs and verdicts."""

    def full_build(model, urdf, kind, package_dirs):  # noqa: ANN001, ANN202
        assert kind == pin.GeometryType.COLLISION
        return pin.buildModelsFromUrdf(urdf, package_dirs=package_dirs)[1]

    monkeypatch.setattr(pin, "buildGeomFromUrdf", full_build)
    full = CollisionChecker(Baxter(), Board("box", (0.60, 0.40, 0.02), 1.0))
    names = [g.name for g in checker.gm.geometryObjects]
    assert names == [g.name for g in full.gm.geometryObjects]
    pairs = [(p.first, p.second) for p in checker.gm.collisionPairs]
    assert pairs == [(p.first, p.second) for p in full.gm.collisionPairs]
    rng = np.random.default_rng(3)
    lo = {a: checker.robot.arms[a].lower for a in ("left", "right")}
    hi = {a: checker.robot.arms[a].upper for a in ("left", "right")}
    X = pin.SE3(np.eye(3), np.array([0.62, 0.0, 0.15]))
    hits = 0
    for _ in range(200):
        ql, qr = rng.uniform(lo["left"], hi["left"]), rng.uniform(lo["right"], hi["right"])
        got = checker.collision(ql, qr, X)
        assert got == full.collision(ql, qr, X)
        hits += got is not None
    assert 20 < hits < 190  # both verdicts occur


def test_approach_corridor_hand_cases_and_the_far_gripper_shortcut() -> None:
    """On the approach line behind the grasp: inside up to its depth (and the lateral
    tolerance), outside beyond, beside it or turned; grippers anywhere near and far get the
    answer of the definition (the composed relative pose)."""
    from forceplan.planner.model.collision import in_approach_corridor

    G = pin.SE3(pin.exp3(np.array([0.3, -0.2, 1.0])), np.array([0.1, -0.05, 0.01]))

    def back(z: float, x: float = 0.0, turn: float = 0.0) -> pin.SE3:
        return G * pin.SE3(pin.exp3(np.array([0.0, 0.0, turn])), np.array([x, 0.0, z]))

    assert in_approach_corridor(back(0.0), G, 0.05)
    assert in_approach_corridor(back(-0.05), G, 0.05)
    assert in_approach_corridor(back(-0.054), G, 0.05)  # within the 5 mm tolerance
    assert not in_approach_corridor(back(-0.056), G, 0.05)
    assert not in_approach_corridor(back(0.006), G, 0.05)  # past the grasp
    assert not in_approach_corridor(back(-0.02, x=0.006), G, 0.05)
    assert not in_approach_corridor(back(-0.02, turn=0.06), G, 0.05)

    def definition(g: pin.SE3, depth: float) -> bool:
        rel = G.inverse() * g
        p = rel.translation
        return bool(
            np.linalg.norm(pin.log3(rel.rotation)) <= 0.05
            and np.hypot(p[0], p[1]) <= 0.005
            and -depth - 0.005 <= p[2] <= 0.005
        )

    rng = np.random.default_rng(3)
    hits = 0
    for k in range(3000):
        scale = (0.004, 0.03, 0.3)[k % 3]
        g = back(-0.05 * rng.uniform(-0.2, 1.2)) * pin.SE3(
            pin.exp3(rng.normal(0.0, 0.02, 3)), rng.normal(0.0, scale, 3)
        )
        got = in_approach_corridor(g, G, 0.05)
        assert got == definition(g, 0.05)
        hits += got
    assert 50 < hits < 2950  # both answers were exercised
