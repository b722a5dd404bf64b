"""Fitting the regrasp-success prior: known weights are recovered from synthetic
outcomes, the AUC is the textbook one on a case worked out by hand, the shipped model is
refitted from its data, and bad records are refused by file, line and field."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from forceplan.planner.regrasp.success_model import DEFAULT_MODEL, FEATURES, ROLES
from forceplan.training.regrasp_success import (
    Examples,
    auc,
    cross_validated_auc,
    fit,
    main,
)

ROOT = Path(__file__).resolve().parents[2]
TRAIN = ROOT / "docs" / "results" / "regrasp_success" / "outcomes_train.jsonl"

NF = len(FEATURES)


def test_auc_by_hand() -> None:
    # positives at 0.9 and 0.4, negatives at 0.5 and 0.1: 3 of the 4 (positive, negative)
    # pairs are ordered, so the AUC is 0.75; a tie counts half
    assert auc(np.array([0.9, 0.4, 0.5, 0.1]), np.array([1, 1, 0, 0])) == 0.75
    assert auc(np.array([0.5, 0.5]), np.array([1, 0])) == 0.5


def test_fit_recovers_known_weights() -> None:
    """Outcomes drawn from a known logistic model of the three roles: the fitted log-odds
    follow the true ones closely, and the cross-validated AUC is near the true model's."""
    rng = np.random.default_rng(11)
    n = 6000
    H, L, E = (rng.normal(size=(n, NF)) for _ in range(3))
    right = rng.integers(2, size=n).astype(float)
    true = {r: np.zeros(NF) for r in ROLES}
    true["hold"][FEATURES.index("release_angle")] = -1.5
    true["leave"][FEATURES.index("margin")] = 1.0
    true["enter"][FEATURES.index("travel")] = -0.8
    logit = 0.4 + H @ true["hold"] + L @ true["leave"] + E @ true["enter"] + 0.5 * right
    ok = (rng.random(n) < 1 / (1 + np.exp(-logit))).astype(float)
    tasks = np.array([f"t{i // 10}" for i in range(n)])
    ex = Examples(H, L, E, right, ok, tasks)
    m = fit(ex, lam=1.0)
    got = np.array([m.logit(H[i], L[i], E[i], bool(right[i])) for i in range(200)])
    assert np.corrcoef(got, logit[:200])[0, 1] > 0.98
    assert abs(m.holder_right - 0.5) < 0.2
    i = FEATURES.index("release_angle")
    assert abs(m.weights["hold"][i] / m.scale[i] - (-1.5)) < 0.25
    assert abs(cross_validated_auc(ex, 1.0) - auc(logit, ok)) < 0.02


def test_the_shipped_model_is_refitted_from_its_training_data(tmp_path) -> None:
    out = tmp_path / "m.json"
    assert main(["fit", str(TRAIN), "--out", str(out)]) == 0
    got, shipped = json.loads(out.read_text()), json.loads(DEFAULT_MODEL.read_text())
    assert got["features"] == shipped["features"]
    for key in ("mean", "scale"):
        np.testing.assert_allclose(got[key], shipped[key], rtol=0, atol=1e-12)
    for role in ROLES:
        np.testing.assert_allclose(got["weights"][role], shipped["weights"][role], atol=1e-12)
    assert got["description"] == shipped["description"]


GOOD = {
    "task": "tick-drilling-1-000",
    "category": "tick-drilling",
    "seed": 1,
    "mass_kg": 0.4,
    "pose": [0.62, 0.0, 0.15, 0.0, 0.0, 0.0, 1.0],
    "outcomes": [{"start": [1, 2], "target": [1, 3], "ok": True}],
}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"category": None}, "missing field 'category'"),
        ({"task": "t"}, "field 'task': tick-drilling-1-INDEX expected"),
        ({"seed": -1}, "field 'seed'"),
        ({"mass_kg": float("nan")}, "field 'mass_kg'"),
        ({"pose": [0.62, 0.0]}, "field 'pose'"),
        ({"outcomes": [{"start": [1, 2], "target": [1, "a"], "ok": True}]}, "outcomes[0].target"),
        ({"outcomes": [{"start": [1, 2], "target": [1, 3], "ok": 1}]}, "outcomes[0].ok"),
        ({"outcomes": [{"start": [1, 2], "ok": True}]}, "outcomes[0]: missing field 'target'"),
        ({"outcomes": [{"start": [1, 2], "target": [1, 99999], "ok": True}]}, "arm state 99999"),
    ],
)
def test_a_bad_record_is_refused_by_line_and_field(tmp_path, capsys, change, message) -> None:
    rec = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    src = tmp_path / "o.jsonl"
    src.write_text(json.dumps({"command": "meta"}) + "\n" + json.dumps(rec) + "\n")
    out = tmp_path / "m.json"
    assert main(["fit", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    if "arm state" not in message:  # refused as it is read: on line 2
        assert "line 2" in err
    assert not out.exists()


def test_fit_refuses_to_overwrite_its_input(tmp_path, capsys) -> None:
    src = tmp_path / "o.jsonl"
    src.write_text(json.dumps(GOOD) + "\n")
    before = src.read_bytes()
    assert main(["fit", str(src), "--out", str(src)]) == 2
    assert "refusing to overwrite" in capsys.readouterr().err
    assert src.read_bytes() == before
