"""Layer 3 (Sec. III-D, Alg. 1 SampleIntersection): stable samples of a grasp intersection.

SampleIntersection(g, g') with g bimanual and g' one of its unimanual grasps samples
configurations where both grippers hold g and the holder's grip g' alone holds the board
against gravity: a release (or regrasp) pose. The samples come from, in turn, the state
itself (a direct release), release states projected from it onto the holder's holding
manifold (:meth:`SampleIntersection.projected_releases`,
:mod:`forceplan.planner.regrasp.motion.holding_projection`) and sampled object poses
(:meth:`SampleIntersection._candidate_poses`) with both arms' IK solved for them
(:meth:`SampleIntersection.sample_intersection`).

Where a grip alone holds the board: the closed form :meth:`SampleIntersection.holding_directions`
(gravity directions in the gripper frame), :meth:`SampleIntersection.release_angle` and
:meth:`SampleIntersection._nearest_holding_pose`.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Iterator

import numpy as np
import pinocchio as pin

from forceplan.planner.model.board import GRAVITY
from forceplan.planner.model.ik import IKOptions
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import dls_batch, other
from forceplan.planner.regrasp.motion.context import (
    WORK_IK_PROBLEM,
    WORK_PROJECTION_ITERATION,
    PlannerContext,
)
from forceplan.planner.regrasp.motion.holding_projection import (
    HoldingProjection,
    project_to_holding,
)
from forceplan.planner.regrasp.types import State

log = logging.getLogger(__name__)

#: Directions first checked by :meth:`SampleIntersection.holding_directions` (spacing
#: about 0.056 rad).
SPHERE_POINTS = 4000
#: Finer spheres tried in turn where the first gives a grip fewer than
#: :data:`MIN_COARSE_DIRECTIONS` directions: a heavy board held by one grip must hang
#: within millimetres of balance (1.0 kg, a 0.05 N·m moment bound: 5 mm of lever arm), a
#: cap a few sphere spacings wide. Measured on the 348 grasps of the box board (whole
#: box): at 1.0 kg the 4,000-point sphere gives a median of 3 directions per grasp and
#: none for 4 grasps, a 40,000-point one a median of 34 and at least 11.
SPHERE_LEVELS = (SPHERE_POINTS, 16000, 64000, 256000)
#: Directions on the first sphere below which a grip's are refined: few enough that the
#: cap is barely resolved (the 1.0 kg board's median grip has 3; the 0.4 kg board's at
#: least 7, median 22, and is left as it is).
MIN_COARSE_DIRECTIONS = 8
#: Directions per grip that :meth:`SampleIntersection.holding_directions` refines to.
MIN_HOLDING_DIRECTIONS = 32
#: The share of the wrench box (both bounds scaled about zero) that the weight's wrench
#: must stay within on the finer spheres: the least rotation on a fine sphere lies at the
#: cap's edge, and a release there leaves the grip no margin once the board moves (replayed
#: in MuJoCo, such a release slipped in the grip). The first sphere keeps the whole box.
REFINED_BOX_SHARE = 0.8


@functools.lru_cache(maxsize=len(SPHERE_LEVELS))
def _fibonacci_sphere(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (deterministic, read-only). Shape (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    rho = np.sqrt(1.0 - z * z)
    out = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    out.flags.writeable = False
    return out


class SampleIntersection(PlannerContext):
    """SampleIntersection and where one grip alone holds the board."""

    def holding_directions(self, holder_grasp: int) -> np.ndarray:
        """Gravity directions, in the holder's gripper frame, under which its grip alone
        balances the board's weight within the wrench box (joint efforts not included).

        The weight m·g·u (u a unit vector, gripper frame) acts at the centre of mass r
        (gripper frame); the gripper must exert f = -(m·g·u, r × m·g·u). Checked on a
        Fibonacci sphere of :data:`SPHERE_POINTS` directions, then on the finer spheres of
        :data:`SPHERE_LEVELS` in turn when the first has fewer than
        :data:`MIN_COARSE_DIRECTIONS`, until :data:`MIN_HOLDING_DIRECTIONS` hold (the heavy
        board's narrow cap); once per grasp.

        Returns:
            The good directions u. Shape (k, 3), k may be 0.
        """
        return self._holding(holder_grasp)[0]

    def holding_share(self, holder_grasp: int) -> float:
        """The share of all gravity directions (of the unit sphere's area) under which the
        grip alone holds the board: :meth:`holding_directions` over the points of the
        sphere they were found on."""
        good, n = self._holding(holder_grasp)
        return len(good) / n

    def _holding(self, holder_grasp: int) -> tuple[np.ndarray, int]:
        """(:meth:`holding_directions`, the number of points of the sphere checked)."""
        if holder_grasp in self._good_dirs:
            return self._good_dirs[holder_grasp]
        Gh = self.grasp_se3(holder_grasp)
        r = Gh.rotation.T @ (np.asarray(self.board.com, dtype=float) - Gh.translation)
        lo, hi = self.stability._lo, self.stability._hi
        found = None
        for n in SPHERE_LEVELS:
            # the first sphere against the whole box; the finer ones against the box
            # scaled by REFINED_BOX_SHARE (a fine sphere finds directions at the cap's very
            # edge, where the grip has no wrench to spare for the board's motion)
            k = 1.0 if n == SPHERE_POINTS else REFINED_BOX_SHARE
            U = _fibonacci_sphere(n)
            F = self.board.mass * GRAVITY * U
            f = -np.concatenate([F, np.cross(r[None], F)], axis=1)
            ok = np.all((f >= k * lo - 1e-9) & (f <= k * hi + 1e-9), axis=1)
            count = int(ok.sum())
            if found is None or count > 0:  # a finer sphere's empty set keeps the first's
                found = (U[ok], n)
            if count >= (MIN_COARSE_DIRECTIONS if n == SPHERE_POINTS else MIN_HOLDING_DIRECTIONS):
                break
        self._good_dirs[holder_grasp] = found
        return found

    def release_angle(self, holder_grasp: int, Gw: pin.SE3) -> float:
        """Least rotation [rad] of the board that lets the grip at gripper pose Gw hold it
        alone (0: it already does, as far as the wrench box goes; pi: never)."""
        good = self.holding_directions(holder_grasp)
        if len(good) == 0:
            return float(np.pi)
        d0 = Gw.rotation.T @ np.array([0.0, 0.0, -1.0])
        return float(np.arccos(np.clip(np.max(good @ d0), -1.0, 1.0)))

    def _nearest_holding_pose(
        self,
        holder_grasp: int,
        X: pin.SE3,
        pivot: np.ndarray | None = None,
        rng: np.random.Generator | None = None,
    ) -> pin.SE3 | None:
        """An object pose reached from X by a small rotation that brings gravity into the
        holder's :meth:`holding_directions` (drawn favouring the least rotation), about
        ``pivot`` (default: the grip point), then a random yaw about the vertical and a
        lift that keeps the board above the table. None when no direction holds."""
        rng = self.rng if rng is None else rng
        good = self.holding_directions(holder_grasp)
        if len(good) == 0:
            return None
        Gw = X * self.grasp_se3(holder_grasp)
        c = Gw.translation if pivot is None else np.asarray(pivot, dtype=float)
        d0 = Gw.rotation.T @ np.array([0.0, 0.0, -1.0])
        ang = np.arccos(np.clip(good @ d0, -1.0, 1.0))
        w = np.exp(-(ang - ang.min()) / 0.15)
        u = good[rng.choice(len(good), p=w / w.sum())]
        ax = np.cross(u, d0)
        sa = float(np.linalg.norm(ax))
        a = float(np.arctan2(sa, float(u @ d0)))
        Q = pin.exp3(ax / sa * a) if sa > 1e-9 else np.eye(3)  # Q u = d0
        yaw = rng.normal(0.0, 0.3)
        # world rotation W: the gripper's new orientation is W·Gw.R = Rz(yaw)·Gw.R·Q
        W = pin.exp3(np.array([0.0, 0.0, yaw])) @ Gw.rotation @ Q @ Gw.rotation.T
        p = c + W @ (X.translation - c) + rng.normal(0.0, 0.02, 3)
        X = pin.SE3(W @ X.rotation, p)
        low = float(np.min((X.rotation @ self._board_corners.T)[2] + X.translation[2]))
        floor = self.options.workspace_lo[2] + 0.03
        if low < floor:
            X = pin.SE3(X.rotation, X.translation + np.array([0.0, 0.0, floor - low]))
        return X

    def projected_releases(
        self,
        state: State,
        g: dict[str, int],
        holder: str,
        next_grasp: int | None = None,
        next_seed: np.ndarray | None = None,
        n: int = 6,
    ) -> Iterator[tuple[State, np.ndarray | None, list[np.ndarray]]]:
        """Release states near ``state`` in joint space where the holder's grip alone holds
        the board (:func:`~forceplan.planner.regrasp.motion.holding_projection.project_to_holding`).

        Each is the bimanual state (q, X) projected onto the set where gravity points
        along one of the holder's :meth:`holding_directions` (the first: the one needing
        the least rotation; then drawn favouring small rotations) and the lowest board
        corner stays above the floor; later ones start with a random self-motion (a drift in
        the constraints' null space, 0.03 rad per step for 10 steps), so that each starts
        from the current joints and its iterates stay a closed chain. With ``next_grasp``,
        the free arm's next grasp must be reached at the same pose too (a second copy of the
        free arm, started at ``next_seed``, else at its IK at X): the free gripper then
        regrasps where it let go.

        Yields:
            ((joints, object pose), the free arm's joints at ``next_grasp`` or None, a joint
            path [left (7), right (7)] from ``state``'s joints to it near the grasp closure:
            the projection's iterates). The caller checks each (collisions, stability,
            corridors).
        """
        q, X = state
        f = other(holder)
        good = self.holding_directions(g[holder])
        if len(good) == 0:
            return
        Gh = self.grasp_se3(g[holder])
        Ghi = Gh.inverse()
        Th = (X * Gh).homogeneous
        d0 = Th[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        ang = np.arccos(np.clip(good @ d0, -1.0, 1.0))
        w = np.exp(-(ang - ang.min()) / 0.3)
        C_free = (Ghi * self.grasp_se3(g[f])).homogeneous
        C_next = None if next_grasp is None else (Ghi * self.grasp_se3(next_grasp)).homogeneous
        if next_grasp is not None and next_seed is None:
            next_seed = self._free_arm_seed(f, q[f], X, next_grasp)
        corners = (Ghi.rotation @ self._board_corners.T).T + Ghi.translation
        floor = self.options.workspace_lo[2] + 0.03
        # the board standing on the grip (centre of mass above it, the weight pushing into
        # the palm) needs no lift; hanging below it, the board must be raised by its size
        r = Ghi.act(np.asarray(self.board.com, dtype=float))
        above = good @ r < 0
        firsts = [int(np.flatnonzero(k)[np.argmin(ang[k])]) for k in (above, ~above) if k.any()]
        back = np.eye(4)
        back[2, 3] = -self.options.approach_depth
        qh, qf = (np.asarray(q[a], dtype=float) for a in (holder, f))
        # the free arm at its grasp and at the end of its straight retreat; then, where
        # asked, at its next grasp and that grasp's retreat
        fol = [(qf, C_free), (qf, C_free @ back)]
        fol_n = None
        if C_next is not None:
            qn0 = np.asarray(next_seed, dtype=float)
            fol_n = [*fol, (qn0, C_next), (qn0, C_next @ back)]
        start = np.concatenate([qh, qf])
        for i in range(n):
            self._check_time()
            if i < len(firsts):
                u = good[firsts[i]]
            else:
                u = good[self.rng.choice(len(good), p=w / w.sum())]
            rest = (u, corners, floor, self.clearance)
            # later ones start with a random self-motion (null space), 0.03 rad per step
            d = None
            if i >= len(firsts):
                d = self.rng.normal(0.0, 1.0, 35)
                d *= 0.03 / np.max(np.abs(d))
            p, path = self._project_release(holder, qh, fol, fol_n, rest, d)
            if p is None:
                continue
            X1 = pin.SE3(p.holder_pose) * Ghi
            qn = p.q_followers[2] if len(p.q_followers) > 2 else None
            # the closed chain there: from the current joints along the iterates
            jp = [start, *path]
            if holder == "right":
                jp = [np.concatenate([x[7:], x[:7]]) for x in jp]
            yield ({holder: p.q_holder, f: p.q_followers[0]}, X1), qn, jp

    def _free_arm_seed(self, f: str, qf: np.ndarray, X: pin.SE3, grasp: int) -> np.ndarray:
        """The free arm f's joints (7,) [rad] at ``grasp`` on the object at X: DLS seeded by
        its joints qf, else random restarts, else qf itself."""
        tg = (X * self.grasp_se3(grasp)).homogeneous[None]
        qn, ok = dls_batch(self.kin[f], qf, tg, iterations=60)
        if ok[0]:
            return qn[0]
        sol = self.kin[f].solve(tg, self.rng, IKOptions(restarts=4, max_solutions=1))[0]
        return sol[0] if sol else np.asarray(qf, dtype=float)

    def _project_release(
        self,
        holder: str,
        qh: np.ndarray,
        fol: list[tuple[np.ndarray, np.ndarray]],
        fol_n: list[tuple[np.ndarray, np.ndarray]] | None,
        rest: tuple,
        d: np.ndarray | None,
    ) -> tuple[HoldingProjection | None, list[np.ndarray]]:
        """One projection of :meth:`projected_releases`: with the free arm's next grasp
        (``fol_n``) when given, else (or when that fails) with its grasp and retreat only
        (``fol``); ``rest``: (direction, corners, floor, clearance); ``d``: the drift (35,)
        or None. Its iterations are counted in :attr:`checks`.

        Returns:
            (the projection or None, its iterates [holder (7), free (7), ...]).
        """
        f = other(holder)
        p = None
        path: list[np.ndarray] = []
        if fol_n is not None:  # its next grasp reached at the same pose too
            p = project_to_holding(
                self.kin[holder], self.kin[f], qh, fol_n, *rest, path=path, drift=d
            )
        if p is None:
            self.checks += WORK_PROJECTION_ITERATION * len(path)
            path = []
            p = project_to_holding(
                self.kin[holder],
                self.kin[f],
                qh,
                fol,
                *rest,
                path=path,
                drift=None if d is None else d[:21],
            )
        self.checks += WORK_PROJECTION_ITERATION * len(path)
        return p, path

    def _candidate_poses(
        self, n: int, holder_grasp: int, centre: pin.SE3, others: tuple[int, ...] = ()
    ) -> list[pin.SE3]:
        """Object poses where the holder's grip alone is likely to hold the board.

        Three kinds, built around the holder's gripper pose at ``centre``:

        * about half *balanced*: the gripper rotated (by the least rotation, then a
          yaw about the vertical mostly near zero) so that the centre of mass lies
          on the vertical through the grip point, below or above it; the weight then
          puts no moment on the grip (the single-grip check needs only force
          bounds). The gripper is raised 10-35 cm so a hanging board clears the table;
        * a quarter *tilted*: the current orientation tilted by ~0.3 rad;
        * a quarter *uniform*: random orientations near the current position.

        Half of the n poses come first from :meth:`_nearest_holding_pose` (the least
        rotation about the grip point that lets the holder hold alone); the kinds
        above make up the rest.

        Returns:
            Up to n poses in ``base`` whose object position is inside the workspace box.
        """
        o = self.options
        Gh = self.grasp_se3(holder_grasp)
        Gw = centre * Gh
        lo_ws, hi_ws = np.array(o.workspace_lo) - 1e-9, np.array(o.workspace_hi) + 1e-9

        def inside(X: pin.SE3) -> bool:
            return bool(np.all(X.translation >= lo_ws) and np.all(X.translation <= hi_ws))

        out: list[pin.SE3] = []
        if self.stability.box_ok(centre, Gh):
            # turned about the vertical through the grip point and shifted: gravity stays
            # where it is in the holder's frame, on the way too
            for _ in range(n // 4):
                Rz = pin.exp3(np.array([0.0, 0.0, self.rng.uniform(-np.pi / 2, np.pi / 2)]))
                p = Gw.translation + Rz @ (centre.translation - Gw.translation)
                X = pin.SE3(Rz @ centre.rotation, p + self.rng.normal(0.0, 0.06, 3))
                if inside(X):
                    out.append(X)
            n -= n // 4
        r = Gh.rotation.T @ (
            np.asarray(self.board.com, dtype=float) - Gh.translation
        )  # gripper frame
        rn = float(np.linalg.norm(r))
        X0 = centre
        pts = [(X0 * self.grasp_se3(gi)).translation for gi in (others or ())]
        for _ in range(n // 2):
            pivot = None
            if pts:  # about a point between the holder's and the other gripper's grip
                w = self.rng.uniform(0.0, 1.0)
                pivot = (1 - w) * Gw.translation + w * pts[0]
            X = self._nearest_holding_pose(holder_grasp, X0, pivot)
            if X is not None and inside(X):
                out.append(X)
        for i in range(n - n // 2):
            X = self._drawn_pose(i % 4, Gh, Gw, r, rn)
            if inside(X):
                out.append(X)
        return out

    def _drawn_pose(self, kind: int, Gh: pin.SE3, Gw: pin.SE3, r: np.ndarray, rn: float) -> pin.SE3:
        """One pose of :meth:`_candidate_poses`' last kinds about the holder's gripper pose
        Gw (grasp Gh): ``kind`` 0 / 1 balanced with the centre of mass below / above the
        grip (r (3,): the centre of mass in the gripper frame [m], rn its norm), 2 tilted,
        3 uniform."""
        p = Gw.translation + self.rng.normal(0.0, 0.04, 3)
        if kind in (0, 1) and rn > 1e-6:
            s = 1.0 if kind == 0 else -1.0  # COM below / above the grip
            d = Gw.rotation @ (r / rn)
            tgt = np.array([0.0, 0.0, -s])
            ax = np.cross(d, tgt)
            sa = float(np.linalg.norm(ax))
            ang = float(np.arctan2(sa, float(d @ tgt)))
            if sa > 1e-9:
                D = pin.exp3(ax / sa * ang)
            elif d @ tgt > 0:
                D = np.eye(3)
            else:
                D = pin.exp3(np.array([np.pi, 0.0, 0.0]))
            yaw = (
                self.rng.normal(0.0, 0.4)
                if self.rng.random() < 0.7
                else self.rng.uniform(-np.pi, np.pi)
            )
            R = pin.exp3(np.array([0.0, 0.0, yaw])) @ D @ Gw.rotation
            p[2] += self.rng.uniform(0.1, 0.35) if s > 0 else self.rng.uniform(-0.05, 0.15)
        elif kind == 2:
            R = pin.exp3(self.rng.normal(0.0, 0.3, 3)) @ Gw.rotation
        else:
            qv = self.rng.normal(size=4)
            qv /= np.linalg.norm(qv)
            R = pin.Quaternion(qv[3], qv[0], qv[1], qv[2]).matrix()
        return pin.SE3(R, p) * Gh.inverse()

    def sample_intersection(
        self,
        g: dict[str, int],
        holder: str,
        first: list[State] | None = None,
        restarts: bool = True,
        around: State | None = None,
    ) -> Iterator[State]:
        """SampleIntersection(g bimanual, holder's unimanual grasp): up to m stable samples.

        Each sample: an object pose (:meth:`_candidate_poses`), kept when the holder's
        wrench box alone balances the weight (closed form), then IK of both grippers
        for the whole batch at once (DLS seeded by the arms' current joints, which
        keeps the closed chain to the sample short, then, with ``restarts``, random
        restarts for the rest), kept when collision-free, stable under both grips and
        under the holder's grip alone, and when the free gripper's straight corridor out of
        (or into) its grasp is clear there (:meth:`_retreat`; measured on a 0.3 kg board,
        two in five release poses failed it, the free gripper pointing down at the edge of
        its arm's workspace, with no IK solution 5 cm back on any branch). ``first`` (the
        current state: a direct release) is tried before sampling and kept when it
        qualifies. Poses are sampled around ``around`` (the holder's current state; default
        the first of ``first``); where the holder already holds the board alone there, a
        quarter of them are that pose turned about the vertical through the holder's grip and
        shifted, which leaves gravity where it is in the holder's frame, so the holder alone
        holds the board at every pose of the straight transfer to them (a heavy board held by
        one grip cannot be tilted on the way). Lazy: poses are sampled (in batches of 64)
        only when the depth-first search asks for another sample.
        An intersection whose ``pose_tries`` sampled poses gave no sample is recorded in
        :attr:`empty_intersections`; later calls (from other states, in later regrasps of
        the plan) try only ``first`` there (the direct and projected releases, which depend
        on the state) and sample no poses. Measured on heavy random drilling, task 4: one
        such intersection was sampled 16 times in one regrasp (2.5 s each, 0 samples of
        4,096 poses).
        """
        t0 = time.perf_counter()
        o = self.options
        out: list[State] = []
        for s in first or []:
            if (
                self.valid(s[0], s[1], g)
                and self.stable(s[0], s[1], {holder: g[holder]})
                and self._retreat(holder, g, s[0], s[1]) is not None
            ):
                out.append(s)
                self.time_intersections += time.perf_counter() - t0
                yield s
                t0 = time.perf_counter()
        tries = 0
        centre, seed_q = self._sampling_centre(first, around)
        Gh = self.grasp_se3(g[holder])
        ik = IKOptions(max_iterations=100, restarts=4, max_solutions=1)
        # box ok, holder IK, both IK, holder alone stable, valid, free gripper's corridor clear
        cnt = np.zeros(6, dtype=int)
        key = (int(g["left"]), int(g["right"]), holder)
        budget = o.pose_tries
        if key in self.empty_intersections:
            log.debug("intersection %s / %s: its sampled poses gave nothing before", g, holder)
            budget = 0
        while len(out) < o.intersection_samples and tries < budget:
            self._check_time()
            n = 64
            tries += n
            Xs = [
                X
                for X in self._candidate_poses(n, g[holder], centre, (g[other(holder)],))
                if self.stability.box_ok(X, Gh)
            ]
            cnt[0] += len(Xs)
            if not Xs:
                continue
            sols = self._intersection_ik(g, holder, Xs, seed_q, restarts, ik)
            cnt[1] += int(sols[holder][1].sum())
            for i, X in enumerate(Xs):
                if not (sols["left"][1][i] and sols["right"][1][i]):
                    continue
                cnt[2] += 1
                q = {arm: sols[arm][0][i].copy() for arm in ARMS}
                if not self.stable(q, X, {holder: g[holder]}):
                    continue
                cnt[3] += 1
                if not self.valid(q, X, g):
                    continue
                cnt[4] += 1
                # the free gripper leaves (or arrives at) its grasp here along its approach
                # axis: release poses at the edge of its arm's workspace are dropped now
                if self._retreat(holder, g, q, X) is not None:
                    cnt[5] += 1
                    out.append((q, X))
                    self.time_intersections += time.perf_counter() - t0
                    yield (q, X)
                    t0 = time.perf_counter()
                    if len(out) >= o.intersection_samples:
                        break
        self.time_intersections += time.perf_counter() - t0
        if budget and tries >= budget and cnt[5] == 0:
            self.empty_intersections.add(key)
        log.debug(
            "intersection %s / %s: %d samples from %d poses (box ok %d, holder IK %d, "
            "both IK %d, holder alone stable %d, collision-free and two-grip stable %d, "
            "free gripper's corridor clear %d)",
            g,
            holder,
            len(out),
            tries,
            *cnt,
        )

    def _sampling_centre(
        self, first: list[State] | None, around: State | None
    ) -> tuple[pin.SE3, dict[str, np.ndarray]]:
        """(object pose, joints) that :meth:`sample_intersection` samples around: ``around``,
        else the first of ``first``, else the middle of the workspace and of the joint ranges."""
        o = self.options
        if around is not None:
            centre, seed_q = around[1], around[0]
        elif first:
            centre, seed_q = first[0][1], first[0][0]
        else:
            centre = pin.SE3(np.eye(3), (np.array(o.workspace_lo) + o.workspace_hi) / 2)
            seed_q = {a: (self.lower[a] + self.upper[a]) / 2 for a in ARMS}
        return centre, seed_q

    def _intersection_ik(
        self,
        g: dict[str, int],
        holder: str,
        Xs: list[pin.SE3],
        seed_q: dict[str, np.ndarray],
        restarts: bool,
        ik: IKOptions,
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Both grippers' IK at grasps g for the object poses Xs, the holder's first: DLS
        seeded by ``seed_q``, then (with ``restarts``) random restarts where it failed (for
        the free arm only where the holder reached). Counted in :attr:`checks`.

        Returns:
            arm -> (joints (len(Xs), 7) [rad], solved (len(Xs),) bool).
        """
        sols: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for arm in (holder, other(holder)):
            tg = np.array([(X * self.grasp_se3(g[arm])).homogeneous for X in Xs])
            q, okm = dls_batch(self.kin[arm], seed_q[arm], tg)
            self.checks += WORK_IK_PROBLEM * len(Xs)
            miss = np.flatnonzero(~okm)
            if miss.size and arm != holder:
                # only poses the holder reaches need the free arm's restarts
                miss = miss[sols[holder][1][miss]]
            if miss.size and restarts:
                self.checks += WORK_IK_PROBLEM * miss.size * ik.restarts
                rs = self.kin[arm].solve(tg[miss], self.rng, ik)
                for k, sol in zip(miss, rs, strict=True):
                    if sol:
                        q[k], okm[k] = sol[0], True
            sols[arm] = (q, okm)
        return sols
