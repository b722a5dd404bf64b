"""The outer loop's lazy release filter on a small synthetic sequence with known verdicts."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from forceplan.planner.regrasp.release_filter import release_filter


def _conf(left: int, right: int, forces: tuple[int, ...]) -> SimpleNamespace:
    return SimpleNamespace(left=left, right=right, forces=forces)


A, B, C, D = _conf(0, 0, (0,)), _conf(0, 1, (1,)), _conf(2, 1, (2,)), _conf(3, 4, (3,))
ROW = {(0, 0): 0, (0, 1): 1, (2, 1): 2, (3, 4): 3}
PAIRS = np.array([[0, 0], [0, 1], [2, 1], [3, 4]])


def _run(verdicts: dict[tuple, bool]) -> list[tuple[int, int, str]]:
    seq = SimpleNamespace(configurations=(A, B, C, D))
    # every verdict is given: the filter must not need the planner
    return release_filter(None, None, seq, None, dict(verdicts), np.arange(4), PAIRS, ROW)


BASE = {
    (0, 0, "left"): True,  # A releases its right gripper, held by the left
    (0, 1, "left"): False,  # ... but B cannot be regrasped held by the left
    (0, 1, "right"): True,
    (2, 1, "right"): True,
    (2, 1, "left"): False,
}


def test_single_moves_check_both_ends_with_the_staying_holder() -> None:
    # A->B moves the right gripper (index 1): B's end fails; B->C (left moves, right
    # holds) passes at both ends; C->D moves both: the order right-then-left passes
    out = _run({**BASE, (3, 4, "left"): True, (3, 4, "right"): False})
    assert out == [(1, 1, "enter")]


def test_a_double_move_fails_only_when_both_orders_fail() -> None:
    out = _run({**BASE, (3, 4, "left"): False, (3, 4, "right"): False})
    assert out == [(1, 1, "enter"), (3, 0, "enter"), (2, 1, "leave"), (3, 1, "enter")]
