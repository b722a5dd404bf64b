"""Layer 4 (Sec. III-E, Alg. 1 Connect) and PlanRegrasp around it (Alg. 1 PlanRegrasp).

Connect(q_s, G, q_t) walks the grasp sequence G = (S, U, B, U, ..., T) depth-first: from the
bimanual state at node B it draws samples of the intersection (B, U)
(:meth:`~forceplan.planner.regrasp.intersection.SampleIntersection.sample_intersection`),
moves there by a closed chain, releases the free gripper, carries the object with the
holder and regrasps at the next bimanual node (:meth:`RegraspPlanner._unimanual`), then
recurses; into q_t the last closed chain is planned backwards from q_t
(:meth:`RegraspPlanner._target_candidates`). PlanRegrasp
(:meth:`RegraspPlanner.plan_regrasp`) searches the grasp graph
(:mod:`forceplan.planner.regrasp.graph`) for G, runs Connect and removes the failing edge
until a sequence connects or its attempts run out.

:class:`RegraspPlanner` is the whole of layers 2-4 for one task: Connect and PlanRegrasp
here, on top of SampleIntersection and the motion primitives of
:mod:`forceplan.planner.regrasp.motion`, all sharing one
:class:`~forceplan.planner.regrasp.motion.context.PlannerContext`.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator

import numpy as np
import pinocchio as pin

from forceplan.planner.model.ik import IKOptions
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import SIDE_POSTURE, dls_batch, other
from forceplan.planner.regrasp.graph import GraspGraph
from forceplan.planner.regrasp.intersection import SampleIntersection
from forceplan.planner.regrasp.motion.closed_chain import ClosedChainMotion
from forceplan.planner.regrasp.motion.free_arm import FreeArmMotion
from forceplan.planner.regrasp.motion.release_checks import ReleaseChecks
from forceplan.planner.regrasp.motion.self_motion import SelfMotion
from forceplan.planner.regrasp.motion.transfer import TransferMotion
from forceplan.planner.regrasp.types import (
    ConnectFailed,
    IntersectionEmpty,
    Node,
    RegraspResult,
    RegraspTimeout,
    Segment,
    State,
)

log = logging.getLogger(__name__)


class _Memo:
    """A lazy iterator that can be iterated again and again (items computed once)."""

    def __init__(self, it: Iterator) -> None:
        self._it = it
        self._items: list = []
        self._done = False

    def __iter__(self) -> Iterator:
        k = 0
        while True:
            if k < len(self._items):
                yield self._items[k]
                k += 1
                continue
            if self._done:
                return
            try:
                self._items.append(next(self._it))
            except StopIteration:
                self._done = True
                return


def _chain(*its) -> Iterator:
    for it in its:
        yield from it


def _start_side(e: ConnectFailed, graph: GraspGraph, start_grasps: tuple[int, int]) -> bool:
    """Whether ``e`` is an empty intersection of q_s's own grasp pair: the start node S, or a
    bimanual node with the same grasps at another pose, with one of its grippers alone.

    SampleIntersection's poses are drawn independently of the target, so such an edge is
    as empty for any other target of a regrasp from q_s that needs that release.
    """
    if not isinstance(e, IntersectionEmpty) or e.edge[1][0] != "U":
        return False
    gn = graph.grasps[e.edge[0]]
    return (gn.left, gn.right) == tuple(int(g) for g in start_grasps)


class RegraspPlanner(
    SampleIntersection,
    ClosedChainMotion,
    TransferMotion,
    FreeArmMotion,
    SelfMotion,
    ReleaseChecks,
):
    """PlanRegrasp for one task (board, grasp set) with one time budget.

    Connect and PlanRegrasp (this module) composed with SampleIntersection
    (:class:`~forceplan.planner.regrasp.intersection.SampleIntersection`) and the motion
    primitives: closed chain, transfer, free arm, self-motion and the layered search's
    release checks (:mod:`forceplan.planner.regrasp.motion`).

    Args: as :class:`~forceplan.planner.regrasp.motion.context.PlannerContext`.
    """

    def _bimanual(self, path: list[Node], graph: GraspGraph, j: int) -> dict[str, int]:
        gn = graph.grasps[path[j]]
        return {"left": int(gn.left), "right": int(gn.right)}  # type: ignore[arg-type]

    def connect(
        self, path: list[Node], graph: GraspGraph, j: int, state: State, target: State
    ) -> list[Segment]:
        """Depth-first Connect from bimanual node path[j] at ``state`` to the target.

        Raises:
            ConnectFailed: with the deepest failing edge.
        """
        g = self._bimanual(path, graph, j)
        u = path[j + 1]
        h = str(u[1])
        f = other(h)
        nxt = path[j + 2]
        gn = self._bimanual(path, graph, j + 2)
        is_target = nxt == ("T",)
        held = h if j == 0 else None  # a failure of the first release: q_s's holder h
        failure: ConnectFailed | None = None
        any1 = False
        shared = _Memo(self._target_candidates(gn, h, target)) if is_target else None
        barren = 0  # release poses in a row from which no next-grasp state was found
        empty: dict[tuple[Node, Node], int] = {}  # empty intersections met further on
        # the closed chain to a release pose is tracked from the current joints, so only
        # seeded IK solutions are of use there (no random restarts)
        cb = self.options.cbirrt_checks > 0
        # after the direct release: release states projected from this one onto the
        # holder's holding manifold, where the free arm also reaches its next grasp
        # id(release pose) -> (free arm's joints at its next grasp or None, joint path, the
        # pose itself: kept alive so that its id is not reused by a later pose)
        projected_at: dict[int, tuple[np.ndarray | None, list[np.ndarray], pin.SE3]] = {}

        def projected() -> Iterator[State]:
            seed = target[0][f] if is_target else None
            n = self.options.release_projections
            for s, qn, jp in self.projected_releases(state, g, h, gn[f], seed, n):
                projected_at[id(s[1])] = (qn, jp, s[1])
                yield s

        for X1q, X1 in self.sample_intersection(
            g, h, first=_chain([state], projected()), restarts=cb, around=state
        ):
            if barren >= self.options.max_barren_releases:
                break
            any1 = True
            jp = projected_at[id(X1)][1] if id(X1) in projected_at else None
            cc = self._closed_chain_to_release(state, (X1q, X1), g, jp)
            if cc is None or not self.stable(cc[-1][0], X1, {h: g[h]}):
                log.debug("connect %s: no closed chain to a release pose", path[j])
                continue
            q1 = cc[-1][0]
            # intersections of (u, next bimanual): candidate states at the next grasp
            qn = projected_at.get(id(X1), (None, None, None))[0]
            cand2 = self._next_grasp_candidates(h, gn, (q1, X1), target, shared, qn)
            barren += 1
            for (q2, X2), tail in cand2:
                barren = 0
                self._check_time()
                segs = self._unimanual(h, g, gn, q1, X1, q2, X2)
                if segs is None:
                    continue
                out = [Segment("both", dict(g), {}, cc), segs]
                if is_target:
                    return [*out, Segment("both", dict(gn), {}, tail)]
                try:
                    return [*out, *self.connect(path, graph, j + 2, (q2, X2), target)]
                except RegraspTimeout:
                    raise
                except IntersectionEmpty as e:
                    # an empty intersection further on: empty from this state, as from the
                    # one before it, it is handed up (PlanRegrasp removes its edge)
                    empty[e.edge] = empty.get(e.edge, 0) + 1
                    if empty[e.edge] >= 2:
                        raise
                    failure = e
                except ConnectFailed as e:
                    failure = e
            if failure is None:
                failure = ConnectFailed((u, nxt), f"no motion in {u} from {path[j]} to {nxt}", held)
        if not any1:
            raise IntersectionEmpty(
                (path[j], u), f"no stable intersection of {path[j]} and {u}", held
            )
        raise failure or ConnectFailed(
            (path[j], u), f"no closed-chain motion of {path[j]} to a release pose", held
        )

    def _closed_chain_to_release(
        self,
        state: State,
        release: State,
        g: dict[str, int],
        jp: list[np.ndarray] | None,
    ) -> list[State] | None:
        """The closed chain with grasps g from ``state`` to the release state: along the
        projection's iterates ``jp`` (joint path [left (7), right (7)]) for a projected
        release, else (or when that fails) :meth:`closed_chain`."""
        q, X = state
        X1q, X1 = release
        cc = None
        if jp is not None:  # a projected release: along the projection's iterates
            cc = self._dense_closed_chain(q, X, jp, X1q, X1, g, "projection")
        if cc is None:
            cc = self.closed_chain(q, X, X1, g, X1q)
        return cc

    def _next_grasp_candidates(
        self,
        h: str,
        gn: dict[str, int],
        release: State,
        target: State,
        shared: _Memo | None,
        qn: np.ndarray | None,
    ) -> Iterator[tuple[State, list[State]]]:
        """Candidate states at the next bimanual grasp gn after the free arm let go at
        ``release`` (h holding), each with the states that follow it (into the target, or
        itself): where the free arm let go first (its IK seeded by ``qn``, its joints at gn
        from the release's projection, when given), then at x and sampled poses.

        Args:
            shared: The target's own candidates (:meth:`_target_candidates`, shared by the
                releases of one Connect call) when gn is the target's grasps; else None.
        """
        f = other(h)
        q1, X1 = release

        def seed(default: np.ndarray) -> np.ndarray:
            return default if qn is None else qn

        if shared is not None:
            tq, tX = target
            # regrasp where the free arm let go (X1), else at x, else sampled poses
            via = [] if X1 is tX else self._regrasp_here(f, h, q1, X1, gn[f], seed(tq[f]))
            return _chain(self._target_candidates(gn, h, target, via, sample=False), shared)
        first = self._regrasp_here(f, h, q1, X1, gn[f], seed(q1[f]))
        # sampled around the release state: the holder carries the board there
        return ((s, [s]) for s in self.sample_intersection(gn, h, first=first, around=(q1, X1)))

    def _regrasp_here(
        self, f: str, h: str, q1: dict[str, np.ndarray], X1: pin.SE3, grasp: int, seed: np.ndarray
    ) -> list[State]:
        """The state with the holder still at q1 and the free arm f at ``grasp`` on the object at X1
        (IK seeded by ``seed``, else random restarts); empty when f does not reach it."""
        tg = (X1 * self.grasp_se3(grasp)).homogeneous[None]
        q, ok = dls_batch(self.kin[f], seed, tg, iterations=60)
        if ok[0]:
            return [({h: q1[h], f: q[0]}, X1)]
        sol = self.kin[f].solve(tg, self.rng, IKOptions(restarts=6, max_solutions=1))[0]
        return [({h: q1[h], f: sol[0]}, X1)] if sol else []

    def _target_candidates(
        self, gn: dict[str, int], h: str, target: State, via: list[State] = (), sample: bool = True
    ) -> Iterator[tuple[State, list[State]]]:
        """Intersection samples of (u, T), each reached from q_t backwards by a closed chain.

        Tried first: the target itself (regrasp at x), then the ``via`` states; then (unless
        ``sample`` is False) the target projected onto the holder's holding manifold
        (:meth:`projected_releases` run from q_t, ``regrasp_projections`` of them: the closed
        chain follows the projection's iterates back to q_t) and sampled poses."""
        tq, tX = target
        # id(regrasp pose) -> (joint path, the pose: kept alive so that its id stays unique)
        projected_at: dict[int, tuple[list[np.ndarray], pin.SE3]] = {}

        def projected() -> Iterator[State]:
            n = self.options.regrasp_projections
            for s, _, jp in self.projected_releases(target, gn, h, None, None, n):
                projected_at[id(s[1])] = (jp, s[1])
                yield s

        if sample:
            # tracked backwards from the target's joints: seeded IK only, as above
            gen = self.sample_intersection(
                gn,
                h,
                first=_chain([target, *via], projected()),
                restarts=self.options.cbirrt_checks > 0,
                around=target,
            )
        else:
            gen = (
                s for s in via if self.valid(s[0], s[1], gn) and self.stable(s[0], s[1], {h: gn[h]})
            )
        for s in gen:
            if s[1] is tX:
                yield s, [target]
                continue
            back = None
            if id(s[1]) in projected_at:
                back = self._dense_closed_chain(
                    tq, tX, projected_at[id(s[1])][0], s[0], s[1], gn, "regrasp projection"
                )
            if back is None:
                back = self.closed_chain(tq, tX, s[1], gn, s[0])
            if back is not None and self.stable(back[-1][0], s[1], {h: gn[h]}):
                yield back[-1], back[::-1]

    def _unimanual(
        self,
        h: str,
        g: dict[str, int],
        gn: dict[str, int],
        q1: dict[str, np.ndarray],
        X1: pin.SE3,
        q2: dict[str, np.ndarray],
        X2: pin.SE3,
    ) -> Segment | None:
        """Release the free arm at X1, carry the object to X2 with h, regrasp at gn."""
        f = other(h)
        hold = {h: g[h]}
        # 1. the free arm retreats from its grasp
        states = self._retreat(h, g, q1, X1)
        if states is None:
            log.debug("unimanual %s: no clear straight retreat of the %s gripper", gn, f)
            return None
        cur = dict(states[-1][0])
        # 2. the holding arm carries the object
        if np.max(np.abs(q2[h] - cur[h])) > 1e-9:
            tr = self.transfer(h, cur, g[h], q2[h])
            if tr is None:
                # the free arm waits a few cm from the board, in the way of a board that
                # turns: it first moves out to its side posture, then the holder carries
                park = self.free_arm(f, cur, X1, hold, None, np.array(SIDE_POSTURE[f]), None)
                if park is not None:
                    tr = self.transfer(h, dict(park[-1][0]), g[h], q2[h])
                    if tr is not None:
                        states.extend(park[1:])
            if tr is None:
                log.debug("unimanual %s: no transfer by the %s arm", gn, h)
                return None
            states.extend(tr[1:])
            cur = dict(tr[-1][0])
        Xc = states[-1][1]
        if not np.allclose(Xc.homogeneous, X2.homogeneous, atol=1e-3):
            return None
        # 3. the free arm moves to its pre-grasp at X2 and approaches
        fm = self.free_arm(f, cur, X2, hold, None, q2[f], gn[f])
        if fm is None:
            log.debug("unimanual %s: no free motion of the %s arm to its new grasp", gn, f)
            return None
        states.extend(fm[1:])
        return Segment(h, dict(hold), {f: [g[f], gn[f]]}, states)

    # ------------------------------------------------------------ layer 2
    def plan_regrasp(
        self,
        start: State,
        start_grasps: tuple[int, int],
        target: State,
        target_grasps: tuple[int, int],
    ) -> RegraspResult:
        """PlanRegrasp(q_s, q_t): grasp graph, shortest sequence, Connect; drop failing edges.

        Raises:
            ConnectFailed: every grasp sequence tried failed (the last failure).
            PlanningTimeout: the time budget ran out.
        """
        self._start_regrasp_budget()
        if tuple(start_grasps) == tuple(target_grasps) and np.allclose(
            start[1].homogeneous, target[1].homogeneous
        ):
            g = dict(zip(ARMS, map(int, start_grasps), strict=True))
            sm = self.self_motion(start, target, g)
            if sm is not None:
                return RegraspResult((Segment("both", g, {}, sm),), (("S",), ("T",)), False, 0)
        n = len(self.grasps)
        k = self.options.extra_grasps
        extra = {
            arm: [int(x) for x in self.rng.choice(n, size=min(k, n), replace=False)] for arm in ARMS
        }
        graph = GraspGraph(
            start_grasps, target_grasps, extra["left"], extra["right"], self.grasps.compatible
        )
        rank = self._release_order_rank(start, start_grasps, target, target_grasps)
        last: ConnectFailed | None = None
        start_side = True  # every failure so far an empty intersection of q_s's grasp pair
        shortest = None
        extra = self.options.max_extra_releases
        for attempt in range(1, self.options.max_graph_attempts + 1):
            path = graph.shortest_path(rank)
            if path is None:
                break
            shortest = shortest or len(path)
            if extra is not None and len(path) > shortest + 2 * extra:
                log.debug("grasp sequence %s: more releases than allowed, giving up", path)
                break
            log.debug("grasp sequence (attempt %d): %s", attempt, path)
            try:
                segs = self.connect(path, graph, 0, start, target)
            except RegraspTimeout:
                raise
            except ConnectFailed as e:
                log.debug("connect failed at %s: %s", e.edge, e.reason)
                start_side = start_side and _start_side(e, graph, start_grasps)
                graph.remove_edge(*e.edge)
                last = e
                continue
            X = start[1]
            inter = any(
                not np.allclose(s[1].homogeneous, X.homogeneous, atol=1e-6)
                for seg in segs
                for s in seg.states
            )
            return RegraspResult(tuple(segs), tuple(path), inter, attempt)
        if last is None:
            last = ConnectFailed((("S",), ("T",)), "the grasp graph has no path from q_s to q_t")
        else:
            last.start_side = start_side
        raise last

    def approach_from_start(
        self, q0: dict[str, np.ndarray], X: pin.SE3, target: State, grasps: tuple[int, int]
    ) -> list[Segment]:
        """q_0 -> q_1: each arm in turn moves freely into its grasp; the object waits at x.

        The board is held at x by someone else (handed over at the first grasp):
        segments with ``holding: none``; the left arm goes first.
        """
        self._start_regrasp_budget()
        q = {a: np.asarray(q0[a], dtype=float) for a in ARMS}
        segs = []
        done: frozenset[str] = frozenset()
        for arm, gi in zip(ARMS, grasps, strict=True):
            fm = self.free_arm(arm, q, X, {}, None, target[0][arm], gi, done)
            done = done | {arm}
            if fm is None:
                raise ConnectFailed(
                    (("q0",), ("S",)),
                    f"the {arm} arm found no free motion from q_0 to its first grasp",
                )
            segs.append(
                Segment("none", {}, {a: [g] for a, g in zip(ARMS, grasps, strict=True)}, fm)
            )
            q = dict(fm[-1][0])
        return segs

    def _release_order_rank(
        self,
        start: State,
        start_grasps: tuple[int, int],
        target: State,
        target_grasps: tuple[int, int],
    ) -> Callable[[Node], float]:
        """The grasp graph's preference among equally short sequences.

        Prefer the order of releases in which the holding grippers hold the object alone
        where it is (a direct regrasp, no intermediate pose): rank the unimanual nodes next
        to S by the releases that order makes at x without a holder able to hold alone.
        """
        sq, X0 = start
        tq, Xt = target

        def alone(q: dict[str, np.ndarray], X: pin.SE3, arm: str, g: int) -> bool:
            return self.stable(q, X, {arm: g})

        sl, sr = map(int, start_grasps)
        tl, tr = map(int, target_grasps)
        pen = {
            # right holds first (start's right), then the new left (target's left)
            ("U", "right", sr): (not alone(sq, X0, "right", sr)) + (not alone(tq, Xt, "left", tl)),
            ("U", "left", sl): (not alone(sq, X0, "left", sl)) + (not alone(tq, Xt, "right", tr)),
        }
        if sl == tl:  # only the right gripper moves: the left holds throughout
            pen[("U", "left", sl)] = float(not alone(sq, X0, "left", sl))
        if sr == tr:
            pen[("U", "right", sr)] = float(not alone(sq, X0, "right", sr))

        def rank(b: Node) -> float:
            return float(pen.get(b, 0.0))

        return rank
