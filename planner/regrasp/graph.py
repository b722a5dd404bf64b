"""Layer 2 (Sec. III-C, Alg. 1 PlanRegrasp lines 1-2): the grasp graph.

Nodes are bimanual grasps (left grasp, right grasp), unimanual grasps (arm,
grasp) and two special bimanual nodes ``S`` and ``T`` for the start and target
configurations (kept apart from the plain bimanual node of the same grasps so
that a regrasp that only changes an arm's IK solution still gets a path). A
bimanual and a unimanual node are joined when the unimanual grasp is one of
the bimanual's two. The graph is bipartite, so every path alternates
bimanual and unimanual grasps. Breadth-first search gives the shortest
sequence; :meth:`GraspGraph.remove_edge` drops a failing link.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from forceplan.planner.regrasp.types import Node


@dataclass(frozen=True)
class GraspNodes:
    """What a node means: the grasp index of each gripper on the object (None: not holding)."""

    left: int | None
    right: int | None


class GraspGraph:
    """The grasp graph of one regrasp.

    Args:
        start: (left grasp, right grasp) of q_s.
        target: (left grasp, right grasp) of q_t.
        left_grasps: Unimanual left grasps (those of q_s and q_t are added).
        right_grasps: Unimanual right grasps (likewise).
        compatible: Whether a (left, right) grasp pair may be held at once.
    """

    def __init__(
        self,
        start: tuple[int, int],
        target: tuple[int, int],
        left_grasps: Iterable[int],
        right_grasps: Iterable[int],
        compatible: Callable[[int, int], bool],
    ) -> None:
        self.start = start
        self.target = target
        L = sorted(set(left_grasps) | {start[0], target[0]})
        R = sorted(set(right_grasps) | {start[1], target[1]})
        self.adj: dict[Node, set[Node]] = {}
        self.grasps: dict[Node, GraspNodes] = {
            ("S",): GraspNodes(*start),
            ("T",): GraspNodes(*target),
        }
        for g in L:
            self.grasps[("U", "left", g)] = GraspNodes(g, None)
        for g in R:
            self.grasps[("U", "right", g)] = GraspNodes(None, g)
        for gl in L:
            for gr in R:
                if compatible(gl, gr):
                    b = ("B", gl, gr)
                    self.grasps[b] = GraspNodes(gl, gr)
                    self._link(b, ("U", "left", gl))
                    self._link(b, ("U", "right", gr))
        for s, (gl, gr) in ((("S",), start), (("T",), target)):
            self._link(s, ("U", "left", gl))
            self._link(s, ("U", "right", gr))

    def _link(self, a: Node, b: Node) -> None:
        self.adj.setdefault(a, set()).add(b)
        self.adj.setdefault(b, set()).add(a)

    @property
    def n_nodes(self) -> int:
        return len(self.adj)

    def remove_edge(self, a: Node, b: Node) -> None:
        """Drop the link a - b (a failing connection)."""
        self.adj.get(a, set()).discard(b)
        self.adj.get(b, set()).discard(a)

    def shortest_path(self, rank: Callable[[Node], float] | None = None) -> list[Node] | None:
        """Shortest alternating grasp sequence S, U, B, U, ..., T (BFS, deterministic ties).

        Args:
            rank: Optional preference among equally short sequences: neighbours are
                explored in increasing ``rank`` (then by name), so of two shortest
                sequences the one through the lower-ranked unimanual grasp next to S is
                returned (e.g. the gripper that can hold the object alone where it is).
        """
        src, dst = ("S",), ("T",)

        def order(b: Node) -> tuple[float, str]:
            return (rank(b) if rank is not None else 0.0, repr(b))

        prev: dict[Node, Node | None] = {src: None}
        dq: deque[Node] = deque([src])
        while dq:
            a = dq.popleft()
            if a == dst:
                break
            for b in sorted(self.adj.get(a, ()), key=order):
                if b not in prev:
                    prev[b] = a
                    dq.append(b)
        if dst not in prev:
            return None
        path: list[Node] = [dst]
        while prev[path[-1]] is not None:
            path.append(prev[path[-1]])  # type: ignore[arg-type]
        return path[::-1]
