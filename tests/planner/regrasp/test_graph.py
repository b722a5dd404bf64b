"""Layer 2: the grasp graph's shortest alternating sequence."""

from __future__ import annotations

from forceplan.planner.regrasp.graph import GraspGraph


def _compatible(a: int, b: int) -> bool:
    return a != b  # grasps are points 0..9; two grippers never on the same one


def test_one_arm_regrasp_is_release_and_regrasp() -> None:
    g = GraspGraph((1, 5), (2, 5), [3], [6], _compatible)
    assert g.shortest_path() == [("S",), ("U", "right", 5), ("T",)]


def test_both_arms_move_through_an_intermediate_bimanual_grasp() -> None:
    g = GraspGraph((1, 5), (2, 6), [], [], _compatible)
    p = g.shortest_path()
    assert p is not None and len(p) == 5
    assert p[0] == ("S",) and p[-1] == ("T",)
    assert p[2] in (("B", 2, 5), ("B", 1, 6))
    kinds = [n[0] for n in p[1:-1]]
    assert kinds == ["U", "B", "U"]


def test_removing_edges_gives_the_next_path_and_then_none() -> None:
    g = GraspGraph((1, 5), (2, 5), [], [], _compatible)
    g.remove_edge(("S",), ("U", "right", 5))
    p = g.shortest_path()
    # keep left 1, move right elsewhere, then move left: S U(l1) B(1,?) ... or via the target's
    assert p is not None and p[1] == ("U", "left", 1)
    g.remove_edge(("S",), ("U", "left", 1))
    assert g.shortest_path() is None


def test_same_grasps_different_joints_still_have_a_path() -> None:
    g = GraspGraph((1, 5), (1, 5), [], [], _compatible)
    p = g.shortest_path()
    assert p is not None and len(p) == 3
