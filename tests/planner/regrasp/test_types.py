"""The regrasp layers' typed failures say in words what the outer loop reports, and a
regrasp reversed runs the same states back with S and T swapped."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.regrasp.types import (
    BlamedRegrasp,
    ConfigurationCollides,
    ConnectFailed,
    IntersectionEmpty,
    RegraspFailure,
    RegraspResult,
    RegraspTimeout,
    Segment,
    VerificationFailure,
    reversed_regrasp,
)


def test_failures_in_words() -> None:
    assert str(RegraspFailure("no path")) == "no path"
    assert str(VerificationFailure("collides")) == "its motion failed verification (collides)"
    blamed = BlamedRegrasp(2, 1, (4, 5), (3, 4), VerificationFailure("collides"))
    assert str(blamed) == (
        "regrasp 2 -> 3: its motion failed verification (collides) "
        "(blamed: the configuration for forces [3, 4])"
    )
    assert str(ConfigurationCollides(0)) == "configuration 1 collides at x"


def test_connect_failures_carry_their_edge() -> None:
    for cls in (ConnectFailed, IntersectionEmpty, RegraspTimeout):
        e = cls((("S",), ("U", "left", 3)), "why")
        assert isinstance(e, ConnectFailed)
        assert e.edge == (("S",), ("U", "left", 3)) and e.reason == "why" and str(e) == "why"
        assert e.holder is None
        assert cls((("S",), ("U", "left", 3)), "why", "left").holder == "left"
    assert RegraspFailure("why").holder is None and RegraspFailure("why", "right").holder == "right"


def test_reversed_regrasp_runs_the_states_back() -> None:
    q = {"left": np.zeros(7), "right": np.ones(7)}
    a, b = pin.SE3.Identity(), pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0]))
    segs = (
        Segment("both", {"left": 1, "right": 2}, {}, [(q, a), (q, b)]),
        Segment("right", {"right": 2}, {"left": [1, 7]}, [(q, b)]),
    )
    path = (("S",), ("U", "right", 2), ("T",))
    back = reversed_regrasp(RegraspResult(segs, path, True, 3))
    assert [s.holding for s in back.segments] == ["right", "both"]
    assert back.segments[0].free_grasps == {"left": [7, 1]}
    assert [X for _, X in back.segments[1].states] == [b, a]
    assert back.grasp_path == (("S",), ("U", "right", 2), ("T",))
    assert back.intermediate_pose and back.graph_attempts == 0
