"""Fitting the regrasp-success prior: known weights are recovered from synthetic
outcomes, and the AUC is the textbook one on a case worked out by hand."""

from __future__ import annotations

import numpy as np

from forceplan.planner.regrasp.success_model import FEATURES, ROLES
from forceplan.training.regrasp_success import Examples, auc, cross_validated_auc, fit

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
