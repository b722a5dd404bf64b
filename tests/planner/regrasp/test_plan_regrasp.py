"""PlanRegrasp's bound on grasp sequences (Alg. 1, layer 2), with Connect stubbed out."""

from __future__ import annotations

import pytest

from forceplan.planner.regrasp.types import ConnectFailed, RegraspOptions
from tests.planner.regrasp.test_holding import X, _bimanual_states, _planner


@pytest.mark.parametrize(("extra", "lengths"), [(1, [3, 5]), (None, [3, 5, 7, 7])])
def test_grasp_sequences_beyond_one_extra_release_are_not_tried(extra, lengths) -> None:
    # a regrasp of the left gripper only: the shortest sequence S, U(right), T releases once.
    # Connect fails each sequence at the link after its first unimanual grasp, so the grasp
    # graph loses that link and the next sequence is longer: 3, 5, 7, 7 nodes (1, 2, 3, 3
    # releases) within max_graph_attempts = 4. With max_extra_releases = 1 PlanRegrasp stops
    # after the 5-node (two-release) sequences and fails.
    rp = _planner(0.4)
    rp.options = RegraspOptions.defaults(max_extra_releases=extra, max_graph_attempts=4)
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


def test_target_candidates_projected_from_the_target_end_at_its_joints() -> None:
    # regrasp states on the target's side projected from q_t (0.4 kg board, no sampled
    # poses): each candidate is held by the holder alone, both grippers are at their grasps,
    # and its closed chain runs from the candidate back to exactly q_t, every state valid
    from dataclasses import replace

    import numpy as np

    rp = _planner(0.4)
    rp.options = replace(rp.options, pose_tries=0, regrasp_projections=4)
    rp._start_regrasp_budget()
    seen = 0
    for q, g in _bimanual_states(4):
        assert not rp.stable(q, X, {"right": g["right"]})  # no regrasp at x itself
        for (q2, X2), chain in rp._target_candidates(g, "right", (q, X)):
            assert rp.stable(q2, X2, {"right": g["right"]})
            for arm in ("left", "right"):
                T = rp.kin[arm].pose(q2[arm])
                np.testing.assert_allclose(T, (X2 * rp.grasp_se3(g[arm])).homogeneous, atol=1e-4)
            assert chain[0][1] is X2 and chain[-1][1] is X
            for arm in ("left", "right"):
                np.testing.assert_allclose(chain[-1][0][arm], q[arm])
            assert all(rp.valid(s, Y, g) for s, Y in chain)
            seen += 1
    assert seen > 0
    # without projections (and no sampled poses) there is no candidate at all
    rp.options = replace(rp.options, regrasp_projections=0)
    assert all(not list(rp._target_candidates(g, "right", (q, X))) for q, g in _bimanual_states(4))
