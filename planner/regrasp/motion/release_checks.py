"""Batched, approximate tests the outer loop's layered search asks about a state at x.

Planning heuristics (the planner checks every state it uses), each over many arm states at
once by seeded DLS (:func:`forceplan.planner.regrasp.common.dls_batch`):

* :meth:`ReleaseChecks.corridors_ok`: can a gripper retreat straight from its grasp at x
  (the corridor pose table, :func:`forceplan.planner.regrasp.pose_tables.corridor_ok_at_pose`);
* :meth:`ReleaseChecks.swings_ok`: can an arm holding alone turn the board to a pose where
  its grip alone holds it (the swing pose table,
  :func:`forceplan.planner.regrasp.pose_tables.swing_ok_at_pose`);
* :meth:`ReleaseChecks.release_ok`: can a bimanual state release one gripper, directly or
  after a straight closed chain (the release filter,
  :func:`forceplan.planner.regrasp.release_filter.release_filter`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.common import dls_batch, interpolate_se3, other
from forceplan.planner.regrasp.motion.context import PlannerContext


class ReleaseChecks(PlannerContext):
    """The layered search's cheap tests of corridors, swings and releases at x."""

    def _track_step(
        self, arm: str, cur: np.ndarray, targets: np.ndarray, iterations: int, jump: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One step of batched seeded tracking for the planning heuristics: DLS from the
        joints cur (B, 7) to the gripper poses targets (B, 4, 4).

        Returns:
            (q, ok): the new joints (B, 7) [rad] and where DLS converged with no joint
            moving more than ``jump`` [rad] (B,).
        """
        q, conv = dls_batch(self.kin[arm], cur, targets, iterations=iterations)
        return q, conv & (np.max(np.abs(q - cur), axis=1) <= jump)

    def corridors_ok(
        self, arm: str, qs: np.ndarray, X: pin.SE3, grasps: list[int], other_q: np.ndarray
    ) -> np.ndarray:
        """Batched, approximate :meth:`corridor` for many arm states at object pose X: the
        straight retreat tracked by seeded DLS (no joint step above ``max_joint_jump``) and
        the arm clear of the board and scene at the corridor's middle and end (the other
        arm at ``other_q``). A planning heuristic: the planner checks every state it uses.

        Args:
            arm: The arm.
            qs: Arm states at their grasps. Shape (B, 7) [rad].
            X: Object pose.
            grasps: Grasp index of each state. Length B.
            other_q: The other arm's joints. Shape (7,) [rad].

        Returns:
            Shape (B,) bool.
        """
        d = self.options.approach_depth
        n = max(1, int(np.ceil(d / 0.005)))
        G = [X * self.grasp_se3(g) for g in grasps]
        cur = np.asarray(qs, dtype=float).copy()
        ok = np.ones(len(cur), dtype=bool)
        mid = []
        for k in range(1, n + 1):
            tg = np.array(
                [
                    (Gi * pin.SE3(np.eye(3), np.array([0.0, 0.0, -d * k / n]))).homogeneous
                    for Gi in G
                ]
            )
            cur, good = self._track_step(arm, cur, tg, 40, self.options.max_joint_jump)
            ok &= good
            if k == n // 2:
                mid = cur.copy()
        for i in np.flatnonzero(ok):
            for x in (mid[i], cur[i]):
                pair = (x, other_q) if arm == "left" else (other_q, x)
                if self.checker.collision(*pair, X, frozenset({arm}), arm) is not None:
                    ok[i] = False
                    break
        return ok

    def swings_ok(
        self,
        arm: str,
        qs: np.ndarray,
        X: pin.SE3,
        grasps: list[int],
        rng: np.random.Generator,
        tries: int = 2,
    ) -> np.ndarray:
        """Batched heuristic: can each arm state, holding alone, turn the board from X to a
        pose where its grip alone holds it (:meth:`_nearest_holding_pose` about the grip
        point, ``tries`` draws)? The holder's gripper path is tracked by seeded DLS in 40
        steps (no joint step above ``max_joint_jump``); the other arm and collisions are
        not considered (the planner checks every state it uses).

        Args:
            arm: The holding arm.
            qs: Arm states at their grasps at X. Shape (B, 7) [rad].
            X: Object pose.
            grasps: Grasp index of each state. Length B.
            rng: Draws the target poses (a table of its own: the caller passes a fixed seed
                so that the result depends on the pose and board only).
            tries: Target poses drawn per state.

        Returns:
            Shape (B,) bool.
        """
        B = len(grasps)
        ok = np.zeros(B, dtype=bool)
        n = 20
        for _ in range(tries):
            todo = np.flatnonzero(~ok)
            Ys = [self._nearest_holding_pose(grasps[i], X, rng=rng) for i in todo]
            keep = [j for j, Y in enumerate(Ys) if Y is not None]
            if not keep:
                break
            idx = todo[keep]
            Gs = [self.grasp_se3(grasps[i]) for i in idx]
            Yk = [Ys[j] for j in keep]
            cur = np.asarray(qs, dtype=float)[idx].copy()
            good = np.ones(len(idx), dtype=bool)
            for k in range(1, n + 1):
                tg = np.array(
                    [
                        (interpolate_se3(X, Y, k / n) * G).homogeneous
                        for Y, G in zip(Yk, Gs, strict=True)
                    ]
                )
                # steps twice the planner's: twice its joint-jump bound
                cur, step_ok = self._track_step(arm, cur, tg, 20, 2 * self.options.max_joint_jump)
                good &= step_ok
            ok[idx[good]] = True
        return ok

    def release_ok(
        self,
        q: dict[str, np.ndarray],
        X: pin.SE3,
        g: dict[str, int],
        holder: str,
        n_poses: int = 16,
        steps: int = 20,
    ) -> bool:
        """Cheap test of a release from the bimanual state (q, X) with grasps g: does the
        holder hold the board alone at X, or is there a pose where it does that both arms
        reach along the straight closed-chain line?

        Candidate poses come from :meth:`_candidate_poses` (as for SampleIntersection); both
        grippers' paths are tracked together by seeded DLS in ``steps`` steps (each joint
        step within twice ``max_joint_jump``, as :meth:`swings_ok`); the end state must be
        valid (limits, collisions, two-grip stability) and held by the holder alone.
        Collisions along the line are not checked: this is the layered search's lazy
        filter, and the planner checks every state it uses.

        Returns:
            True when some candidate passes.
        """
        return self.releases_ok([(q, g, holder)], X, n_poses, steps)[0]

    def releases_ok(
        self,
        states: list[tuple[dict[str, np.ndarray], dict[str, int], str]],
        X: pin.SE3,
        n_poses: int = 16,
        steps: int = 20,
    ) -> list[bool]:
        """:meth:`release_ok` of several bimanual states at X, their closed chains tracked in
        one batch: the same verdicts, and the same draws in the same order, as one call
        per state in turn.

        Args:
            states: (joints {arm: (7,)} [rad], grasps {arm: index}, holder) per state.
            X: Object pose.
            n_poses: Candidate poses per state.
            steps: Tracking steps along each line.

        Returns:
            One verdict per state.
        """
        out = [False] * len(states)
        # per state tracked: (its index, candidate poses, joints {arm: (n, 7)}, alive rows)
        track: list[tuple[int, list[pin.SE3], dict[str, np.ndarray], np.ndarray]] = []
        for s, (q, g, holder) in enumerate(states):
            if self.stable(q, X, {holder: g[holder]}):
                out[s] = True
                continue
            Gh = self.grasp_se3(g[holder])
            Xs = [
                Y
                for Y in self._candidate_poses(n_poses, g[holder], X, (g[other(holder)],))
                if self.stability.box_ok(Y, Gh)
            ]
            if Xs:
                cur = {
                    a: np.repeat(np.asarray(q[a], dtype=float)[None], len(Xs), axis=0) for a in ARMS
                }
                track.append((s, Xs, cur, np.arange(len(Xs))))
        jump = 2 * self.options.max_joint_jump
        for k in range(1, steps + 1):
            track = [t for t in track if t[3].size]
            if not track:
                break
            # every state's rows in one batch: per arm (left, then right), per state, per pose
            Ys = [[interpolate_se3(X, Xs[i], k / steps) for i in idx] for _, Xs, _, idx in track]
            tg, q0, rows = [], [], []
            for j, a in enumerate(ARMS):
                for (s, _, cur, idx), Ys_s in zip(track, Ys, strict=True):
                    Ga = self.grasp_se3(states[s][1][a])
                    tg.extend((Y * Ga).homogeneous for Y in Ys_s)
                    q0.append(cur[a][idx])
                    rows.append(np.full(idx.size, j))
            q0_ = np.concatenate(q0)
            qn, conv = dls_batch(
                self.kin_both, q0_, np.array(tg), iterations=20, rows=np.concatenate(rows)
            )
            good = conv & (np.max(np.abs(qn - q0_), axis=1) <= jump)
            half = len(q0_) // len(ARMS)
            at = 0
            for t, (s, Xs, cur, idx) in enumerate(track):
                n = idx.size
                ok = np.ones(n, dtype=bool)
                for j, a in enumerate(ARMS):
                    cur[a][idx] = qn[j * half + at : j * half + at + n]
                    ok &= good[j * half + at : j * half + at + n]
                track[t] = (s, Xs, cur, idx[ok])
                at += n
        for s, Xs, cur, idx in track:
            g, holder = states[s][1], states[s][2]
            for i in idx:
                qe = {a: cur[a][i] for a in ARMS}
                if self.stable(qe, Xs[i], {holder: g[holder]}) and self.valid(qe, Xs[i], g):
                    out[s] = True
                    break
        return out
