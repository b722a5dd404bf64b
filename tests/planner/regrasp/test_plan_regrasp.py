"""PlanRegrasp's bound on grasp sequences (Alg. 1, layer 2), with Connect stubbed out."""

from __future__ import annotations

import pytest

from planner.regrasp.motion import ConnectFailed, RegraspOptions
from tests.planner.regrasp.test_holding import X, _bimanual_states, _planner


@pytest.mark.parametrize(("extra", "lengths"), [(1, [3, 5]), (None, [3, 5, 7, 7])])
def test_grasp_sequences_beyond_one_extra_release_are_not_tried(extra, lengths) -> None:
    # a regrasp of the left gripper only: the shortest sequence S, U(right), T releases once.
    # Connect fails each sequence at the link after its first unimanual grasp, so the grasp
    # graph loses that link and the next sequence is longer: 3, 5, 7, 7 nodes (1, 2, 3, 3
    # releases) within max_graph_attempts = 4. With max_extra_releases = 1 PlanRegrasp stops
    # after the 5-node (two-release) sequences and fails.
    rp = _planner(0.4)
    rp.options = RegraspOptions(max_extra_releases=extra, max_graph_attempts=4)
    (q, g), (_, g2) = _bimanual_states(2)
    assert g2["left"] != g["left"]
    tried: list[int] = []

    def fail(path, graph, j, state, target):
        tried.append(len(path))
        raise ConnectFailed((path[1], path[2]), "stub")

    rp.connect = fail
    with pytest.raises(ConnectFailed, match="stub"):
        rp.plan_regrasp((q, X), (g["left"], g["right"]), (q, X), (g2["left"], g["right"]))
    assert tried == lengths
