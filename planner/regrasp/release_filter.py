"""The outer loop's lazy release filter: regrasps of a stable sequence that
:meth:`~forceplan.planner.regrasp.motion.release_checks.ReleaseChecks.release_ok` rules out
are made dearer in the layered search before any motion is planned for them."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.configurations import replaced_sample, state_of
from forceplan.planner.regrasp.connect import RegraspPlanner
from forceplan.planner.sequence.problem import Layer1Problem, StableSequence


def release_filter(
    problem: Layer1Problem,
    rp: RegraspPlanner,
    seq: StableSequence,
    X: pin.SE3,
    rel_ok: dict[tuple, bool],
    nodes: np.ndarray,
    pairs: np.ndarray,
    row: dict[tuple[int, int], int],
) -> list[tuple[int, int, str]]:
    """The regrasps of ``seq`` that :meth:`RegraspPlanner.release_ok` rules out.

    A regrasp moving gripper j is held by the other gripper k: its start configuration must
    release with holder k and its target configuration be regrasped with holder k (the same
    test, the closed chain run backwards). A regrasp moving both grippers passes when one of
    the two orders does. Results are memoised in ``rel_ok`` by (arm states, holder).

    Returns:
        (sample row, moved gripper index, ``leave`` | ``enter``) for each end that fails.
    """
    confs = seq.configurations
    # the verdicts this sequence needs, in the order the test below asks for them, decided
    # together (one batch of closed chains)
    need: list[tuple] = []
    for a, b in zip(confs[:-1], confs[1:], strict=True):
        moved = _moved(a, b)
        if len(moved) == 1:
            h = ARMS[1 - moved[0]]
            need += [(a, h), (b, h)]
        elif len(moved) == 2:
            need += [(a, ARMS[0]), (b, ARMS[1]), (a, ARMS[1]), (b, ARMS[0])]
    todo: dict[tuple, tuple] = {}
    for c, h in need:
        k = (c.left, c.right, h)
        if k not in rel_ok and k not in todo:
            q, grasps = state_of(problem, c)
            todo[k] = (q, dict(zip(ARMS, map(int, grasps), strict=True)), h)
    if todo:
        rel_ok.update(zip(todo, rp.releases_ok(list(todo.values()), X), strict=True))

    def ok(c, holder: str) -> bool:
        return rel_ok[(c.left, c.right, holder)]

    def row_of(c) -> int:
        k = (c.left, c.right)
        if k in row:
            return row[k]
        return row[replaced_sample(nodes, pairs, c.forces)]

    out: list[tuple[int, int, str]] = []
    for a, b in zip(confs[:-1], confs[1:], strict=True):
        moved = _moved(a, b)
        if len(moved) == 1:
            j = moved[0]
            h = ARMS[1 - j]
            if not ok(a, h):
                out.append((row_of(a), j, "leave"))
            if not ok(b, h):
                out.append((row_of(b), j, "enter"))
        elif len(moved) == 2:
            orders = [(ok(a, ARMS[0]), ok(b, ARMS[1])), (ok(a, ARMS[1]), ok(b, ARMS[0]))]
            if not any(x and y for x, y in orders):
                for j in (0, 1):
                    if not ok(a, ARMS[1 - j]):
                        out.append((row_of(a), j, "leave"))
                    if not ok(b, ARMS[1 - j]):
                        out.append((row_of(b), j, "enter"))
    return out


def _moved(a, b) -> list[int]:
    """The grippers (0 left, 1 right) whose arm state differs between configurations a and b."""
    return [j for j, (x, y) in enumerate(((a.left, b.left), (a.right, b.right))) if x != y]
