"""``forceplan evaluate``: the selectors on a hand-made verdict matrix, and one held-out
task per category end to end with a smoke-trained checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from forceplan.envs.baselines import count_moves as count
from forceplan.envs.baselines import greedy_select
from forceplan.envs.force_sequence import BOX_CATEGORIES
from forceplan.planner.sequence.search import search_layers
from forceplan.training.evaluate import SELECTORS, evaluate, random_select

HELD_OUT_SEED = 0

RECORD_KEYS = {
    "category",
    "task",
    "test_index",
    "forces",
    "selector",
    "gripper_moves",
    "failed_choices",
    "checks_per_force",
}


def test_selectors_on_a_hand_made_matrix():
    # pairs A = (0,0), B = (1,0), C = (2,2); A resists f0, B f1, C f1 and f2
    slots = np.array([[0, 0], [1, 0], [2, 2]])
    S = np.array([[1, 0, 0], [0, 1, 0], [0, 1, 1]], dtype=bool)
    # greedy: A; at f1 B is one move from A, C two: B; at f2 only C, two more moves
    seq, checks = greedy_select(S, slots, np.random.default_rng(0))
    assert seq == [0, 1, 2] and count(seq, slots) == 3
    assert checks == 3 + (1 + 3) + (1 + 3)  # every pair at the start, then keep + all
    # the offline optimum goes A -> C at once: 2 moves
    path = search_layers(S, slots, np.array([1.0, 1.0]))
    assert path.cost == 2 and list(path.nodes) == [0, 2, 2] and count(path.nodes, slots) == 2
    # random: a stable pair for every force, kept while it is stable
    for seed in range(5):
        seq, checks = random_select(S, np.random.default_rng(seed))
        assert all(S[c, i] for i, c in enumerate(seq))
        assert seq[0] == 0 and seq[1] in (1, 2) and seq[2] == 2
        assert count(seq, slots) == (2 if seq[1] == 2 else 3)
        assert checks >= S.shape[1]
    # ties at random, but only among the cheapest
    S = np.array([[1, 0], [0, 1], [0, 1], [0, 1]], dtype=bool)
    slots = np.array([[0, 0], [0, 1], [1, 0], [1, 1]])
    picks = {greedy_select(S, slots, np.random.default_rng(s))[0][1] for s in range(20)}
    assert picks == {1, 2}


def test_evaluate_one_task_per_category(smoke_proposer: Path, tmp_path: Path):
    text = evaluate(smoke_proposer, 1, HELD_OUT_SEED, tmp_path, categories=list(BOX_CATEGORIES))
    records = json.loads((tmp_path / "results.json").read_text())
    assert (tmp_path / "summary.md").read_text() == text
    assert (tmp_path / "selectors.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert records and all(set(r) == RECORD_KEYS for r in records)
    played = sorted({r["category"] for r in records})
    assert set(played) <= set(BOX_CATEGORIES) and len(played) >= 2
    skipped = set(BOX_CATEGORIES) - set(played)
    n_pairs = 32  # configs/training_smoke.yaml
    for cat in played:
        rr = {r["selector"]: r for r in records if r["category"] == cat}
        assert set(rr) == set(SELECTORS), cat  # one task: one record per selector
        assert len({r["task"] for r in rr.values()}) == 1
        assert all(r["forces"] >= 1 and r["failed_choices"] == 0 for r in rr.values())
        # the offline optimum over the same pairs and verdicts moves least
        best = rr["min-regrasp"]["gripper_moves"]
        assert all(best <= r["gripper_moves"] for r in rr.values()), (cat, rr)
        assert rr["min-regrasp"]["checks_per_force"] == n_pairs
        # greedy checks its pair for every force, every pair when it must move
        assert 1 <= rr["greedy"]["checks_per_force"] <= n_pairs + 1
        assert 1 <= rr["learned"]["checks_per_force"] <= n_pairs
        assert f"| {cat} | min-regrasp | {best:.2f} ± 0.00 |" in text
    assert "Gap closed by the learned selector" in text
    if skipped:
        assert "Skipped (a force no slot pair resists)" in text
        assert all(f"{c}: 1" in text for c in skipped)
    # the same seed, the same results
    again = tmp_path / "again"
    evaluate(smoke_proposer, 1, HELD_OUT_SEED, again, categories=list(BOX_CATEGORIES))
    assert json.loads((again / "results.json").read_text()) == records
