"""The Gymnasium environment: API conformance, determinism, masks against the planner's check."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import forceplan.envs
from forceplan.envs import ENV_ID, ENV_ID_V0
from forceplan.envs.slots import EnvConfigError
from forceplan.planner.stability.lp import ConfigurationCheck

KW = {"n_pairs": 48, "categories": ["random-drilling"]}


@pytest.fixture(scope="module")
def env():
    # v0: pair ids as actions (these tests hold masks and checks pair by pair)
    e = gym.make(ENV_ID_V0, **KW)
    yield e
    e.close()


def test_registered_idempotently():
    forceplan.envs.register_envs()
    forceplan.envs.register_envs()
    assert ENV_ID in gym.registry


def test_check_env_no_warnings():
    e = gym.make(ENV_ID, render_mode="rgb_array", **KW)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(e.unwrapped)
    img = e.unwrapped.render()
    e.close()  # the OpenGL context, before interpreter exit tears OSMesa down
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3


def _rollout(env, seed):
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    trace = []
    done = False
    while not done:
        a = int(env.action_space.sample())
        obs, r, done, trunc, info = env.step(a)
        trace.append(
            (a, r, info["verdict"], info["moves"], obs["force"].tobytes(), obs["slots"].tobytes())
        )
        done = done or trunc
    return trace


def test_two_rollouts_identical(env):
    assert _rollout(env, 3) == _rollout(env, 3)
    assert _rollout(env, 3) != _rollout(env, 4)


def test_masks_are_exactly_the_stable_choices(env):
    u = env.unwrapped
    u.reset(seed=5)
    mask = u.action_masks()
    assert mask.shape == (u.action_space.n,) and mask.dtype == bool
    table = u.space.at_pose(u.task.pose)
    w = u.task.wrenches()[0]
    rng = np.random.default_rng(0)
    picks = list(rng.choice(np.flatnonzero(mask), min(4, int(mask.sum())), replace=False))
    picks += list(rng.choice(np.flatnonzero(~mask), 4, replace=False))
    for j in picks:
        left, right = table.states[j]
        if left < 0:
            assert not mask[j]
            continue
        chk = ConfigurationCheck(table.grips(int(left), int(right)), u.space.box)
        assert bool(chk.check(w[None])[0]) == bool(mask[j]), j


def test_step_reward_and_info(env):
    u = env.unwrapped
    u.reset(seed=7)
    mask = u.action_masks()
    j = int(np.flatnonzero(mask)[0])
    _, r, term, trunc, info = u.step(j)
    assert r == 0.0 and info["verdict"] == "stable" and info["moves"] == 0 and info["checks"] > 0
    bad = np.flatnonzero(~u.action_masks())
    if len(bad):
        _, r, _, _, info = u.step(int(bad[0]))
        assert (
            r == -5.0
            and info["verdict"] in ("unstable", "unreachable")
            and info["failed_choices"] == 1
        )


def test_reset_options(env):
    from forceplan.planner.taskgen import generate_task

    task = generate_task("random-drilling", np.random.default_rng(0))
    obs, info = env.reset(seed=0, options={"task": task.to_dict()})
    assert info["forces"] == len(task.forces)
    with pytest.raises(EnvConfigError):
        env.reset(options={"category": "disc-drilling"})
    with pytest.raises(EnvConfigError):
        env.reset(options={"bogus": 1})


def test_vector_envs():
    from stable_baselines3.common.vec_env import DummyVecEnv

    v = gym.make_vec(ENV_ID_V0, num_envs=2, vectorization_mode="sync", **KW)
    obs, _ = v.reset(seed=0)
    assert obs["force"].shape == (2, 9)
    obs, r, term, trunc, info = v.step(np.array([0, 1]))
    assert r.shape == (2,)
    v.close()
    d = DummyVecEnv([lambda: gym.make(ENV_ID_V0, **KW)] * 2)
    d.seed(0)
    d.reset()
    masks = np.stack(d.env_method("action_masks"))
    assert masks.shape == (2, 48)
    d.step(np.array([0, 0]))
    d.close()


def test_env_table_matches_planner_table():
    """The env's specialised table (stacked facets, null-space certificates) gives the
    planner's verdicts, and the slot pairs are collision-free at the reference pose.
    (v0: its observation holds no verdicts, so a step without a mask checks one pair.)"""
    from forceplan.planner.stability.table import StabilityTable

    u = gym.make(ENV_ID_V0, **KW).unwrapped
    u.reset(seed=11)
    W11 = u.task.wrenches()
    table = u.space.at_pose(u.task.pose)
    assert all(table.reach.pair_free(int(a), int(b)) for a, b in table.states[table.reachable])
    S = u.stability_matrix()
    t = table._table
    ref = StabilityTable(t.geoms, t.grips, t.box)
    for seed in (11, 12, 13):
        u.reset(seed=seed)
        W = u.task.wrenches()
        assert np.array_equal(t.check(W), ref.check(W))
    assert S.shape == (u.action_space.n, len(W11))
    assert np.array_equal(S[table.reachable], ref.check(W11)) and not S[~table.reachable].any()
    # masks asked mid-episode count the same checks as an online agent asking pair by pair:
    # a step without a mask checks its one pair, a mask every reachable pair of its force
    u.reset(seed=12)
    W = u.task.wrenches()
    *_, info = u.step(0)
    assert info["checks"] == int(table.reachable[0])
    mask = u.action_masks()
    want = ref.check(W)[:, 1]
    assert int(mask.sum()) == int(want.sum()) and np.array_equal(mask[table.reachable], want)
    *_, info = u.step(int(np.flatnonzero(mask)[0]) if mask.any() else 0)
    assert info["checks"] == table.n_reachable
    assert info["total_checks"] == int(table.reachable[0]) + table.n_reachable


def test_family_polytope_masks_equal_exact_checks():
    """Masks decided by the pairs' family polytopes are the planner's exact verdicts:
    against a fresh planner StabilityTable on tasks of every box category (drilling and
    cutting families), and against the linprog reference on a sample; a wrench outside
    both families (a tilted force) goes to the exact stages."""
    from forceplan.envs.polytopes import board_families
    from forceplan.planner.stability.lp import is_stable_linprog
    from forceplan.planner.stability.table import StabilityTable
    from forceplan.planner.task import Force, Task

    e = gym.make(ENV_ID_V0, n_pairs=24).unwrapped
    e.reset(seed=0)
    table = e.space.at_pose(e.task.pose)
    t = table.table
    ref = StabilityTable(t.geoms, t.grips, t.box)
    rng = np.random.default_rng(0)
    for k, cat in enumerate(
        ("random-drilling", "tick-drilling", "drilling-cutting", "circle-cutting")
    ):
        e.reset(seed=100 + k, options={"category": cat})
        S = e.stability_matrix()[table.reachable]
        W = e.task.wrenches()
        assert np.array_equal(S, ref.check(W)), cat
        drill, cut = e._families
        member = drill.coords(W)[1] | cut.coords(W)[1]
        assert member.all(), cat  # every generated force lies in a family
        for c, j in zip(
            rng.integers(len(t.grips), size=6), rng.integers(len(W), size=6), strict=True
        ):
            assert S[c, j] == is_stable_linprog(t.grips[c], W[j], t.box), (cat, c, j)
    # a force outside both families, and a family member, checked together
    b = e.task.board
    task = Task(
        b,
        e.task.pose,
        (
            Force("drill", (0.05, 0.02, b.thickness / 2), (1.0, 2.0, -12.0)),
            Force("drill", (0.05, 0.02, b.thickness / 2), (0.0, 0.0, -12.0)),
        ),
    )
    e.reset(options={"task": task})
    W = task.wrenches()
    fams = board_families(b.gravity_wrench(np.array(task.pose)), b.thickness / 2)
    assert not any(f.coords(W)[1][0] for f in fams) and fams[0].coords(W)[1][1]
    assert np.array_equal(e.stability_matrix()[table.reachable], ref.check(W))


def test_family_polytope_is_inner_and_outer():
    """By construction: a wrench past an outer cut is rejected, the weight alone (u = 0)
    is accepted where the hull contains it, and linprog agrees with both."""
    from forceplan.envs.polytopes import board_families
    from forceplan.planner.stability.lp import is_stable_linprog

    e = gym.make(ENV_ID_V0, n_pairs=8).unwrapped
    e.reset(seed=0)
    t = e.space.at_pose(e.task.pose).table
    drill, _ = board_families(e.task.board.gravity_wrench(np.array(e.task.pose)), 0.01)
    p = t.polytopes(drill)
    assert p.known.any()
    for c in np.flatnonzero(p.known):
        rows = np.flatnonzero(np.isfinite(p.inner[c]))
        b, s = p.inner[c, rows], p.outer[c, rows]
        assert np.all(s >= b) and np.all(s - b <= 1e-5 * np.abs(s).max())
        n = p.normals[c, rows[0]]
        u = (s[0] + 1.0) * n  # n is a unit vector: n·u = s + 1 > s
        st, un = p.classify(u[None])
        assert un[c, 0] and not st[c, 0]
        assert not is_stable_linprog(t.grips[c], drill.offset + drill.basis @ u, t.box)
        st, un = p.classify(np.zeros((1, 3)))
        assert not (st[c, 0] and un[c, 0])
        if st[c, 0]:
            assert is_stable_linprog(t.grips[c], drill.offset, t.box)


@pytest.mark.parametrize(
    "kwargs, error, names",
    [
        ({"mass": "medium"}, ValueError, ["mass", "'light'", "'heavy'"]),
        ({"mass": -1}, ValueError, ["mass", "(0, 100]"]),
        ({"mass": 0}, ValueError, ["mass", "(0, 100]"]),
        ({"mass": 0.0}, ValueError, ["mass"]),
        ({"mass": float("nan")}, ValueError, ["mass"]),
        ({"mass": 101.0}, ValueError, ["mass", "(0, 100]"]),
        ({"mass": True}, TypeError, ["mass"]),
        ({"mass": [0.1]}, TypeError, ["mass"]),
        ({"categories": "random-drilling"}, TypeError, ["categories", "['random-drilling']"]),
        ({"categories": []}, ValueError, ["categories", "random-drilling"]),
        ({"categories": ["random"]}, ValueError, ["categories", "'random'", "tick-drilling"]),
        ({"categories": [3]}, TypeError, ["categories", "3"]),
        ({"categories": 5}, TypeError, ["categories"]),
        ({"categories": ["disc-drilling"]}, ValueError, ["categories", "box"]),
        ({"board": "disc", "categories": ["random-drilling"]}, ValueError, ["categories"]),
        ({"board": "sphere"}, ValueError, ["board", "'box'", "'disc'"]),
        ({"board": None}, TypeError, ["board"]),
        ({"n_pairs": "64"}, TypeError, ["n_pairs", "int"]),
        ({"n_pairs": 64.0}, TypeError, ["n_pairs", "int"]),
        ({"n_pairs": 0}, ValueError, ["n_pairs", ">= 1"]),
        ({"n_pairs": True}, TypeError, ["n_pairs"]),
        ({"pair_seed": -1}, ValueError, ["pair_seed", ">= 0"]),
        ({"pair_seed": 1.5}, TypeError, ["pair_seed", "int"]),
        ({"pair_seed": None}, TypeError, ["pair_seed"]),
        ({"unstable_penalty": -1.0}, ValueError, ["unstable_penalty", ">= 0"]),
        ({"unstable_penalty": float("inf")}, ValueError, ["unstable_penalty"]),
        ({"unstable_penalty": "5"}, TypeError, ["unstable_penalty"]),
        ({"on_unstable": "stop"}, ValueError, ["on_unstable", "'continue'", "'terminate'"]),
        ({"on_unstable": 1}, TypeError, ["on_unstable"]),
        ({"render_mode": "ansi"}, ValueError, ["render_mode", "'rgb_array'"]),
        ({"render_mode": 1}, TypeError, ["render_mode"]),
    ],
)
def test_bad_arguments_name_the_argument(kwargs, error, names):
    from forceplan.envs.force_sequence import BaxterForceSequenceEnv

    # gym.make handles render_mode itself (wrappers for "human", "*_list"): the class here
    make = (
        BaxterForceSequenceEnv
        if "render_mode" in kwargs
        else lambda **kw: gym.make(ENV_ID_V0, **kw)
    )
    with pytest.raises(error) as ei:
        make(**kwargs)
    assert isinstance(ei.value, EnvConfigError)  # the CLI reports it as a user error
    msg = str(ei.value)
    assert all(n in msg for n in names), msg


def test_config_errors_are_value_errors():
    from forceplan.envs.slots import EnvConfigTypeError

    assert issubclass(EnvConfigError, ValueError)
    assert issubclass(EnvConfigTypeError, EnvConfigError) and issubclass(
        EnvConfigTypeError, TypeError
    )


@pytest.mark.parametrize("mass", ["heavy", 0.25, np.float64(0.1), 2])
def test_good_masses_keep_the_observation_in_its_space(mass):
    e = gym.make(ENV_ID_V0, mass=mass, n_pairs=np.int64(48), categories=("random-drilling",))
    obs, _ = e.reset(seed=0)
    assert e.observation_space.contains(obs)
    want = e.unwrapped.defaults.masses[mass] if isinstance(mass, str) else float(mass)
    assert obs["board"][3] == pytest.approx(want)


def test_bad_reset_options_name_the_option(env):
    from dataclasses import replace

    from forceplan.planner.task import Force

    env.reset(seed=0)
    task = env.unwrapped.task
    cases = [
        ("task", TypeError, ["reset options", "mapping"]),
        ({"bogus": 1}, ValueError, ["'bogus'", "'task'", "'category'"]),
        ({"category": 3}, TypeError, ["category", "random-drilling"]),
        ({"category": "tick-drilling"}, ValueError, ["category", "random-drilling"]),
        ({"task": 5}, TypeError, ["task", "int"]),
        ({"task": {"forces": []}}, ValueError, ["task", "forces"]),
        ({"task": {"pose": [0, 0, 0]}}, ValueError, ["task", "pose"]),
        ({"task": task, "category": "random-drilling"}, ValueError, ["task", "category"]),
        ({"task": replace(task, forces=())}, ValueError, ["task", "forces"]),
        ({"task": replace(task, forces=(task.forces[0],) * 65)}, ValueError, ["64"]),
        (
            {"task": replace(task, board=replace(task.board, mass=0.0))},
            ValueError,
            ["task", "mass"],
        ),
        (
            {"task": replace(task, board=replace(task.board, size=(0.5, 0.5, 0.02)))},
            ValueError,
            ["task", "board"],
        ),
    ]
    for options, error, names in cases:
        with pytest.raises(error) as ei:
            env.reset(seed=0, options=options)
        assert isinstance(ei.value, EnvConfigError), options
        msg = str(ei.value)
        assert all(n in msg for n in names), (options, msg)
    # the options that are accepted still are
    env.reset(
        seed=0, options={"task": replace(task, forces=(Force("drill", (0, 0, 0.01), (0, 0, -5)),))}
    )
    env.reset(seed=0, options={"category": "random-drilling", "task": None})
    env.reset(seed=0, options={})


def _masked_steps(u, rng, n):
    """n random masked steps (resetting at episode ends). Returns the (obs, reward) trace."""
    trace = []
    for _ in range(n):
        mask = u.action_masks()
        a = int(rng.choice(np.flatnonzero(mask))) if mask.any() else 0
        obs, r, term, trunc, info = u.step(a)
        trace.append(({k: v.copy() for k, v in obs.items()}, r, info["verdict"]))
        if term or trunc:
            obs, _ = u.reset()
            trace.append(({k: v.copy() for k, v in obs.items()}, 0.0, "reset"))
    return trace


def _live_solvers(space):
    """Warm HiGHS models held by the slot space's tables (shared by every env of its key)."""
    n = 0
    for pt in space._tables.values():
        for t in [pt._table, *pt._single.values()]:
            if t is not None:
                n += sum(c._highs is not None for c in t._lp.values())
    return n


def _same(a, b):
    return len(a) == len(b) and all(
        ra == rb and va == vb and all(np.array_equal(oa[k], ob[k]) for k in oa)
        for (oa, ra, va), (ob, rb, vb) in zip(a, b, strict=True)
    )


def test_env_pickles_and_copies_after_many_steps():
    """Solver handles (warm HiGHS models) stay out of the pickled state: an env that has
    stepped a few hundred times pickles and deep-copies, so does a fresh one sharing its
    caches, and the copies continue exactly as the original."""
    import copy
    import pickle

    e = gym.make(ENV_ID, n_pairs=48, categories=["random-drilling"])
    u = e.unwrapped
    u.reset(seed=0)
    _masked_steps(u, np.random.default_rng(0), 300)
    # the LP stage is rare (these steps reach it once): make sure a warm model is held
    if not _live_solvers(u.space):
        table = u.space.at_pose(u.task.pose).table
        table._lp[0] = ConfigurationCheck(table.grips[0], table.box, lp_only=True)
        table._lp[0].lp(u.task.wrenches()[0])
    assert _live_solvers(u.space)
    blob = pickle.dumps(u)
    twin = copy.deepcopy(u)
    clone = pickle.loads(blob)
    fresh = gym.make(ENV_ID, n_pairs=48, categories=["drilling-cutting"])
    fresh.unwrapped.reset(seed=1)
    pickle.loads(pickle.dumps(fresh.unwrapped))
    copy.deepcopy(fresh.unwrapped)
    want = _masked_steps(u, np.random.default_rng(1), 120)
    assert _same(_masked_steps(clone, np.random.default_rng(1), 120), want)
    assert _same(_masked_steps(twin, np.random.default_rng(1), 120), want)
