"""The grasp proposer module and its planner adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from envs import ENV_ID
from planner.layer1 import Layer1Problem
from planner.planners import MinRegraspOptions, plan_min_regrasp
from planner.taskgen import generate_task
from policies.proposer import GraspProposer, LearnedProposer, ProposerError


@pytest.fixture(scope="module")
def smoke_checkpoint(tmp_path_factory):
    from training.config import load_config
    from training.train import train

    out = tmp_path_factory.mktemp("smoke")
    return train(load_config("configs/training_smoke.yaml").with_overrides(steps=64), out).checkpoint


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
    r = plan_min_regrasp(problem, np.random.default_rng(0), MinRegraspOptions(samples=200), proposer=lp)
    assert r.samples <= 200


def test_adapter_errors(smoke_checkpoint, tmp_path):
    with pytest.raises(ProposerError):
        LearnedProposer(tmp_path / "missing.zip")
    lp = LearnedProposer(smoke_checkpoint)
    with pytest.raises(ProposerError):
        lp(None, np.random.default_rng(0), 3)
