"""Training smoke test, determinism under a seed, config parsing."""

from __future__ import annotations

import numpy as np
import pytest

from forceplan.training.config import TrainingConfigError, load_config
from forceplan.training.train import train


def _params(path):
    from sb3_contrib import MaskablePPO

    m = MaskablePPO.load(str(path), device="cpu")
    return np.concatenate([p.detach().numpy().ravel() for p in m.policy.parameters()])


def test_smoke_and_determinism(tmp_path):
    cfg = load_config("configs/training_smoke.yaml")
    a = train(cfg, tmp_path / "a")
    b = train(cfg, tmp_path / "b")
    assert a.checkpoint.is_file() and a.timesteps >= 128
    assert (tmp_path / "a" / "progress.csv").is_file() and (
        tmp_path / "a" / "pretrain.csv"
    ).is_file()
    assert (tmp_path / "a" / "pair_head.csv").is_file()  # the pair-conditioned head's log
    assert np.array_equal(_params(a.checkpoint), _params(b.checkpoint))
    # resume continues the step count
    c = train(cfg.with_overrides(steps=192), tmp_path / "c", resume=a.checkpoint)
    assert c.timesteps >= 192


def test_config_errors(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("seed: 0\nppo: {n_steps: -1}\n")
    with pytest.raises(TrainingConfigError, match="ppo.n_steps"):
        load_config(p)
    p.write_text("seed: 0\nwhat: 1\n")
    with pytest.raises(TrainingConfigError, match="what"):
        load_config(p)
    cfg = load_config("configs/training.yaml")
    assert cfg.with_overrides(steps=10).ppo.total_timesteps == 10
