"""The learned regrasp-success prior: its costs carry the model's log-odds exactly, bad
model files are refused by field, and the shipped model loads."""

from __future__ import annotations

import json

import numpy as np
import pytest

from forceplan.planner.errors import ForceplanError
from forceplan.planner.regrasp.success_model import (
    DEFAULT_MODEL,
    FEATURES,
    ROLES,
    RegraspSuccessModel,
    role_costs,
)

NF = len(FEATURES)


def _model(rng: np.random.Generator) -> RegraspSuccessModel:
    return RegraspSuccessModel(
        rng.normal(size=NF),
        rng.uniform(0.5, 2.0, size=NF),
        {r: rng.normal(size=NF) for r in ROLES},
        holder_right=0.3,
        bias=-0.2,
    )


def test_role_costs_by_hand() -> None:
    """One feature (``release_angle``) with weight -2 for the holder, unit scale: the states'
    hold scores are -2·angle, the best state (smallest angle) costs 0 and the others
    weight × 2 × (their angle - the smallest)."""
    w = {r: np.zeros(NF) for r in ROLES}
    i = FEATURES.index("release_angle")
    w["hold"][i] = -2.0
    m = RegraspSuccessModel(np.zeros(NF), np.ones(NF), w, holder_right=0.0, bias=0.0)
    f_left = np.zeros((3, NF))
    f_left[:, i] = [0.5, 0.2, 0.9]
    f_right = np.zeros((2, NF))
    f_right[:, i] = [0.4, 0.4]
    pairs = np.array([[0, 0], [1, 1], [2, 0]])
    c = role_costs(m, {"left": f_left, "right": f_right}, pairs, weight=0.5)
    np.testing.assert_allclose(c["hold"][:, 0], 0.5 * 2.0 * np.array([0.3, 0.0, 0.7]))
    np.testing.assert_allclose(c["hold"][:, 1], 0.0)
    np.testing.assert_allclose(c["leave"], 0.0)
    np.testing.assert_allclose(c["enter"], 0.0)


def test_costs_of_a_regrasp_are_minus_its_log_odds_up_to_a_constant() -> None:
    """For every one-gripper regrasp (holder h, mover j from state a to b) the sum
    hold[h] + leave[a] + enter[b] equals weight × (C_h - logit), C_h depending only on which
    gripper holds: the separable costs rank regrasps exactly as the model does."""
    rng = np.random.default_rng(5)
    m = _model(rng)
    F = {"left": rng.normal(size=(6, NF)), "right": rng.normal(size=(5, NF))}
    pairs = np.array([[a, b] for a in range(6) for b in range(5)])
    wgt = 0.7
    c = role_costs(m, F, pairs, wgt)
    arms = ("left", "right")
    consts: dict[int, list[float]] = {0: [], 1: []}
    for src in range(len(pairs)):
        for tgt in range(len(pairs)):
            for h in (0, 1):
                j = 1 - h
                if pairs[src, h] != pairs[tgt, h] or pairs[src, j] == pairs[tgt, j]:
                    continue  # a one-gripper regrasp: the holder keeps its state, j moves
                total = c["hold"][tgt, h] + c["leave"][src, j] + c["enter"][tgt, j]
                logit = m.logit(
                    F[arms[h]][pairs[tgt, h]],
                    F[arms[j]][pairs[src, j]],
                    F[arms[j]][pairs[tgt, j]],
                    h == 1,
                )
                consts[h].append(total / wgt + logit)
    for h in (0, 1):
        assert len(consts[h]) > 3
        np.testing.assert_allclose(consts[h], consts[h][0])


def test_bad_model_files_are_refused_by_field(tmp_path) -> None:
    rng = np.random.default_rng(0)
    good = _model(rng).to_dict()
    assert RegraspSuccessModel.from_dict(good).bias == pytest.approx(-0.2)
    cases = {
        "features": {**good, "features": ["x"]},
        "scale": {**good, "scale": [0.0] * NF},
        "weights": {**good, "weights": {"hold": [0.0] * NF}},
        "weights.leave": {**good, "weights": {**good["weights"], "leave": [1.0, "a"]}},
        "bias": {**good, "bias": float("nan")},
        "mean": {**good, "mean": [1.0] * (NF - 1)},
    }
    for field, d in cases.items():
        with pytest.raises(ForceplanError, match=field):
            RegraspSuccessModel.from_dict(d)
    p = tmp_path / "m.json"
    p.write_text("{not json")
    with pytest.raises(ForceplanError, match=str(p)):
        RegraspSuccessModel.load(p)
    p.write_text(json.dumps(good))
    assert RegraspSuccessModel.load(p).to_dict() == good


def test_shipped_model_loads() -> None:
    m = RegraspSuccessModel.load(DEFAULT_MODEL)
    assert all(m.weights[r].shape == (NF,) for r in ROLES)
    assert "regrasps" in m.description
