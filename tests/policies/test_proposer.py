"""The grasp proposer module and its planner adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from forceplan.envs import ENV_ID_V0 as ENV_ID
from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.taskgen import generate_task
from forceplan.policies.proposer import GraspProposer, LearnedProposer, ProposerError


@pytest.fixture(scope="module")
def smoke_checkpoint(tmp_path_factory):
    from forceplan.training.config import load_config
    from forceplan.training.train import train

    out = tmp_path_factory.mktemp("smoke")
    return train(
        load_config("configs/training_smoke.yaml").with_overrides(steps=64), out
    ).checkpoint


def test_extractor_shapes():
    env = gym.make(ENV_ID, n_pairs=16, categories=["random-drilling"]).unwrapped
    net = GraspProposer(env.observation_space, env.pair_slots, hidden=16)
    obs, _ = env.reset(seed=0)
    t = {k: th.as_tensor(v[None]) for k, v in obs.items()}
    feats = net(t)
    assert feats.shape == (1, 16 + 16)
    pl, pr = net.slot_marginals(feats[:, :16])
    assert th.allclose(pl.sum(-1), th.ones(1)) and pl.shape[1] == env.n_slots + 1


def test_adapter_returns_valid_pairs(smoke_checkpoint):
    task = generate_task("random-drilling", np.random.default_rng(1))
    problem = Layer1Problem(task)
    lp = LearnedProposer(smoke_checkpoint).bind(task)
    pairs = lp(problem.reach, np.random.default_rng(0), 20)
    assert pairs.ndim == 2 and pairs.shape[1] == 2 and 0 < len(pairs) <= 20
    assert problem.reach.compatible[pairs[:, 0], pairs[:, 1]].all()
    again = lp(problem.reach, np.random.default_rng(0), 20)
    assert np.array_equal(pairs, again)
    r = plan_min_regrasp(
        problem, np.random.default_rng(0), MinRegraspOptions(samples=200), proposer=lp
    )
    assert r.samples <= 200


def test_adapter_errors(smoke_checkpoint, tmp_path):
    with pytest.raises(ProposerError):
        LearnedProposer(tmp_path / "missing.zip")
    lp = LearnedProposer(smoke_checkpoint)
    with pytest.raises(ProposerError):
        lp(None, np.random.default_rng(0), 3)


def test_adapter_sample_mode_and_ranking(smoke_checkpoint):
    task = generate_task("random-drilling", np.random.default_rng(2))
    problem = Layer1Problem(task)
    base = LearnedProposer(smoke_checkpoint)
    ranked = LearnedProposer(smoke_checkpoint, mode="rank").bind(task)
    pairs = ranked(problem.reach, np.random.default_rng(0), 10)
    assert problem.reach.compatible[pairs[:, 0], pairs[:, 1]].all()
    assert all(problem.reach.pair_free(int(a), int(b)) for a, b in pairs)
    assert ranked.pair_scores(task).shape == (len(ranked.pair_slots),)
    assert base.mode == "candidates"  # the smoke checkpoint has a pair head
    sampled = LearnedProposer(smoke_checkpoint, mode="sample").bind(task)
    assert (
        sampled.mode == "sample" and len(sampled(problem.reach, np.random.default_rng(0), 10)) > 0
    )
    with pytest.raises(ProposerError):
        LearnedProposer(smoke_checkpoint, mode="bogus")


def test_future_moves_dynamic_programming():
    from forceplan.policies.proposer import future_moves

    slots = np.array([[0, 0], [0, 1], [1, 1]])
    # force a: only pair 0 resists; force b: pairs 1 and 2 resist
    stable = np.array([[True, False], [False, True], [False, True]])
    V = future_moves(stable, slots, horizon=3)
    assert V.shape == (3, 3) and np.all(V[0] == 0)
    # one force left from pair 0: half the time it resists (0), else one move to pair 1
    assert V[1, 0] == pytest.approx(0.5)
    # from pair 2: half the time it resists, else two moves to pair 0
    assert V[1, 2] == pytest.approx(1.0)
    assert np.all(np.diff(V, axis=0) >= 0)


def test_future_term_in_logits():
    env = gym.make(ENV_ID, n_pairs=16, categories=["random-drilling"]).unwrapped
    net = GraspProposer(env.observation_space, env.pair_slots, hidden=16, future_weight=2.0)
    obs, _ = env.reset(seed=0)
    t = {k: th.as_tensor(v[None]) for k, v in obs.items()}
    before = net(t)[0, :16].detach().clone()
    table = np.zeros((5, 16))
    table[:, 3] = 1.0  # pair 3 predicted to cost one more move, whatever is left
    net.set_future(table)
    after = net(t)[0, :16].detach()
    assert after[3] == pytest.approx(float(before[3]) - 2.0, abs=1e-5)
    keep = th.arange(16) != 3
    assert th.allclose(after[keep], before[keep])


def test_through_moves_by_hand():
    """Three forces; configurations as (left, right) keys:

    c0 = (0, 0) resists forces 0 and 1, c1 = (0, 1) resists force 2 (one move from c0),
    c2 = (2, 2) resists forces 0, 1, 2 (a sequence with no move), c3 = (3, 3) force 1 only
    (through it: c2 -> c3 -> c2, 4 moves), c4 = (4, 4) resists nothing (inf).
    """
    from forceplan.policies.proposer import through_moves

    S = np.array(
        [[1, 1, 0], [0, 0, 1], [1, 1, 1], [0, 1, 0], [0, 0, 0]],
        dtype=bool,
    )
    keys = np.array([[0, 0], [0, 1], [2, 2], [3, 3], [4, 4]])
    c = through_moves(S, keys)
    assert c.tolist() == [1.0, 1.0, 0.0, 4.0, np.inf]


def test_plan_mode_proposes_the_predicted_sequence_first(smoke_checkpoint):
    """The first proposals of ``mode="plan"`` are the configurations of a cheapest
    sequence over the predicted verdicts (threshold 0), and all are distinct, reachable,
    collision-free pairs; the planner stays complete with mix > 0."""
    from forceplan.envs.slots import slot_states
    from forceplan.planner.sequence.search import search_layers
    from forceplan.policies.proposer import through_moves

    task = generate_task("random-drilling", np.random.default_rng(3))
    problem = Layer1Problem(task)
    lp = LearnedProposer(smoke_checkpoint, mode="plan", thresholds=(0.0,)).bind(task)
    st = slot_states(problem.reach, lp.pair_slots)
    ok = np.flatnonzero((st >= 0).all(axis=1))
    ok = ok[[problem.reach.pair_free(int(a), int(b)) for a, b in st[ok]]]
    n = min(40, len(ok))
    pairs = lp(problem.reach, np.random.default_rng(0), 40)
    assert len(pairs) == n and len({(int(a), int(b)) for a, b in pairs}) == n
    assert problem.reach.compatible[pairs[:, 0], pairs[:, 1]].all()
    assert all(problem.reach.pair_free(int(a), int(b)) for a, b in pairs)
    S = (lp.logits(task)[:, ok] > 0.0).T
    if S.any(axis=0).all():
        c = through_moves(S, st[ok])
        best = c.min()
        path = search_layers(S, st[ok], np.array([1.0, 1.0]))
        assert path is not None and path.cost == best
        on_path = {tuple(st[ok][j]) for j in path.nodes}
        n_opt = int((c == best).sum())
        first = {tuple(p) for p in pairs[:n_opt]}
        assert on_path <= first  # every configuration of that sequence is proposed first
    r = plan_min_regrasp(
        problem, np.random.default_rng(0), MinRegraspOptions(samples=60, mix=0.2), proposer=lp
    )
    assert r.samples <= 60


def test_candidates_mode_proposes_predicted_sequences_over_every_candidate(smoke_checkpoint):
    """With a pair head (the default mode then), the first proposals are the configurations
    of a cheapest sequence over the predicted verdicts of *every* candidate configuration
    (not only the listed slot pairs), all distinct and collision-free; the order for one
    force covers every candidate; the planner stays complete with mix > 0."""
    from forceplan.planner.sequence.search import search_layers

    task = generate_task("random-drilling", np.random.default_rng(3))
    problem = Layer1Problem(task)
    lp = LearnedProposer(smoke_checkpoint, thresholds=(0.0,)).bind(task)
    assert lp.mode == "candidates"
    cand, z = lp.candidate_logits(problem.reach)
    assert len(cand) == problem.candidate_count() and z.shape == (len(task.forces), len(cand))
    pairs = lp(problem.reach, np.random.default_rng(0), 40)
    assert len(pairs) == 40 and len({(int(a), int(b)) for a, b in pairs}) == 40
    assert problem.reach.free_matrix()[pairs[:, 0], pairs[:, 1]].all()
    again = lp(problem.reach, np.random.default_rng(0), 40)
    assert np.array_equal(pairs, again)
    rows = {(int(a), int(b)): j for j, (a, b) in enumerate(cand)}
    S = (z > 0.0).T
    if S.any(axis=0).all():
        path = search_layers(S, cand, np.array([1.0, 1.0]))
        assert path is not None
        k = len(set(path.nodes.tolist()))
        assert k <= 24  # path_share 0.6 of 40
        # the first k proposals are an optimal predicted sequence (its ties at random)
        idx = np.array([rows[(int(a), int(b))] for a, b in pairs[:k]])
        sub = search_layers(S[idx], cand[idx], np.array([1.0, 1.0]))
        assert sub is not None and sub.cost == path.cost
    order = lp.state_order(problem.reach, 0, np.random.default_rng(0))
    assert sorted(rows[(int(a), int(b))] for a, b in order) == list(range(len(cand)))
    r = plan_min_regrasp(
        problem, np.random.default_rng(0), MinRegraspOptions(samples=300, mix=0.2), proposer=lp
    )
    assert r.samples <= 300


def test_candidates_mode_needs_a_pair_head(tmp_path):
    import dataclasses

    from forceplan.training.config import load_config
    from forceplan.training.train import train

    cfg = load_config("configs/training_smoke.yaml").with_overrides(steps=64)
    cfg = dataclasses.replace(cfg, pretrain=dataclasses.replace(cfg.pretrain, pair_epochs=0))
    ckpt = train(cfg, tmp_path).checkpoint
    lp = LearnedProposer(ckpt)
    assert lp.mode == "plan"
    with pytest.raises(ProposerError, match="pair-conditioned"):
        LearnedProposer(ckpt, mode="candidates")
    with pytest.raises(ProposerError, match="pair-conditioned"):
        lp.candidate_logits(None)
