"""PlanRegrasp's bound on grasp sequences (Alg. 1, layer 2), with Connect stubbed out."""

from __future__ import annotations

import pytest

from forceplan.planner.regrasp.connect import _start_side
from forceplan.planner.regrasp.graph import GraspGraph
from forceplan.planner.regrasp.types import ConnectFailed, IntersectionEmpty, RegraspOptions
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


def test_start_side_names_the_empty_intersections_of_the_starts_own_grasp_pair() -> None:
    # q_s holds grasps (3, 7); the target moves the right gripper to 9
    graph = GraspGraph((3, 7), (3, 9), [5], [8], lambda a, b: True)
    ul = ("U", "left", 3)
    empty = lambda a, b: IntersectionEmpty((a, b), "empty")  # noqa: E731
    assert _start_side(empty(("S",), ul), graph, (3, 7))
    # the same grasp pair at another pose (a bimanual node after a detour)
    assert _start_side(empty(("B", 3, 7), ul), graph, (3, 7))
    # another grasp pair, a failed motion rather than an empty intersection, or a
    # unimanual -> bimanual edge: not the start's
    assert not _start_side(empty(("B", 3, 9), ul), graph, (3, 7))
    assert not _start_side(ConnectFailed((("S",), ul), "no closed chain"), graph, (3, 7))
    assert not _start_side(empty(ul, ("B", 3, 7)), graph, (3, 7))


@pytest.mark.parametrize(
    ("second", "start_side"), [(("B", "start"), True), (("B", "other"), False)]
)
def test_a_regrasp_whose_every_failure_is_the_starts_release_is_blamed_on_it(
    second, start_side
) -> None:
    # a regrasp of the right gripper only: the left alone cannot take the board from q_s
    # (an empty intersection at S), and after the detour through the right holder alone
    # the same grasp pair's release is empty again (start side), or another pair's is (not)
    rp = _planner(0.4)
    rp.options = RegraspOptions.defaults(max_extra_releases=1, max_graph_attempts=4)
    (q, g), (_, g2) = _bimanual_states(2)
    assert g2["right"] != g["right"]
    gs = (g["left"], g["right"])
    calls: list[list] = []

    def fail(path, graph, j, state, target):
        calls.append(path)
        if len(calls) == 1:
            raise IntersectionEmpty((path[0], path[1]), "empty at S")
        if second[1] == "start":  # the detour's bimanual node: the left back at its grasp
            b = path[2]
            assert b == ("B", *gs)
        else:
            b = ("B", g["left"], g2["right"])
        graph.grasps.setdefault(b, graph.grasps[("T",)])
        raise IntersectionEmpty((b, path[3]), "empty again")

    rp.connect = fail
    with pytest.raises(ConnectFailed) as e:
        rp.plan_regrasp((q, X), gs, (q, X), (g["left"], g2["right"]))
    assert len(calls) >= 2
    assert e.value.start_side is start_side
