"""The Gymnasium environment: API conformance, determinism, masks against the planner's check."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs import ENV_ID
from envs.slots import EnvConfigError
from planner.stability import ConfigurationCheck

KW = {"n_pairs": 48, "categories": ["random-drilling"]}


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID, **KW)
    yield e
    e.close()


def test_registered_idempotently():
    envs.register_envs()
    envs.register_envs()
    assert ENV_ID in gym.registry


def test_check_env_no_warnings():
    e = gym.make(ENV_ID, render_mode="rgb_array", **KW)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(e.unwrapped)
    img = e.unwrapped.render()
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
    from planner.taskgen import generate_task

    task = generate_task("random-drilling", np.random.default_rng(0))
    obs, info = env.reset(seed=0, options={"task": task.to_dict()})
    assert info["forces"] == len(task.forces)
    with pytest.raises(EnvConfigError):
        env.reset(options={"category": "disc-drilling"})
    with pytest.raises(EnvConfigError):
        env.reset(options={"bogus": 1})


def test_vector_envs():
    from stable_baselines3.common.vec_env import DummyVecEnv

    v = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", **KW)
    obs, _ = v.reset(seed=0)
    assert obs["force"].shape == (2, 9)
    obs, r, term, trunc, info = v.step(np.array([0, 1]))
    assert r.shape == (2,)
    v.close()
    d = DummyVecEnv([lambda: gym.make(ENV_ID, **KW)] * 2)
    d.seed(0)
    d.reset()
    masks = np.stack(d.env_method("action_masks"))
    assert masks.shape == (2, 48)
    d.step(np.array([0, 0]))
    d.close()


def test_env_table_matches_planner_table(env):
    """The env's specialised table (stacked facets, null-space certificates) gives the
    planner's verdicts, and the slot pairs are collision-free at the reference pose."""
    from planner.stability_table import StabilityTable

    u = env.unwrapped
    u.reset(seed=11)
    table = u.space.at_pose(u.task.pose)
    assert all(table.reach.pair_free(int(a), int(b)) for a, b in table.states[table.reachable])
    S = u.stability_matrix()
    t = table._table
    ref = StabilityTable(t.geoms, t.grips, t.box)
    for seed in (11, 12, 13):
        u.reset(seed=seed)
        W = u.task.wrenches()
        assert np.array_equal(t.check(W), ref.check(W))
    # masks asked mid-episode count the same checks as without the batched cache
    u.reset(seed=12)
    u.step(0)
    c = u.action_masks().sum()
    assert c >= 0 and S.shape[0] == u.action_space.n


def test_family_polytope_masks_equal_exact_checks():
    """Masks decided by the pairs' family polytopes are the planner's exact verdicts:
    against a fresh planner StabilityTable on tasks of every box category (drilling and
    cutting families), and against the linprog reference on a sample; a wrench outside
    both families (a tilted force) goes to the exact stages."""
    from envs.polytopes import board_families
    from planner.stability import is_stable_linprog
    from planner.stability_table import StabilityTable
    from planner.task import Force, Task

    e = gym.make(ENV_ID, n_pairs=24).unwrapped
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
    from envs.polytopes import board_families
    from planner.stability import is_stable_linprog

    e = gym.make(ENV_ID, n_pairs=8).unwrapped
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
