"""SequenceRegrasps' outcome records: one per regrasp planned, none for a reused or
reversed one, the failure's class and holder kept, the checks it spent."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from forceplan.planner.regrasp.sequence_regrasps import SequenceRegrasps
from forceplan.planner.regrasp.types import ConnectFailed, RegraspResult
from forceplan.planner.sequence.problem import SelectedConfiguration, StableSequence


class _FakePlanner:
    """Plans every regrasp, spending 7 checks, except into right arm state 2 (its left
    holder cannot hold alone: a ConnectFailed with holder ``left``, 5 checks)."""

    def __init__(self) -> None:
        self.checks = 0
        self.calls = 0

    def plan_regrasp(self, start, start_grasps, target, target_grasps):
        self.calls += 1
        if target_grasps[1] == 12:
            self.checks += 5
            raise ConnectFailed((("S",), ("T",)), "no release", holder="left")
        self.checks += 7
        return RegraspResult((), (("S",), ("T",)), True, 1)


def test_outcomes_record_each_planned_regrasp_once() -> None:
    st = lambda g: SimpleNamespace(q=np.zeros(7), grasp=g)  # noqa: E731
    problem = SimpleNamespace(
        reach=SimpleNamespace(states={"left": [st(0), st(1)], "right": [st(10), st(11), st(12)]})
    )
    rp = _FakePlanner()
    sr = SequenceRegrasps(problem, rp, pin.SE3.Identity(), None, 10.0, None)
    c = SelectedConfiguration
    seq = lambda *cs: StableSequence(cs, 0, 0, 0, None, {})  # noqa: E731
    # (0,0) -> (1,0) -> (1,1): two regrasps planned
    got = sr.plan(seq(c(0, 0, (0,)), c(1, 0, (1,)), c(1, 1, (2,))), 1)
    assert isinstance(got, tuple) and len(got[0]) == 2
    # the same again, then back (1,1) -> (1,0): reused and reversed, nothing planned
    got = sr.plan(seq(c(0, 0, (0,)), c(1, 0, (1,)), c(1, 1, (2,)), c(1, 0, (3,))), 2)
    assert isinstance(got, tuple) and len(got[0]) == 3
    # (1,0) -> (1,2) fails at its first release, held by the left gripper
    got = sr.plan(seq(c(0, 0, (0,)), c(1, 0, (1,)), c(1, 2, (2,))), 3)
    assert not isinstance(got, tuple)
    assert rp.calls == 3
    oc = sr.outcomes
    assert [(o["start"], o["target"], o["ok"]) for o in oc] == [
        ([0, 0], [1, 0], True),
        ([1, 0], [1, 1], True),
        ([1, 0], [1, 2], False),
    ]
    assert [o["checks"] for o in oc] == [7, 7, 5]
    assert oc[2]["failure"] == "RegraspFailure" and oc[2]["holder"] == "left"
    assert oc[2]["reason"] == "no release"
    assert oc[0]["failure"] is None and oc[0]["holder"] is None
    assert all(o["seconds"] >= 0 for o in oc)


def test_a_failure_of_the_starts_own_release_is_blamed_on_the_start_at_once() -> None:
    # PlanRegrasp found every release of q_s's grasp pair empty (start_side): the start is
    # blamed on the first failure, not only after failing to two targets; the same failure
    # without start_side (a later edge) is blamed on the target
    class _Empty(_FakePlanner):
        def __init__(self, start_side: bool) -> None:
            super().__init__()
            self.start_side = start_side

        def plan_regrasp(self, start, start_grasps, target, target_grasps):
            self.calls += 1
            e = ConnectFailed((("B", 1, 10), ("U", "left", 1)), "empty", holder=None)
            e.start_side = self.start_side
            raise e

    st = lambda g: SimpleNamespace(q=np.zeros(7), grasp=g)  # noqa: E731
    problem = SimpleNamespace(
        reach=SimpleNamespace(states={"left": [st(0), st(1)], "right": [st(10), st(11), st(12)]})
    )
    c = SelectedConfiguration
    seq = lambda *cs: StableSequence(cs, 0, 0, 0, None, {})  # noqa: E731
    for start_side, blamed in ((True, 0), (False, 1)):
        sr = SequenceRegrasps(problem, _Empty(start_side), pin.SE3.Identity(), None, 10.0, None)
        got = sr.plan(seq(c(1, 0, (0,)), c(1, 2, (1,))), 1)  # (1,0) -> (1,2)
        assert not isinstance(got, tuple)
        assert got.regrasp == 1 and got.blamed == blamed
