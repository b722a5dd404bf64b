"""Stability verdicts decided where a search needs them.

The cheap exact stages of the stability check
(:meth:`~forceplan.planner.stability.table.StabilityTable.decide_cheap`: grasp-only
rejections and two closed-form certificates) decide most (configuration, force) verdicts
in one vectorised pass; the rest stay *undecided* and each costs projections, a
null-space search and perhaps an LP (:meth:`~forceplan.planner.stability.table.StabilityTable.resolve`).
A search over the layered graph needs only the verdicts its optimal path uses:

* the *optimistic* matrix counts every undecided verdict stable, so its optimum bounds the
  exact one from below (more links can only lower a path's cost);
* the undecided verdicts the optimistic path uses are resolved exactly and the search runs
  again, until its path uses certified verdicts only. That path is then feasible for the
  exact matrix and no dearer than its optimum: it is an optimum of the exact matrix.

Each verdict resolved is the exact check's verdict for that cell (the stages decide cells
independently), so every answer equals the one over the fully checked matrix, up to the
choice among equally cheap paths.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forceplan.planner.sequence.search import LayeredPath
from forceplan.planner.stability.table import StabilityTable


class LazyVerdicts:
    """Verdicts of configurations against forces, resolved on demand.

    Attributes:
        optimistic: Certified stable, or undecided. Shape (n, m) bool, updated in place as
            verdicts are resolved (a resolved unstable verdict turns False).
        undecided: Verdicts the cheap stages left open and no search has needed yet.
            Shape (n, m) bool.
        checks: (configuration, force) pairs checked: every one, since the cheap stages
            examine each (the convention of layer 1's ``lazy_search``); resolving an open
            verdict completes a check already counted.
        resolved: Open verdicts resolved so far.
    """

    def __init__(self, table: StabilityTable, wrenches: np.ndarray) -> None:
        """Decide the cheap verdicts of the table's configurations against ``wrenches``.

        Args:
            table: The configurations' stability table (rows 0 … n-1).
            wrenches: The forces' wrenches, weight included. Shape (m, 6) [N, N·m].
        """
        self.table = table
        self.wrenches = np.atleast_2d(np.asarray(wrenches, dtype=float))
        stable, und = table.decide_cheap(self.wrenches)
        self.optimistic = stable | und
        self.undecided = und
        self.checks = int(und.size)
        self.resolved = 0

    def resolve(self, c: np.ndarray, j: np.ndarray) -> None:
        """Resolve the undecided verdicts (c, j) exactly. Shapes (P,) int, (P,) int."""
        c, j = np.asarray(c, dtype=int), np.asarray(j, dtype=int)
        keep = self.undecided[c, j]
        c, j = c[keep], j[keep]
        if not c.size:
            return
        self.optimistic[c, j] = self.table.resolve(c, j, self.wrenches)
        self.undecided[c, j] = False
        self.resolved += int(c.size)

    def resolve_rows(self, rows: np.ndarray) -> None:
        """Resolve every undecided verdict of configurations ``rows`` (k,) int: a search's
        next path mostly reuses the configurations of the last one, against other forces."""
        rows = np.unique(np.asarray(rows, dtype=int))
        rr, jj = np.nonzero(self.undecided[rows])
        self.resolve(rows[rr], jj)

    def prove_columns(self, rows: np.ndarray | None = None) -> None:
        """Make ``optimistic[rows].any(axis=0)`` exact: in every force's column with no
        certified stable verdict among ``rows``, resolve its undecided verdicts there.

        Args:
            rows: Mask of the configurations that count. Shape (n,) bool; None: all.
        """
        certified = self.optimistic & ~self.undecided
        und = self.undecided
        if rows is not None:
            certified = certified & rows[:, None]
            und = und & rows[:, None]
        cols = np.flatnonzero(~certified.any(axis=0) & und.any(axis=0))
        if cols.size:
            c, jj = np.nonzero(und[:, cols])
            self.resolve(c, cols[jj])

    def search(
        self,
        search: Callable[[np.ndarray], LayeredPath | None],
        max_rounds: int = 40,
        first_path: LayeredPath | None = None,
    ) -> LayeredPath | None:
        """The optimum of ``search`` over the exact verdicts (module doc).

        Args:
            search: An exact layered search over a verdict matrix (n, m) bool.
            max_rounds: Rounds before every remaining verdict is resolved at once.
            first_path: ``search`` over ``optimistic`` as it is now, when already known:
                the first round's path.

        Returns:
            Its path over the exact verdicts, or None where it finds none.
        """
        m = self.optimistic.shape[1]
        for r in range(max_rounds):
            path = first_path if r == 0 and first_path is not None else search(self.optimistic)
            if path is None:  # none even counting the undecided verdicts stable
                return None
            used = self.undecided[path.nodes, np.arange(m)]
            if not used.any():
                return path
            self.resolve_rows(path.nodes[used])
        c, j = np.nonzero(self.undecided)
        self.resolve(c, j)
        return search(self.optimistic)

    def extend(self, stable: np.ndarray) -> None:
        """Append configurations whose verdicts are all decided (their checks counted by
        whoever decided them). Shape (k, m) bool."""
        stable = np.asarray(stable, dtype=bool).reshape(-1, self.optimistic.shape[1])
        self.optimistic = np.vstack([self.optimistic, stable])
        self.undecided = np.vstack([self.undecided, np.zeros_like(stable)])


__all__ = ["LazyVerdicts"]
