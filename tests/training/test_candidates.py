"""The candidate selector: behaviour cloning from a Minari dataset, PPO smoke, determinism,
evaluation with its ablation rows, config errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("minari")

from forceplan.envs import ENV_ID  # noqa: E402
from forceplan.envs.dataset import write_dataset  # noqa: E402
from forceplan.planner.errors import ForceplanError  # noqa: E402
from forceplan.training.candidates import (  # noqa: E402
    CANDIDATES_CONFIG,
    SelectorConfig,
    SelectorPPOConfig,
    load_expert_steps,
    load_selector,
    load_selector_config,
    train_selector,
)
from forceplan.training.config import TrainingConfigError  # noqa: E402

SMOKE = dataclasses.replace(
    SelectorConfig(),
    ppo=SelectorPPOConfig(total_timesteps=128, n_envs=1, n_steps=64, batch_size=32, n_epochs=1),
)


def _params(path):
    m = load_selector(path)
    return np.concatenate([p.detach().numpy().ravel() for p in m.policy.parameters()])


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "expert"
    write_dataset("min-regrasp", 12, out, seed=11, env_id=ENV_ID)
    return out


def test_the_shipped_config_parses():
    cfg = load_selector_config(CANDIDATES_CONFIG)
    assert cfg.env.id == ENV_ID and cfg.ppo.n_envs == 2


def test_cloning_fits_the_expert_and_training_is_deterministic(tmp_path, dataset):
    obs, actions = load_expert_steps(dataset)
    assert len(actions) == len(obs["candidates"]) > 20
    cfg = dataclasses.replace(
        SMOKE,
        ppo=dataclasses.replace(SMOKE.ppo, total_timesteps=0),
        clone=dataclasses.replace(SMOKE.clone, epochs=300, batch_size=64),
    )
    a = train_selector(cfg, tmp_path / "a", pretrain=dataset)
    b = train_selector(cfg, tmp_path / "b", pretrain=dataset)
    assert np.array_equal(_params(a.checkpoint), _params(b.checkpoint))
    model = load_selector(a.checkpoint)
    import torch as th

    t = {k: th.as_tensor(v, dtype=th.float32) for k, v in obs.items()}
    with th.no_grad():
        logits = model.policy.features_extractor.logits(t)
    logits[t["candidates"][..., 0] < 0.5] = -1e9
    agree = float((logits.argmax(1).numpy() == actions).mean())
    # an untrained selector is uniform (its argmax: candidate 0, which the expert takes
    # mostly); cloning must fit some of the expert's other choices too
    assert agree > max(0.9, float((actions == 0).mean()))
    # PPO from the cloned selector, twice with the same seed: the same parameters
    c = train_selector(SMOKE, tmp_path / "c", pretrain=dataset)
    d = train_selector(SMOKE, tmp_path / "d", pretrain=dataset)
    assert c.timesteps >= 128 and np.array_equal(_params(c.checkpoint), _params(d.checkpoint))
    assert not np.array_equal(_params(a.checkpoint), _params(c.checkpoint))


def test_evaluate_reports_the_selector_beside_its_ablations(tmp_path):
    from forceplan.training.evaluate_candidates import evaluate_selectors

    r = train_selector(SMOKE, tmp_path / "s")
    text = evaluate_selectors(
        [("mine", str(r.checkpoint))],
        1,
        0,
        tmp_path / "ev",
        categories=["tick-drilling"],
        first=7,
    )
    for row in ("| mine |", "| ranked |", "| untrained |", "| greedy |", "| min-regrasp |"):
        assert row in text
    assert "tasks 7-7 of each category" in text
    import json

    recs = json.loads((tmp_path / "ev" / "results.json").read_text())
    assert {x["test_index"] for x in recs} == {7}
    by = {x["selector"]: x["gripper_moves"] for x in recs}
    assert by["min-regrasp"] <= min(by.values())
    with pytest.raises(ForceplanError, match="--first 9999 --tasks 2"):
        evaluate_selectors([], 2, 0, tmp_path / "ev2", first=9999)
    assert not (tmp_path / "ev2").exists()


def test_not_a_dataset_of_v2_is_refused(tmp_path):
    out = tmp_path / "v0"
    write_dataset("greedy", 1, out, seed=0)
    with pytest.raises(TrainingConfigError, match="ranked-candidates"):
        load_expert_steps(out)
    with pytest.raises(TrainingConfigError, match="no Minari dataset"):
        load_expert_steps(tmp_path / "nothing")


@pytest.mark.parametrize(
    "text, key",
    [
        ("selector: candidates\nppo: {n_envs: 0}\n", "ppo"),
        ("selector: candidates\nwhat: 1\n", "what"),
        ("selector: candidates\nenv: {id: forceplan/BaxterForceSequence-v0}\n", "env.id"),
        ("selector: candidates\nenv: {categories: [sawing]}\n", "env.categories"),
        ("selector: candidates\nseed: -3\n", "seed"),
        ("seed: 0\n", "selector"),
    ],
)
def test_config_errors_name_the_key(tmp_path, text, key):
    p = tmp_path / "c.yaml"
    p.write_text(text)
    with pytest.raises(TrainingConfigError, match=key):
        load_selector_config(p)


def test_a_bare_name_is_the_shipped_selector():
    from forceplan.policies.candidate_selector import SELECTOR_CHECKPOINT
    from forceplan.training.evaluate_candidates import parse_selectors

    assert parse_selectors(["rl"]) == [("rl", str(SELECTOR_CHECKPOINT))]
    model = load_selector(SELECTOR_CHECKPOINT)
    assert model.observation_space["candidates"].shape == (16, 10)
    with pytest.raises(ForceplanError, match="expected NAME=CHECKPOINT"):
        parse_selectors(["=x.zip"])
