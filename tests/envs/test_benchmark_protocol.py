"""The benchmark protocol of the environment: splits, baselines and score, action features."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import forceplan  # noqa: F401
from forceplan.envs import ENV_ID, ENV_ID_V0, ENV_ID_V1, ENV_ID_V2
from forceplan.envs.dataset import expert_actions
from forceplan.envs.force_sequence import (
    CANDIDATE_FEATURES,
    LOOKAHEAD_FEATURES,
    TEST_SEED_START,
)
from forceplan.envs.slots import EnvConfigError

KW = {"n_pairs": 48}


def _make(env_id: str, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium: the version is out of date
        return gym.make(env_id, **kw)


@pytest.fixture(scope="module")
def env():
    e = _make(ENV_ID_V2, **KW)
    yield e.unwrapped
    e.close()


def test_v2_passes_check_env_and_v0_v1_keep_their_spaces():
    v2 = _make(ENV_ID_V2, **KW).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(v2)
    v0 = gym.make(ENV_ID_V0, **KW).unwrapped
    assert "candidates" not in v0.observation_space.spaces and v0.action_space.n == 48
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium: v1 is out of date
        v1 = gym.make(ENV_ID_V1, **KW)
    assert v1.observation_space["candidates"].shape == (16, len(CANDIDATE_FEATURES))
    assert v1.action_space.n == 16
    n = len(CANDIDATE_FEATURES) + len(LOOKAHEAD_FEATURES)
    assert v2.observation_space["candidates"].shape == (16, n) and v2.action_space.n == 16


@pytest.mark.parametrize(
    "kwargs", [{"lookahead": -1}, {"lookahead": 65}, {"lookahead": 2.0}, {"candidates": 0}]
)
def test_bad_lookahead_is_refused(kwargs):
    kw = {"candidates": 16, "lookahead": 8, **kwargs}
    with pytest.raises((EnvConfigError, TypeError), match="lookahead"):
        gym.make(ENV_ID_V0, n_pairs=48, **kw)


def test_v2_ranks_by_cost_then_predicted_path_then_kind_share(env):
    # a row of drill holes: from the third on, the path predicts the holes to come
    e = env
    e.reset(seed=0, options={"split": "test", "category": "tick-drilling", "task_index": 3})
    S = e.stability_matrix()
    seen_path = False
    for i in range(12):
        obs = e._obs()
        f, c = obs["candidates"], e.candidate_pairs
        valid = c >= 0
        cost, run, kind = f[valid, 3], f[valid, 8], f[valid, 7]
        assert np.array_equal(kind, f[valid, 4])  # drills: the drill share
        key = np.lexsort((c[valid], -kind, -run, cost))
        assert np.array_equal(key, np.arange(valid.sum()))
        if i < 2:
            assert not run.any()  # fewer than three holes: no path yet
        seen_path |= bool(run.any())
        # path_run is exact: the pair's verdicts on the predicted holes, counted to the first
        # failure (the row's true holes are not the predicted ones, so no check against S)
        assert np.allclose(run * 8, np.round(run * 8))
        assert S[c[valid], i].all()  # every candidate resists the revealed force
        e.step(0)
    assert seen_path


def test_test_split_is_fixed_and_disjoint_from_training(env):
    a = env.reset(seed=1, options={"split": "test", "category": "tick-drilling", "task_index": 7})
    forces = env.task.forces
    b = env.reset(seed=99, options={"split": "test", "category": "tick-drilling", "task_index": 7})
    assert a[1]["task_seed"] == b[1]["task_seed"] == TEST_SEED_START + 7
    assert env.task.forces == forces
    for s in range(30):
        _, info = env.reset(seed=s)
        assert 0 <= info["task_seed"] < TEST_SEED_START and info["split"] == "train"
        _, info = env.reset(seed=s, options={"split": "test"})
        assert TEST_SEED_START <= info["task_seed"] < TEST_SEED_START + 10_000


@pytest.mark.parametrize(
    "options",
    [
        {"split": "validation"},
        {"task_index": 3},
        {"split": "test", "task_index": 10_000},
        {"split": "test", "task_index": -1},
        {"split": 1},
        {"split": "test", "task_index": 2.0},
    ],
)
def test_bad_split_options_are_refused(env, options):
    with pytest.raises(EnvConfigError, match="split|task_index"):
        env.reset(options=options)


@pytest.fixture(scope="module")
def env_v1():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium: v1 is out of date
        e = gym.make(ENV_ID_V1, **KW)
    yield e.unwrapped
    e.close()


def test_v1_candidates_are_the_stable_pairs_ranked_by_cost_then_robustness(env_v1):
    env = env_v1
    obs, _ = env.reset(seed=4, options={"split": "test", "task_index": 0})
    assert env.observation_space.contains(obs)
    f, c = obs["candidates"], env.candidate_pairs
    column = env.stability_matrix()[:, 0]
    n = int(min(16, column.sum()))
    assert np.array_equal(env.action_masks(), np.arange(16) < n)
    assert (c[:n] >= 0).all() and (c[n:] == -1).all() and column[c[:n]].all()
    assert not f[:, 1:4].any()  # nothing held yet: every choice is free
    robust = f[:n, 4] + f[:n, 5]
    assert (np.diff(robust) <= 1e-6).all()  # equal cost: most robust first
    first = int(c[0])
    obs, _, _, _, info = env.step(0)
    held = env.pair_slots[first]
    assert info["pair"] == tuple(int(x) for x in held)
    f, c = obs["candidates"], env.candidate_pairs
    valid = c >= 0
    cost = (env.pair_slots[c[valid], 0] != held[0]).astype(int) + (
        env.pair_slots[c[valid], 1] != held[1]
    )
    assert np.array_equal(f[valid, 3], cost / 2) and (np.diff(cost) >= 0).all()
    assert np.array_equal(f[valid, 1] > 0, env.pair_slots[c[valid], 0] == held[0])
    if env.stability_matrix()[first, 1]:  # the held pair still resists: first candidate
        assert c[0] == first and cost[0] == 0


def test_an_empty_candidate_is_refused(env):
    for k in range(50):
        env.reset(seed=k, options={"split": "test", "category": "circle-cutting", "task_index": k})
        if (env.candidate_pairs < 0).any() and env.candidate_pairs[0] >= 0:
            break
    else:
        pytest.skip("every first force had 16 candidates")
    k = int(np.flatnonzero(env.candidate_pairs < 0)[0])
    _, r, _, _, info = env.step(k)
    assert info["verdict"] == "no_candidate" and r == -5.0 and env.current_pair is None


@pytest.fixture(scope="module")
def env_v0():
    e = gym.make(ENV_ID_V0, **KW)
    yield e.unwrapped
    e.close()


def test_baselines_at_the_end_and_the_expert_scores_one(env_v0):
    env = env_v0
    for k in range(4):
        env.reset(seed=k, options={"split": "test", "category": "random-drilling", "task_index": k})
        for a in expert_actions(env, "min-regrasp", 0):
            _, _, done, _, info = env.step(a)
        assert done
        b = info["baseline"]
        assert set(b) == {"greedy", "min_regrasp"} and b["min_regrasp"] <= b["greedy"]
        assert info["gripper_moves"] == b["min_regrasp"]
        assert info["avoidable_failures"] == 0
        gap = b["greedy"] - b["min_regrasp"]
        assert info["score"] == pytest.approx(1.0 if gap > 0 else 0.0)


def test_the_greedy_expert_matches_the_greedy_baseline(env_v0):
    env = env_v0
    env.reset(seed=0, options={"split": "test", "category": "random-drilling", "task_index": 2})
    seed = env._task_seed
    for a in expert_actions(env, "greedy", seed):
        _, _, done, _, info = env.step(a)
    assert info["gripper_moves"] == info["baseline"]["greedy"]
    assert info["score"] == pytest.approx(0.0)


def test_renderer_is_reused_and_dropped_on_pickle():
    e = gym.make(ENV_ID, render_mode="rgb_array", **KW).unwrapped
    e.reset(seed=0)
    a = e.render()
    r = e._renderer
    e.step(0)
    b = e.render()
    assert e._renderer is r and a.shape == b.shape and a.dtype == np.uint8
    c = pickle.loads(pickle.dumps(e))
    assert c._renderer is None
    assert c.render().shape == a.shape
    e.close()
    assert e._renderer is None
