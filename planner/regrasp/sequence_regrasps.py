"""Alg. 1 lines 4-5 of the outer loop: the regrasps t_i = PlanRegrasp(q_{i-1}, q_i) of a
stable sequence (q_0, Q), memoised across the sequences the outer loop tries.

A regrasp planned once (or its reverse) is reused; the approach from q_0 is planned by
:meth:`~forceplan.planner.regrasp.connect.RegraspPlanner.approach_from_start`, the others by
:meth:`~forceplan.planner.regrasp.connect.RegraspPlanner.plan_regrasp`; the independent
verifier has the last word on each. A failed regrasp comes back as a
:class:`~forceplan.planner.regrasp.types.BlamedRegrasp`: which configuration the outer loop
should blame for it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from forceplan.planner.errors import PlanningTimeout
from forceplan.planner.regrasp.configurations import state_of
from forceplan.planner.regrasp.connect import RegraspPlanner
from forceplan.planner.regrasp.types import (
    BlamedRegrasp,
    ConnectFailed,
    RegraspFailure,
    RegraspResult,
    RegraspTimeout,
    State,
    VerificationFailure,
    reversed_regrasp,
    segment_to_dict,
)
from forceplan.planner.sequence.problem import Layer1Problem, StableSequence

log = logging.getLogger(__name__)

#: The independent check of regrasp i -> i+1 of a sequence: its first message, or None.
Verify = Callable[[StableSequence, int, RegraspResult], "str | None"]


class SequenceRegrasps:
    """The regrasps of the stable sequences of one task.

    Args:
        problem: Layer-1 problem (arm states, grasps).
        rp: The regrasp planner.
        X: The object pose x.
        q0: The start's joints {arm: (7,)} [rad] (None: the plan starts at q_1).
        time_limit: The whole call's budget [s] (for messages).
        verify: The independent check of each planned regrasp (None: none); a regrasp that
            fails it counts as failed.
    """

    def __init__(
        self,
        problem: Layer1Problem,
        rp: RegraspPlanner,
        X: pin.SE3,
        q0: dict[str, np.ndarray] | None,
        time_limit: float,
        verify: Verify | None,
    ) -> None:
        self.problem = problem
        self.rp = rp
        self.X = X
        self.q0 = q0
        self.time_limit = time_limit
        self.verify = verify
        #: Planned regrasps by (start, target) arm states (``("q0",)``: the start q_0).
        self.cache: dict[tuple, RegraspResult | RegraspFailure] = {}
        #: Regrasps whose start could not release (blamed on the start).
        self.blame_from: set[tuple] = set()
        #: Targets of failed regrasps per start.
        self.fails_from: dict[tuple, set[tuple[int, int]]] = {}
        #: Time [s] spent planning and verifying regrasps.
        self.time_s = 0.0
        #: One record per regrasp planned (not reversed, not reused), in order: ``start`` and
        #: ``target`` arm states (left, right) (``start`` None: the approach from q_0),
        #: ``ok``, ``failure`` (its class name, or None), ``holder``, ``reason``, ``seconds`` and
        #: ``checks`` (validity checks spent): the data a regrasp-success model learns from.
        self.outcomes: list[dict] = []

    def plan(
        self, seq: StableSequence, attempt: int
    ) -> tuple[list[dict], list[dict]] | BlamedRegrasp:
        """PlanRegrasp for each consecutive pair of (q_0, Q), regrasps planned before
        reused; ``attempt``: the outer loop's sequence search (for messages).

        Returns:
            (the plan file's ``trajectories``, the per-regrasp statistics), or the first
            failed regrasp with the configuration blamed for it.
        """
        trajectories: list[dict] = []
        regrasps: list[dict] = []
        X = self.X
        prev_key: tuple = ("q0",)
        prev_state = (self.q0, X)
        prev_grasps: tuple[int, int] | None = None
        for i, c in enumerate(seq.configurations):
            if self.q0 is None and i == 0:  # no start: the plan begins holding the object at q_1
                q, grasps = state_of(self.problem, c)
                prev_key, prev_state, prev_grasps = (c.left, c.right), (q, X), grasps
                continue
            key = (prev_key, (c.left, c.right))
            q, grasps = state_of(self.problem, c)
            if key not in self.cache:
                self._plan_regrasp(seq, i, attempt, key, prev_state, prev_grasps, (q, X), grasps)
            res = self.cache[key]
            if isinstance(res, RegraspFailure):
                return self._blamed(seq, i, key, res)
            trajectories.append(
                {
                    "from": i,
                    "to": i + 1,
                    "segments": [segment_to_dict(s, self.problem.grasps) for s in res.segments],
                }
            )
            regrasps.append(
                {
                    "from": i,
                    "to": i + 1,
                    "intermediate_pose": bool(res.intermediate_pose),
                    "grasp_path": [list(map(str, n_)) for n_ in res.grasp_path],
                    "graph_attempts": res.graph_attempts,
                }
            )
            prev_key, prev_state, prev_grasps = (c.left, c.right), (q, X), grasps
        return trajectories, regrasps

    def _plan_regrasp(
        self,
        seq: StableSequence,
        i: int,
        attempt: int,
        key: tuple,
        start: tuple[dict[str, np.ndarray] | None, pin.SE3],
        start_grasps: tuple[int, int] | None,
        target: State,
        target_grasps: tuple[int, int],
    ) -> None:
        """t_i = PlanRegrasp(q_{i-1}, q_i) into ``cache[key]``: the regrasp the other way
        reversed when planned already, the approach from q_0 (``start_grasps`` None), else
        :meth:`~forceplan.planner.regrasp.connect.RegraspPlanner.plan_regrasp`; then checked
        by ``verify``.

        Raises:
            PlanningTimeout: the budget ran out (names the regrasp in progress).
        """
        tc = time.perf_counter()
        checks0 = self.rp.checks
        back = self.cache.get((key[1], key[0]))
        try:
            if isinstance(back, RegraspResult):
                # planned the other way already: the same motion reversed
                self.cache[key] = reversed_regrasp(back)
            elif start_grasps is None:
                segs = self.rp.approach_from_start(start[0], self.X, target, target_grasps)
                self.cache[key] = RegraspResult(tuple(segs), (), False, 0)
            else:
                self.cache[key] = self.rp.plan_regrasp(start, start_grasps, target, target_grasps)
        except ConnectFailed as e:
            self.cache[key] = RegraspFailure(e.reason, e.holder)
            if (e.edge[0] == ("S",) or e.start_side) and not isinstance(e, RegraspTimeout):
                self.blame_from.add(key)  # the start could not release: blame q_i
        except PlanningTimeout:
            raise PlanningTimeout(
                f"time budget of {self.time_limit:.1f} s ran out while planning regrasp {i} -> "
                f"{i + 1} (sequence attempt {attempt})"
            ) from None
        finally:
            self.time_s += time.perf_counter() - tc
        res = self.cache[key]
        if isinstance(res, RegraspResult) and self.verify is not None:
            # the independent verifier has the last word: a regrasp whose motion fails it
            # counts as a failed regrasp (so a written plan always verifies)
            tv = time.perf_counter()
            why = self.verify(seq, i, res)
            self.time_s += time.perf_counter() - tv
            if why is not None:
                log.info("regrasp %d -> %d fails verification: %s", i, i + 1, why)
                self.cache[key] = VerificationFailure(why)
        if not isinstance(back, RegraspResult):
            res = self.cache[key]
            failed = isinstance(res, RegraspFailure)
            self.outcomes.append(
                {
                    "start": None if start_grasps is None else [int(x) for x in key[0]],
                    "target": [int(x) for x in key[1]],
                    "ok": not failed,
                    "failure": type(res).__name__ if failed else None,
                    "holder": res.holder if failed else None,
                    "reason": str(res.reason)[:200] if failed else None,
                    "seconds": time.perf_counter() - tc,
                    "checks": int(self.rp.checks - checks0),
                }
            )

    def _blamed(
        self, seq: StableSequence, i: int, key: tuple, failure: RegraspFailure
    ) -> BlamedRegrasp:
        """The failed regrasp i -> i+1 with the configuration blamed for it: its target, or
        its start when the start could not release or failed to regrasp to two different
        targets (its grippers are the ones that cannot let go; measured on heavy random
        drilling: 8 targets tried in turn from one configuration, 15-30 s each)."""
        c = seq.configurations[i]
        prev_key = key[0]
        self.fails_from.setdefault(prev_key, set()).add((c.left, c.right))
        if (key in self.blame_from or len(self.fails_from[prev_key]) >= 2) and i >= 1:
            b = i - 1
        else:
            b = i
        cb = seq.configurations[b]
        return BlamedRegrasp(i, b, (cb.left, cb.right), cb.forces, failure)
