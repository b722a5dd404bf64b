"""Every implementation of Eq. 1 against the ``linprog`` reference, on the real robot.

One parametrised test, :func:`test_implementation_agrees_with_linprog`, runs every
implementation through the common interface
(:class:`forceplan.planner.stability.base.StabilityCheck`) on the same case blocks, and its
native API (the planners' hot paths) where it has one. The cases are the Baxter's IK arm states at the default pose x (one grip or a
compatible pair), against wrenches of the task families (drills normal to the board,
cuts in its plane) and generic ones, and, for the gravity-only check of the regrasp
planner, against the weight of boards of many masses at many orientations; once with
the URDF's joint effort limits (which seldom bind on these loads) and once with them
scaled down so that the joint torques decide many cases. The exact implementations
must give the reference's verdicts; the bounds (zonotope, grasp line, family
polytopes, one grip's box) only the direction they promise, and where they decide.
Hand cases, among the blocks and in the tests below, pin answers known without any
solver.
"""

from __future__ import annotations

import copy
import pickle
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin
import pytest

from forceplan.envs.polytopes import PolytopeCheck, board_families
from forceplan.envs.slots import EnvStabilityTable, EnvTableCheck
from forceplan.planner.config import load_defaults
from forceplan.planner.model.board import Board
from forceplan.planner.model.grasps import grasp_rotation
from forceplan.planner.model.robot import Baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.stability.base import ConservativeCheck, StabilityCheck
from forceplan.planner.stability.gravity import GravityStability
from forceplan.planner.stability.lp import (
    ConfigurationCheck,
    Grip,
    HighsCheck,
    LinprogCheck,
    force_wrench,
    is_stable_linprog,
)
from forceplan.planner.stability.table import StabilityTable, TableCheck
from forceplan.planner.stability.zonotope import ZonotopeCheck, pair_facets, pair_geometry
from forceplan.planner.task import Force, Task

N_PAIRS, N_SINGLE = 24, 40
#: Effort-limit factors of the second case set, for two grips and for one: much of what
#: the boxes allow is then too much for the arms (a single grip carries small loads only).
WEAK, WEAK_SINGLE = 0.03, 0.01


@dataclass(frozen=True)
class Block:
    """Cases for the common interface: every configuration against every wrench.

    Attributes:
        name: What the block holds.
        configs: n configurations (one or two grips each).
        wrenches: Shape (m, 6) [N, N·m], object frame, weight included.
        ref: The reference verdicts (``is_stable_linprog``). Shape (n, m) bool.
        expected: Verdicts known by hand, where they are. Shape (n, m) bool, or None.
    """

    name: str
    configs: list[list[Grip]]
    wrenches: np.ndarray
    ref: np.ndarray
    expected: np.ndarray | None = None


def _reference(configs: list[list[Grip]], wrenches: np.ndarray, box: WrenchBox) -> np.ndarray:
    return np.array([[is_stable_linprog(g, w, box) for w in wrenches] for g in configs])


@dataclass
class Cases:
    """Random cases at the default pose and their reference verdicts.

    Attributes:
        problem: Layer 1 at the default pose (its arm states, grasps and box).
        robot: The Baxter with its effort limits scaled by ``effort_scale`` (shares the
            models), for the two-grip cases.
        robot1: Likewise by ``single_scale``, for the one-grip cases.
        effort_scale: Factor on the URDF's joint effort limits of two-grip cases.
        single_scale: The same for the one-grip cases.
        pairs: (left state, right state) of each two-grip configuration. Shape (C, 2).
        grips2: Their grips. C lists of 2.
        W: Wrenches every pair is checked against, weight included. Shape (m, 6) [N, N·m].
        ref2: Reference verdicts. Shape (C, m) bool.
        ref2_free: Reference verdicts with the joint torque limits lifted. Shape (C, m) bool.
        singles: (arm, state) of each one-grip configuration, N_SINGLE of them.
        W1: Wrenches of each single grip (boards of several masses). Shape (N_SINGLE, 4, 6).
        ref1: Reference verdicts. Shape (N_SINGLE, 4) bool.
        grav: Gravity-only cases: (arms, arm states, board mass [kg], object rotation (3, 3)).
        ref_grav: Their reference verdicts. Shape (len(grav),) bool.
        W_grav: Their wrenches (the weight). Shape (len(grav), 6) [N, N·m].
        blocks: The same cases as :class:`Block` s, and hand cases.
    """

    problem: Layer1Problem
    robot: Baxter
    robot1: Baxter
    effort_scale: float
    single_scale: float
    pairs: np.ndarray = field(init=False)
    grips2: list[list[Grip]] = field(init=False)
    W: np.ndarray = field(init=False)
    ref2: np.ndarray = field(init=False)
    ref2_free: np.ndarray = field(init=False)
    singles: list[tuple[str, int]] = field(init=False)
    W1: np.ndarray = field(init=False)
    ref1: np.ndarray = field(init=False)
    grav: list[tuple[tuple[str, ...], tuple[int, ...], float, np.ndarray]] = field(init=False)
    ref_grav: np.ndarray = field(init=False)
    W_grav: np.ndarray = field(init=False)
    blocks: list[Block] = field(init=False)

    def grip(self, arm: str, state: int, single: bool = False) -> Grip:
        """The grip of an arm state, with this case set's effort limits (of one-grip cases
        with ``single``)."""
        s = self.problem.reach.states[arm][state]
        g = self.problem.grasps.grasps[s.grasp].se3
        robot = self.robot1 if single else self.robot
        return Grip(g, s.jacobian, robot.arms[arm].effort)

    def holding(self, arms: tuple[str, ...], states: tuple[int, ...]) -> dict:
        """{arm: (object_T_gripper, q)} of arm states, as the regrasp planner's check takes them."""
        out = {}
        for arm, s in zip(arms, states, strict=True):
            a = self.problem.reach.states[arm][s]
            out[arm] = (self.problem.grasps.grasps[a.grasp].se3, a.q)
        return out


def _unlimited(grips: list[Grip]) -> list[Grip]:
    return [Grip(g.grasp, g.jacobian, np.full(7, 1e9)) for g in grips]


def _point(rng: np.random.Generator, h: float) -> tuple[float, float, float]:
    return (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.2, 0.2)), h)


def _random_rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    return pin.exp3(axis / np.linalg.norm(axis) * rng.uniform(0, max_angle))


def _log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _scaled(robot: Baxter, scale: float) -> Baxter:
    """The robot (sharing its models) with its joint effort limits times ``scale``."""
    out = copy.copy(robot)
    out.arms = {a: replace(m, effort=m.effort * scale) for a, m in robot.arms.items()}
    return out


def _make_cases(effort_scale: float, single_scale: float) -> Cases:
    d = load_defaults()
    board = d.board("box", "light")
    pose = tuple(d.pose)
    h = board.thickness / 2
    problem = Layer1Problem(Task(board, pose, (Force("drill", (0.0, 0.0, h), (0.0, 0.0, -1.0)),)))
    robot, robot1 = _scaled(problem.robot, effort_scale), _scaled(problem.robot, single_scale)
    c = Cases(problem, robot, robot1, effort_scale, single_scale)
    box = problem.box
    rng = np.random.default_rng(0)
    c.pairs = problem.sample_pairs(N_PAIRS, rng)
    assert len(c.pairs) == N_PAIRS
    c.grips2 = [[c.grip("left", int(a)), c.grip("right", int(b))] for a, b in c.pairs]
    g = board.gravity_wrench(np.array(pose))
    W = []
    for _ in range(6):  # drills: the drilling family
        W.append(g + force_wrench(_point(rng, h), (0.0, 0.0, -rng.uniform(2, 25))))
    for _ in range(5):  # cuts on the top face with a twist: the cutting family
        f = (rng.uniform(-30, 30), rng.uniform(-30, 30), 0.0)
        W.append(g + force_wrench(_point(rng, h), f, (0.0, 0.0, rng.uniform(-1, 1))))
    for _ in range(5):  # anything: outside both families
        v = rng.normal(size=3)
        v *= rng.uniform(0, 20) / np.linalg.norm(v)
        p = (*_point(rng, h)[:2], rng.uniform(-h, h))
        W.append(g + force_wrench(p, v, rng.uniform(-0.5, 0.5, 3)))
    c.W = np.array(W)
    c.ref2 = np.array([[is_stable_linprog(gr, w, box) for w in c.W] for gr in c.grips2])
    c.ref2_free = np.array(
        [[is_stable_linprog(_unlimited(gr), w, box) for w in c.W] for gr in c.grips2]
    )
    # one grip: the weight of a board of 0.02-0.15 kg at x plus a small force (the light
    # board alone is held by about a third of the single grips at x)
    c.singles = []
    for arm in ("left", "right"):
        n = len(problem.reach.states[arm])
        c.singles += [(arm, int(i)) for i in rng.choice(n, N_SINGLE // 2, replace=False)]
    c.W1 = np.zeros((N_SINGLE, 4, 6))
    for i in range(N_SINGLE):
        for k in range(4):
            v = rng.normal(size=3)
            v *= rng.uniform(0, 2) / np.linalg.norm(v)
            weight = Board("box", board.size, _log_uniform(rng, 0.02, 0.15)).gravity_wrench(
                np.array(pose)
            )
            c.W1[i, k] = weight + force_wrench(_point(rng, h), v)
    c.ref1 = np.array(
        [
            [is_stable_linprog([c.grip(arm, s, True)], w, box) for w in c.W1[i]]
            for i, (arm, s) in enumerate(c.singles)
        ]
    )
    # gravity only (the regrasp planner's check): boards of 0.02-0.5 kg on one grip and of
    # 0.14-2.7 kg on two, tilted up to 60°
    grav = [((arm,), (s,), _log_uniform(rng, 0.02, 0.5)) for arm, s in c.singles]
    grav += [
        (("left", "right"), (int(a), int(b)), _log_uniform(rng, np.exp(-2), np.exp(1)))
        for a, b in c.pairs
        for _ in range(3)
    ]
    c.grav = [(arms, st, m, _random_rotation(rng, np.pi / 3)) for arms, st, m in grav]
    c.W_grav = np.array([Board("box", board.size, m).weight_wrench(R) for _, _, m, R in c.grav])
    c.ref_grav = np.array(
        [
            is_stable_linprog(
                [c.grip(arm, s, len(arms) == 1) for arm, s in zip(arms, st, strict=True)], w, box
            )
            for (arms, st, _, _), w in zip(c.grav, c.W_grav, strict=True)
        ]
    )
    c.blocks = _blocks(c)
    # the cases are worth comparing on: both verdicts occur in every case set
    for r in (c.ref2, c.ref2_free, c.ref1, c.ref_grav):
        assert 0.05 < r.mean() < 0.95, r.mean()
    return c


def _blocks(c: Cases) -> list[Block]:
    """The cases of ``c`` as blocks, and the hand cases."""
    box = c.problem.box
    blocks = [Block("pairs x task wrenches", c.grips2, c.W, c.ref2)]
    # one grip: its wrenches and the weight of its gravity case (the first N_SINGLE)
    for i, (arm, s) in enumerate(c.singles):
        assert c.grav[i][:2] == ((arm,), (s,))
        W = np.concatenate([c.W1[i], c.W_grav[i][None]])
        ref = np.concatenate([c.ref1[i], c.ref_grav[i : i + 1]])[None]
        blocks.append(Block(f"single {arm} {s}", [[c.grip(arm, s, True)]], W, ref))
    # two grips: the weights of their three gravity cases
    grav2, ref_grav2 = c.W_grav[N_SINGLE:], c.ref_grav[N_SINGLE:].reshape(N_PAIRS, 3)
    for k, gr in enumerate(c.grips2):
        W = grav2[3 * k : 3 * k + 3]
        blocks.append(Block(f"pair {k} x weights", [gr], W, ref_grav2[k][None]))
    # by hand: nothing to resist is stable, 10 kN down at the board centre is not
    configs = c.grips2 + [[c.grip(arm, s, True)] for arm, s in c.singles]
    W = np.array([np.zeros(6), force_wrench((0.0, 0.0, 0.0), (0.0, 0.0, -1e4))])
    expected = np.tile([True, False], (len(configs), 1))
    blocks.append(Block("zero and huge", configs, W, _reference(configs, W, box), expected))
    return blocks + _hand_blocks(box)


def _free_grip(R: np.ndarray, at: tuple[float, float, float]) -> Grip:
    """A grip whose joint torques are its gripper wrench (Jᵀ f = f on six joints), with
    limits that never bind."""
    J = np.zeros((6, 7))
    J[:, :6] = np.eye(6)
    return Grip(pin.SE3(R, np.array(at, dtype=float)), J, np.full(7, 1e6))


def _hand_blocks(box: WrenchBox) -> list[Block]:
    """Cases known by hand, from the box's limits alone (free arms, 0.6 x 0.4 m board).

    One grip at the top edge of a board standing upright (object y up), straight above
    its centre of mass (the object origin): the weight and any vertical force on the
    vertical through the grip pull along the gripper's axis with no moment about it.
    A net downward load L is a gripper force Fz = -L: held iff -limits[2] <= -L <= palm_push
    (friction holds 13 N out of the fingers, the palm bears 100 N pushed into it).

    Two grips facing each other at (±0.3, 0, 0): a force F along x at the origin is borne
    by one's friction and the other's palm, held iff |F| <= limits[2] + palm_push; one
    along the board normal by both grippers' y, held iff |F| <= 2 limits[1].
    """
    P, Fy, push = box.limits[2], box.limits[1], box.palm_push
    g = 9.81
    upright = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # object y up
    top = _free_grip(grasp_rotation(np.array([0.0, -1.0, 0.0]), 1, 0.0), (0.0, 0.2, 0.0))
    W, load = [], []
    size = (0.6, 0.4, 0.02)
    for m, up in ((0.0, 0.0), (0.5, 0.0), (1.2, 0.0), (1.45, 0.0), (3.0, 0.0), (0.5, -7.0),
                  (0.5, -9.0), (0.5, 50.0), (0.5, 99.0), (0.5, 110.0), (0.0, -12.0),
                  (0.0, -14.0)):  # fmt: skip
        weight = Board("box", size, m).weight_wrench(upright)
        assert np.allclose(weight, [0.0, -m * g, 0.0, 0.0, 0.0, 0.0], atol=1e-2)
        W.append(weight + force_wrench((0.0, -0.1, 0.0), (0.0, up, 0.0)))
        load.append(m * g - up)
    load_ = np.array(load)
    one = np.array(W)
    one_expected = ((-load_ >= -P) & (-load_ <= push))[None]
    assert one_expected.any() and (~one_expected).any()
    assert np.all(np.abs(np.abs(load_) - np.array([P, push])[:, None]).min(axis=0) > 0.5)
    left = _free_grip(grasp_rotation(np.array([1.0, 0.0, 0.0]), 1, 0.0), (-0.3, 0.0, 0.0))
    right = _free_grip(grasp_rotation(np.array([-1.0, 0.0, 0.0]), 1, 0.0), (0.3, 0.0, 0.0))
    along = [0.0, 50.0, -50.0, 110.0, -110.0, 116.0, -116.0, 1e4]
    normal = [75.0, -75.0, 85.0, -85.0]
    two = np.array(
        [force_wrench((0.0, 0.0, 0.0), (f, 0.0, 0.0)) for f in along]
        + [force_wrench((0.0, 0.0, 0.0), (0.0, 0.0, f)) for f in normal]
    )
    two_expected = np.concatenate([np.abs(along) <= P + push, np.abs(normal) <= 2 * Fy])[None]
    return [
        Block("hand: one grip above the centre of mass", [[top]], one,
              _reference([[top]], one, box), one_expected),
        Block("hand: two grips facing each other", [[left, right]], two,
              _reference([[left, right]], two, box), two_expected),
    ]  # fmt: skip


@pytest.fixture(scope="module")
def cases() -> Cases:
    """The URDF's effort limits."""
    return _make_cases(1.0, 1.0)


@pytest.fixture(scope="module")
def weak_cases(cases: Cases) -> Cases:
    """Effort limits x WEAK: the same configurations and wrenches, and the joint torques
    decide many of them."""
    c = _make_cases(WEAK, WEAK_SINGLE)
    assert np.array_equal(c.pairs, cases.pairs) and np.array_equal(c.W, cases.W)
    assert (c.ref2_free & ~c.ref2).sum() >= 30  # held by the boxes, not by the arms
    assert (cases.ref1 & ~c.ref1).sum() >= 3
    one = np.array([len(arms) == 1 for arms, *_ in c.grav])
    assert (cases.ref_grav & ~c.ref_grav)[one].sum() >= 3
    assert (cases.ref_grav & ~c.ref_grav)[~one].sum() >= 5
    return c


# Each implementation gives (got, reference, relation) triples; relation "==" (exact),
# "stable=>" (got True only where the reference is stable: an inner bound, a certificate)
# or "unstable=>" (got True only where the reference is unstable: an outer bound).
Result = list[tuple[np.ndarray, np.ndarray, str]]


def _families(c: Cases):
    b = c.problem.task.board
    return board_families(b.gravity_wrench(np.array(c.problem.task.pose)), b.thickness / 2)


def _geoms(c: Cases) -> list:
    return c.problem.table(c.pairs).geoms  # grasp-pair geometry: no effort limits in it


def _configuration_check_pairs(c: Cases) -> Result:
    got = np.array([ConfigurationCheck(gr, c.problem.box).check(c.W) for gr in c.grips2])
    return [(got, c.ref2, "==")]


def _configuration_check_single(c: Cases) -> Result:
    got = np.array(
        [
            ConfigurationCheck([c.grip(arm, s, True)], c.problem.box).check(c.W1[i])
            for i, (arm, s) in enumerate(c.singles)
        ]
    )
    return [(got, c.ref1, "==")]


def _configuration_check_lp(c: Cases) -> Result:
    """The warm HiGHS model alone (the tables' last stage), also on a pickled warm check
    (its model is rebuilt) and on one grip."""
    got, again = [], []
    for gr in c.grips2:
        chk = ConfigurationCheck(gr, c.problem.box, lp_only=True)
        got.append([chk.lp(w) for w in c.W])
        clone = pickle.loads(pickle.dumps(chk))
        again.append([clone.lp(w) for w in c.W[::-1]][::-1])
    one = []
    for i, (arm, s) in enumerate(c.singles):
        chk = ConfigurationCheck([c.grip(arm, s, True)], c.problem.box)
        one.append([chk.lp(w) for w in c.W1[i]])
    return [
        (np.array(got), c.ref2, "=="),
        (np.array(again), c.ref2, "=="),
        (np.array(one), c.ref1, "=="),
    ]


def _stability_table(c: Cases) -> Result:
    t = StabilityTable(_geoms(c), c.grips2, c.problem.box)
    short = StabilityTable(_geoms(c), c.grips2, c.problem.box, chunk=7, project_iterations=3)
    return [(t.check(c.W), c.ref2, "=="), (short.check(c.W), c.ref2, "==")]


def _env_table(c: Cases) -> Result:
    env = EnvStabilityTable(_geoms(c), c.grips2, c.problem.box)
    with_families = env.check(c.W, _families(c))
    exact_stages = EnvStabilityTable(_geoms(c), c.grips2, c.problem.box).check(c.W)
    ci, mi = np.meshgrid(np.arange(len(c.pairs)), np.arange(len(c.W)), indexing="ij")
    pairwise = env.check_pairs(ci.ravel(), c.W[mi.ravel()]).reshape(ci.shape)
    return [(with_families, c.ref2, "=="), (exact_stages, c.ref2, "=="), (pairwise, c.ref2, "==")]


def _polytopes(c: Cases) -> Result:
    env = EnvStabilityTable(_geoms(c), c.grips2, c.problem.box)
    out: Result = []
    decided = members = 0
    for fam in _families(c):
        u, member = fam.coords(c.W)
        assert member.sum() >= 5
        st, un = env.polytopes(fam).classify(u[member])
        out += [(st, c.ref2[:, member], "stable=>"), (un, c.ref2[:, member], "unstable=>")]
        decided += int((st | un).sum())
        members += st.size
    # the thin band between the inner and outer polytopes leaves almost nothing undecided
    assert decided >= 0.9 * members
    return out


def _zonotope(c: Cases) -> Result:
    """W(box) ignores the arms: outside it is unstable, and inside it is Eq. 1 without
    torque limits; so is the grasp-line moment bound an outer one."""
    out_z, out_line = [], []
    for gr in c.grips2:
        geo = pair_geometry(gr[0].grasp, gr[1].grasp, c.problem.box)
        fc = pair_facets([geo])[0]
        d = np.abs(-c.W @ fc.normals.T - fc.center)
        out_z.append(np.any(d > fc.halfwidth * (1 + 1e-7) + 1e-7, axis=1))
        out_line.append(np.abs(c.W @ geo.line_dir) > geo.line_limit * (1 + 1e-7) + 1e-7)
    out_z, out_line = np.array(out_z), np.array(out_line)
    assert out_z.any() and out_line.any()
    return [
        (out_z, c.ref2, "unstable=>"),
        (~out_z, c.ref2_free, "=="),
        (out_line, c.ref2_free, "unstable=>"),
    ]


def _regrasp_stability(c: Cases, reference: bool) -> Result:
    p = c.problem
    got, box_ok, single = [], [], []
    for arms, st, m, R in c.grav:
        robot = c.robot1 if len(arms) == 1 else c.robot
        chk = GravityStability(
            robot, Board("box", p.task.board.size, m), p.box, reference=reference
        )
        X = pin.SE3(R, np.array(p.task.pose[:3]))
        grips = c.holding(arms, st)
        got.append(chk.stable(X, grips))
        if len(arms) == 1:
            single.append(len(got) - 1)
            box_ok.append(chk.box_ok(X, grips[arms[0]][0]))
    return [
        (np.array(got), c.ref_grav, "=="),
        # one grip's box alone is necessary: failing it is unstable
        (~np.array(box_ok), c.ref_grav[np.array(single)], "unstable=>"),
    ]


@dataclass(frozen=True)
class Impl:
    """An implementation: its :class:`StabilityCheck` for a case set, and the triples of
    its native API (the one the planners call) where it has one."""

    make: Callable[[Cases], StabilityCheck]
    native: Callable[[Cases], Result] | None = None


def _gravity(c: Cases, reference: bool) -> GravityStability:
    # the robot and board are what stable() takes; check() uses the grips and wrenches
    return GravityStability(c.robot, c.problem.task.board, c.problem.box, reference=reference)


IMPLS: dict[str, Impl] = {
    "LinprogCheck": Impl(lambda c: LinprogCheck(c.problem.box)),
    "HighsCheck": Impl(
        lambda c: HighsCheck(c.problem.box),
        lambda c: _configuration_check_pairs(c) + _configuration_check_single(c),
    ),
    "HighsCheck lp_only": Impl(
        lambda c: HighsCheck(c.problem.box, lp_only=True), _configuration_check_lp
    ),
    "TableCheck": Impl(lambda c: TableCheck(c.problem.box), _stability_table),
    "TableCheck short stages": Impl(
        lambda c: TableCheck(c.problem.box, chunk=7, project_iterations=3)
    ),
    "EnvTableCheck": Impl(lambda c: EnvTableCheck(c.problem.box, _families(c)), _env_table),
    "EnvTableCheck exact stages": Impl(lambda c: EnvTableCheck(c.problem.box)),
    "PolytopeCheck": Impl(lambda c: PolytopeCheck(c.problem.box, _families(c)), _polytopes),
    "ZonotopeCheck": Impl(lambda c: ZonotopeCheck(c.problem.box), _zonotope),
    "GravityStability": Impl(lambda c: _gravity(c, False), lambda c: _regrasp_stability(c, False)),
    "GravityStability reference": Impl(
        lambda c: _gravity(c, True), lambda c: _regrasp_stability(c, True)
    ),
}


@pytest.mark.parametrize("limits", ["cases", "weak_cases"])
@pytest.mark.parametrize("name", list(IMPLS))
def test_implementation_agrees_with_linprog(request, name: str, limits: str) -> None:
    """Every block's configurations the implementation handles, through ``check`` (and
    ``decide`` for a bound), then its native API; the hand blocks' reference verdicts
    are those known by hand."""
    c: Cases = request.getfixturevalue(limits)
    impl = IMPLS[name]
    chk = impl.make(c)
    results: list[tuple[str, np.ndarray, np.ndarray, str]] = []
    checked = 0
    for b in c.blocks:
        if b.expected is not None:
            assert np.array_equal(b.ref, b.expected), (b.name, b.ref, b.expected)
        rows = [i for i, g in enumerate(b.configs) if chk.supports(g)]
        other = [g for g in b.configs if not chk.supports(g)]
        if other:
            with pytest.raises(ValueError):
                chk.check(other[:1], b.wrenches)
        if not rows:
            continue
        configs, ref = [b.configs[i] for i in rows], b.ref[rows]
        got = chk.check(configs, b.wrenches)
        results.append((b.name, got, ref, "=="))
        checked += got.size
        if isinstance(chk, ConservativeCheck):
            d = chk.decide(configs, b.wrenches)
            assert not (d.stable & d.unstable).any(), b.name
            results += [
                (b.name, d.stable, ref, "stable=>"),
                (b.name, d.unstable, ref, "unstable=>"),
            ]
    assert checked >= 400, checked  # every implementation meets most of the cases
    if impl.native is not None:
        results += [(f"native [{k}]", *r) for k, r in enumerate(impl.native(c))]
    for what, got, ref, rel in results:
        got, ref = np.asarray(got, dtype=bool), np.asarray(ref, dtype=bool)
        assert got.shape == ref.shape, (name, what)
        if rel == "==":
            bad = np.argwhere(got != ref)
        elif rel == "stable=>":
            bad = np.argwhere(got & ~ref)
        else:
            bad = np.argwhere(got & ref)
        assert not len(bad), (
            f"{name} {what} {rel}: {len(bad)} of {got.size} cases, e.g. {bad[:5].tolist()}"
        )


# ---------------------------------------------------------------------------- hand cases
def _hanging(c: Cases, arm: str, state: int, mass: float):
    """A board whose centre of mass lies 5 cm into the board along the gripper's z (palm to
    board) and turned so that gravity points along that z: it hangs straight below the grip.

    The weight is then a pull of m·g along the gripper's z through the grasp point: gripper
    wrench (0, 0, -m g, 0, 0, 0), in the box while m g <= 13 N (friction), joint torques
    J_vᵀ (0, 0, -m g). Returns (board, object rotation, grip, wrench).
    """
    grip = c.grip(arm, state)
    z = grip.grasp.rotation[:, 2]
    com = grip.grasp.translation + 0.05 * z
    board = Board("box", c.problem.task.board.size, mass, tuple(float(x) for x in com))
    assert board.contains(com)
    # the object rotation R with R.T @ (0, 0, -1) = z: its last row is -z
    x = np.cross(z, np.eye(3)[int(np.argmin(np.abs(z)))])
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(-z, x), -z])
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) > 0
    return board, R, grip, board.weight_wrench(R)


def _every_single(c: Cases, grip: Grip, w: np.ndarray) -> list[bool]:
    """Verdicts of every implementation that takes one grip and a wrench."""
    box = c.problem.box
    return [
        is_stable_linprog([grip], w, box),
        bool(ConfigurationCheck([grip], box).check(w[None])[0]),
        ConfigurationCheck([grip], box, lp_only=True).lp(w),
    ]


def _every_pair(c: Cases, k: int, w: np.ndarray) -> dict[str, bool]:
    """Verdicts of every implementation that takes two grips, and of the bounds."""
    grips, box = c.grips2[k], c.problem.box
    geom = [_geoms(c)[k]]
    env = EnvStabilityTable(geom, [grips], box)
    geo = pair_geometry(grips[0].grasp, grips[1].grasp, box)
    fc = pair_facets([geo])[0]
    out = {
        "linprog": is_stable_linprog(grips, w, box),
        "check": bool(ConfigurationCheck(grips, box).check(w[None])[0]),
        "lp": ConfigurationCheck(grips, box, lp_only=True).lp(w),
        "table": bool(StabilityTable(geom, [grips], box).check(w[None])[0, 0]),
        "env": bool(env.check(w[None], _families(c))[0, 0]),
        "zonotope_outside": bool(
            np.any(np.abs(-w @ fc.normals.T - fc.center) > fc.halfwidth * (1 + 1e-7) + 1e-7)
        ),
    }
    for name, fam in zip(("drill", "cut"), _families(c), strict=True):
        u, member = fam.coords(w[None])
        if member[0]:
            st, un = env.polytopes(fam).classify(u)
            out[f"{name}_stable"], out[f"{name}_unstable"] = bool(st[0, 0]), bool(un[0, 0])
    return out


EXACT = ("linprog", "check", "lp", "table", "env")


def test_hand_one_grip_holds_a_light_board_hanging_below_it(cases: Cases) -> None:
    p = cases.problem
    for arm, s in cases.singles[:: N_SINGLE // 4]:
        X_of = lambda R: pin.SE3(R, np.array(p.task.pose[:3]))  # noqa: E731
        q = p.reach.states[arm][s].q
        board, R, grip, w = _hanging(cases, arm, s, 0.1)
        # the weight acts along the gripper's axis through the grasp point: 0.98 N along z
        assert np.allclose(w[:3], 0.1 * 9.81 * grip.grasp.rotation[:, 2], atol=1e-3)
        assert np.allclose(w[3:], np.cross(grip.grasp.translation, w[:3]), atol=1e-9)
        # and ~1 N on a Baxter arm is far below every joint's limit
        assert np.all(np.abs(grip.jacobian[:3].T @ np.array([0.0, 0.0, 0.98])) < grip.effort)
        assert all(_every_single(cases, grip, w)), (arm, s)
        chk = GravityStability(cases.robot, board, p.box)
        assert chk.box_ok(X_of(R), grip.grasp) and chk.stable(X_of(R), {arm: (grip.grasp, q)})
        # 2 kg pulls 19.6 N out of the fingers: more than friction's 13 N
        board, R, grip, w = _hanging(cases, arm, s, 2.0)
        assert not any(_every_single(cases, grip, w)), (arm, s)
        chk = GravityStability(cases.robot, board, p.box)
        assert not chk.box_ok(X_of(R), grip.grasp)
        assert not chk.stable(X_of(R), {arm: (grip.grasp, q)})


def test_hand_one_grip_friction_limit_of_a_pull(cases: Cases) -> None:
    # a massless board pulled out of the fingers at the grasp point along the gripper's z:
    # 12 N is held by friction (13 N), 14 N is not, whatever the arm (the joint torques of
    # the 12 N load are checked to be within the limits)
    for arm, s in cases.singles[:: N_SINGLE // 4]:
        grip = cases.grip(arm, s)
        z, at = grip.grasp.rotation[:, 2], grip.grasp.translation
        assert np.all(np.abs(grip.jacobian[:3].T @ np.array([0.0, 0.0, -12.0])) < grip.effort)
        assert all(_every_single(cases, grip, force_wrench(at, 12.0 * z)))
        assert not any(_every_single(cases, grip, force_wrench(at, 14.0 * z)))


def test_hand_nothing_to_resist_is_stable_a_huge_force_is_not(cases: Cases) -> None:
    p = cases.problem
    h = p.task.board.thickness / 2
    g = p.task.board.gravity_wrench(np.array(p.task.pose))
    for k in range(0, N_PAIRS, 6):
        # no weight, no force: f = 0 lies in every box and needs no torque
        v = _every_pair(cases, k, np.zeros(6))
        assert all(v[n] for n in EXACT) and not v["zonotope_outside"], v
        # 1000 N drilling down at the centre, or cutting along the board: more than two
        # boxes can take together (each bears at most |(13, 40, 100)| = 108 N)
        for f, fam in (((0.0, 0.0, -1000.0), "drill"), ((1000.0, 0.0, 0.0), "cut")):
            v = _every_pair(cases, k, g + force_wrench((0.0, 0.0, h), f))
            assert not any(v[n] for n in EXACT), v
            assert v["zonotope_outside"] and v[f"{fam}_unstable"] and not v[f"{fam}_stable"], v
    for arm, s in cases.singles[:: N_SINGLE // 4]:
        grip = cases.grip(arm, s)
        assert all(_every_single(cases, grip, np.zeros(6)))
        huge = force_wrench(grip.grasp.translation, (0.0, 0.0, -1e3))
        assert not any(_every_single(cases, grip, huge))
    # the regrasp planner's gravity check: a massless board is held, a 100 kg one is not
    X = pin.SE3(np.eye(3), np.array(p.task.pose[:3]))
    size = p.task.board.size
    for a, b in cases.pairs[::6]:
        for arms, st in ((("left", "right"), (int(a), int(b))), (("left",), (int(a),))):
            grips = cases.holding(arms, st)
            for ref in (False, True):
                assert GravityStability(cases.robot, Board("box", size, 0.0), p.box, ref).stable(
                    X, grips
                )
                heavy = GravityStability(cases.robot, Board("box", size, 100.0), p.box, ref)
                assert not heavy.stable(X, grips)
