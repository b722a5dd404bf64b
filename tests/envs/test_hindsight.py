"""Expected moves over sampled futures: the O(P) dynamic programme and v3's ranking."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import forceplan  # noqa: F401
from forceplan.envs import ENV_ID, ENV_ID_V2
from forceplan.envs.baselines import cost_to_go
from forceplan.envs.force_sequence import HINDSIGHT_FEATURES
from forceplan.envs.hindsight import (
    SlotGroups,
    expected_moves,
    moves_to_come,
    pool_tasks,
    transition,
)
from forceplan.envs.slots import EnvConfigError
from forceplan.planner.config import load_defaults

#: Four pairs over two left and three right slots: (0,0) (0,1) (1,1) (1,2).
SLOTS = np.array([[0, 0], [0, 1], [1, 1], [1, 2]])


def _moves(slots: np.ndarray) -> np.ndarray:
    return (slots[:, None, 0] != slots[None, :, 0]).astype(float) + (
        slots[:, None, 1] != slots[None, :, 1]
    )


def test_transition_is_the_minimum_over_every_next_pair():
    rng = np.random.default_rng(0)
    slots = rng.integers(0, 6, size=(40, 2))
    slots = np.unique(slots, axis=0)
    V = rng.integers(0, 5, size=(3, len(slots))).astype(float)
    V[rng.random(V.shape) < 0.4] = np.inf
    V[:, 0] = 3.0  # every sample has a finite entry
    M = _moves(slots)
    brute = (M[None, :, :] + V[:, None, :]).min(axis=2)
    assert np.array_equal(transition(V, SlotGroups.of(slots)), brute)


def test_moves_to_come_is_the_exact_backward_programme():
    rng = np.random.default_rng(1)
    slots = np.unique(rng.integers(0, 5, size=(30, 2)), axis=0)
    P = len(slots)
    S = rng.random((4, P, 7)) < 0.3
    S[:, 0, :] = True  # every force has a pair that resists it
    V = moves_to_come(S, SlotGroups.of(slots), np.ones(P, dtype=bool))
    for s in range(4):
        assert np.array_equal(V[s], cost_to_go(S[s], slots)[:, 0])


def test_expected_moves_by_hand():
    # two futures of two forces each, over SLOTS
    A = np.array([[1, 1], [0, 0], [0, 1], [1, 0]], dtype=bool)
    B = np.array([[0, 0], [1, 0], [0, 0], [0, 1]], dtype=bool)
    # A: pair 0 holds both (0 moves); from pair 2, the best is 2 -> 3 (1 move), then
    #    3 -> 2 (1 move) = 2, or 2 -> 0 (2 moves) = 2
    # B: only 1 then 3 (2 moves); reaching pair 1 costs 1 from pair 0 and 1 from pair 2
    # Q(0) = 1 now + (0 + 3) / 2;  Q(2) = 0 now + (2 + 3) / 2
    q = expected_moves(
        np.array([0, 2]),
        np.array([1.0, 0.0]),
        np.stack([A, B]),
        SlotGroups.of(SLOTS),
        np.ones(4, dtype=bool),
    )
    assert q.tolist() == [1.0 + (0 + 3) / 2, 0.0 + (2 + 3) / 2]
    # nothing to come: the move cost alone
    assert expected_moves(
        np.array([1]), np.array([2.0]), None, SlotGroups.of(SLOTS), np.ones(4, bool)
    ).tolist() == [2.0]


def test_a_force_no_pair_resists_constrains_nothing():
    S = np.array([[[1, 0, 1], [0, 0, 0], [0, 0, 1], [0, 0, 0]]], dtype=bool)
    allowed = np.array([True, True, True, False])
    V = moves_to_come(S, SlotGroups.of(SLOTS), allowed)
    # the middle force is dropped: pair 0 holds both others (0 moves)
    assert V[0, 0] == 0.0 and V[0, 1] == np.inf


def test_the_pool_is_training_tasks_from_fixed_seeds():
    d = load_defaults()
    a = pool_tasks(("random-drilling", "circle-cutting"), 3, d, None)
    b = pool_tasks(("circle-cutting",), 3, d, None)
    assert [t.category for t in a] == ["random-drilling"] * 3 + ["circle-cutting"] * 3
    # a category's pool does not depend on the other categories
    assert [t.forces for t in a[3:]] == [t.forces for t in b]


KW = {"n_pairs": 48}


@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV_ID, **KW)
    yield e.unwrapped
    e.close()


def test_v3_passes_check_env_with_one_more_column(env):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID, **KW).unwrapped)
    assert env.observation_space["candidates"].shape == (16, 10)
    assert env.candidate_features[-1:] == HINDSIGHT_FEATURES
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Gymnasium: v2 is out of date
        v2 = gym.make(ENV_ID_V2, **KW).unwrapped
    assert v2.observation_space["candidates"].shape == (16, 9)


@pytest.mark.parametrize("kwargs", [{"hindsight": -1}, {"hindsight": 1001}, {"hindsight": 2.0}])
def test_bad_hindsight_is_refused(kwargs):
    with pytest.raises((EnvConfigError, TypeError), match="hindsight"):
        gym.make(ENV_ID, **{**KW, **kwargs})
    with pytest.raises(EnvConfigError, match="hindsight"):
        gym.make(ENV_ID, **{**KW, "candidates": 0, "lookahead": 0})


def test_v3_ranks_by_expected_moves_and_keeps_a_pair_that_holds(env):
    for cat in ("drilling-cutting", "tick-drilling"):
        obs, _ = env.reset(seed=3, options={"category": cat})
        col = env.candidate_features.index("expected_moves")
        cost = env.candidate_features.index("move_cost")
        done, m = False, len(env.task.forces)
        while not done:
            f = obs["candidates"]
            n = int(f[:, 0].sum())
            q = f[:n, col] * 2 * (m - env.force_index)
            assert np.all((0 <= f[:n, col]) & (f[:n, col] <= 1))
            assert np.all(np.diff(q) >= -1e-5)  # fewest expected moves first
            if env.current_pair is not None and f[:n, cost].min() == 0:
                assert f[0, cost] == 0  # a held pair that still holds comes first
            obs, _, done, _, info = env.step(0)
        assert info["failed_choices"] == 0


def test_v3_is_deterministic_and_its_futures_are_not_checks(env):
    def play(seed):
        obs, _ = env.reset(seed=seed, options={"category": "random-drilling"})
        rows, checks, done = [obs["candidates"]], 0, False
        while not done:
            obs, _, done, _, info = env.step(0)
            rows.append(obs["candidates"])
            checks += info["checks"]
        return np.stack(rows), checks, info["gripper_moves"]

    a, b = play(5), play(5)
    assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
    # an online agent with masks asks for one column per force: the reachable pairs
    assert a[1] == len(env.task.forces) * env._table.n_reachable


def test_a_task_unlike_any_pool_task_still_plays(env):
    from dataclasses import replace

    from forceplan.planner.taskgen import generate_task

    t = generate_task("random-drilling", np.random.default_rng(3), env.defaults)
    obs, _ = env.reset(options={"task": replace(t, forces=t.forces[:3])})
    assert env._futures() is None  # three random holes: no path, no pool task of 3 forces
    done = False
    while not done:
        f = obs["candidates"]
        assert np.all((0 <= f[:, -1]) & (f[:, -1] <= 1))
        obs, _, done, _, info = env.step(0)
    assert info["failed_choices"] == 0 and info["gripper_moves"] >= info["baseline"]["min_regrasp"]


def test_v3_runs_in_async_vector_envs_like_one_env():
    v = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async", **KW)
    one = gym.make(ENV_ID, **KW).unwrapped
    try:
        obs, _ = v.reset(seed=[7, 8])
        ref, _ = one.reset(seed=8)
        assert obs["candidates"].shape == (2, 16, 10)
        for _ in range(4):
            obs, r, term, trunc, info = v.step(np.zeros(2, dtype=np.int64))
            ref, r1, t1, _, _ = one.step(0)
            assert np.array_equal(obs["candidates"][1], ref["candidates"]) and r[1] == r1
            if term.any():  # the vector env resets a finished episode on the next step
                break
    finally:
        v.close()
