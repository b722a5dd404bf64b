"""Which grasps each arm reaches at an object pose, with their IK solutions.

An *arm state* is one gripper's grasp on the object together with one IK
solution of its arm, collision-free at the pose (the arm against the torso,
head, table and board, the other arm parked); a configuration of layer 1 is a
pair of arm states that are also free of each other. IK
depends only on (pose, grasp), so :func:`reachability` caches per (pose, grasp
set) for the process (the IK cache the issue allows across tasks).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forceplan.planner.io import CacheEntryError, disk_cache_path, load_npz, save_npz
from forceplan.planner.model.geometry import pose_to_se3
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.model.ik import ArmKinematics, IKOptions
from forceplan.planner.model.robot import ARMS, Baxter

log = logging.getLogger(__name__)

#: Two arm chains farther apart than this cannot collide [m]: twice the largest
#: distance of any Baxter collision geometry from its kinematic chain (about 0.12 m,
#: the shoulder and forearm cylinders and the gripper) plus the sampling gap.
ARM_CLEARANCE = 0.30

CACHE_VERSION = 3  # 2: arm states colliding at the pose are dropped; 3: convex-hull meshes


@dataclass(frozen=True)
class ArmState:
    """One gripper's grasp and its arm's posture.

    Attributes:
        arm: ``left`` or ``right``.
        grasp: Index into the :class:`GraspSet`.
        q: Arm joint positions. Shape (7,) [rad].
        jacobian: Gripper Jacobian in the gripper frame. Shape (6, 7).
    """

    arm: str
    grasp: int
    q: np.ndarray
    jacobian: np.ndarray


class Reachability:
    """Arm states of both arms at one object pose.

    Attributes:
        states: arm -> list of :class:`ArmState`.
        grasp_of: arm -> grasp index of each state. Shape (n_arm,).
        by_grasp: arm -> {grasp index: [state indices]}.
    """

    def __init__(
        self,
        robot: Baxter,
        grasps: GraspSet,
        pose: tuple[float, ...],
        rng: np.random.Generator,
        ik: IKOptions,
        solutions: dict[str, list[tuple[int, np.ndarray]]] | None = None,
    ) -> None:
        self.robot = robot
        self.grasps = grasps
        self.pose = tuple(pose)
        T = pose_to_se3(np.array(pose))
        self.states: dict[str, list[ArmState]] = {}
        self.grasp_of: dict[str, np.ndarray] = {}
        self.by_grasp: dict[str, dict[int, list[int]]] = {}
        targets = np.array([(T * g.se3).homogeneous for g in grasps.grasps])
        for arm in ARMS:
            if solutions is None:
                sols = ArmKinematics(robot, arm).solve(targets, rng, ik)
                flat = [(gi, q) for gi, s in enumerate(sols) for q in s]
            else:
                flat = solutions[arm]
            if solutions is None:
                flat = [(gi, q) for gi, q in flat if self._state_free(arm, q, T)]
            states: list[ArmState] = []
            for gi, q in flat:
                states.append(
                    ArmState(
                        arm, int(gi), np.asarray(q, dtype=float), robot.gripper_jacobian(arm, q)
                    )
                )
            self.states[arm] = states
            self.grasp_of[arm] = np.array([s.grasp for s in states], dtype=int)
            bg: dict[int, list[int]] = {}
            for i, s in enumerate(states):
                bg.setdefault(s.grasp, []).append(i)
            self.by_grasp[arm] = bg
        # compatible (left state, right state) pairs: grasp points far enough apart
        gl, gr = self.grasp_of["left"], self.grasp_of["right"]
        pl, pr = grasps.point_of[gl], grasps.point_of[gr]
        self.compatible = grasps._point_ok[pl[:, None], pr[None, :]]  # (nL, nR)
        self._pair_free: dict[tuple[int, int], bool] = {}
        self._points: dict[str, np.ndarray] = {}
        log.info(
            "reachability at %s: %d left, %d right arm states",
            pose,
            len(self.states["left"]),
            len(self.states["right"]),
        )

    def _checker(self):
        from forceplan.planner.model.collision import collision_checker

        b = self.grasps.board
        return collision_checker(self.robot, b.shape, tuple(b.size))

    def _state_free(self, arm: str, q: np.ndarray, T) -> bool:
        """Whether one arm at q, holding the board at T, collides with nothing (the other
        arm parked straight out to its side): torso, head, table, the board itself."""
        park = np.zeros(7)
        ql, qr = (q, park) if arm == "left" else (park, q)
        return self._checker().collision(ql, qr, T, frozenset({arm}), explain=False) is None

    def _arm_points(self, arm: str) -> np.ndarray:
        """Points every <= 5 cm along each arm's kinematic chain, shoulder to gripper frame.

        Shape (n_states, k, 3) [m] in ``base``.
        """
        pts = self._points.get(arm)
        if pts is None:
            kin = ArmKinematics(self.robot, arm)
            qs = np.array([s.q for s in self.states[arm]]).reshape(-1, 7)
            if len(qs) == 0:
                pts = np.zeros((0, 1, 3))
            else:
                T, _, origins = kin.forward(qs)
                chain = np.concatenate([origins, T[:, None, :3, 3]], axis=1)  # (n, 8, 3)
                seg = []
                for a, b in zip(range(7), range(1, 8), strict=True):
                    for t in np.linspace(0.0, 1.0, 9):
                        seg.append(chain[:, a] + t * (chain[:, b] - chain[:, a]))
                pts = np.stack(seg, axis=1)
            self._points[arm] = pts
        return pts

    def pair_free(self, left: int, right: int) -> bool:
        """Whether both arms at their states collide with nothing (cached per pair).

        Each arm state already collides with nothing on its own; only arm-against-arm
        contacts remain. When the two chains are everywhere more than
        :data:`ARM_CLEARANCE` apart (no Baxter link reaches farther than half that
        from its chain), they cannot touch and the full check is skipped.
        """
        key = (left, right)
        v = self._pair_free.get(key)
        if v is None:
            pl, pr = self._arm_points("left")[left], self._arm_points("right")[right]
            d2 = ((pl[:, None, :] - pr[None, :, :]) ** 2).sum(-1)
            if d2.min() > ARM_CLEARANCE**2:
                self._pair_free[key] = True
                return True
            T = pose_to_se3(np.array(self.pose))
            v = (
                self._checker().collision(
                    self.states["left"][left].q,
                    self.states["right"][right].q,
                    T,
                    frozenset({"left", "right"}),
                    explain=False,
                )
                is None
            )
            self._pair_free[key] = v
        return v

    def free_matrix(self) -> np.ndarray:
        """free[l, r]: the pair (left state l, right state r) is compatible and collision-free.

        Vectorised: a pair whose arm chains' bounding boxes, or else whose chain points, are
        more than :data:`ARM_CLEARANCE` apart is free without a check; the rest go through
        :meth:`pair_free`. Cached on disk beside the IK solutions (``pairs``) when the
        reachability came from :func:`reachability`.

        Returns:
            Shape (n_left, n_right) bool.
        """
        F = getattr(self, "_free", None)
        if F is not None:
            return F
        path = getattr(self, "_free_path", None)
        if path is not None:
            z = load_npz(
                path,
                version=CACHE_VERSION,
                schema={"free": ("b", self.compatible.shape)},
                check=self._check_free,
            )
            if z is not None:
                self._free = z["free"].astype(bool)
                return self._free
        F = self.compatible.copy()
        cand = np.argwhere(F)
        if len(cand):
            pl, pr = self._arm_points("left"), self._arm_points("right")
            lo_l, hi_l = pl.min(axis=1), pl.max(axis=1)
            lo_r, hi_r = pr.min(axis=1), pr.max(axis=1)
            a, b = cand[:, 0], cand[:, 1]
            gap = np.maximum(0.0, np.maximum(lo_r[b] - hi_l[a], lo_l[a] - hi_r[b]))
            close = cand[(gap**2).sum(axis=1) <= ARM_CLEARANCE**2]
            for s0 in range(0, len(close), 512):
                c = close[s0 : s0 + 512]
                d2 = ((pl[c[:, 0], :, None, :] - pr[c[:, 1], None, :, :]) ** 2).sum(-1)
                near = c[d2.reshape(len(c), -1).min(axis=1) <= ARM_CLEARANCE**2]
                for i, j in near:
                    F[i, j] = self.pair_free(int(i), int(j))
        self._free = F
        if path is not None and not save_npz(path, {"free": F}, version=CACHE_VERSION):
            log.debug("pair cache not written: %s", path)
        return F

    def _check_free(self, arrays: dict[str, np.ndarray]) -> None:
        if (arrays["free"] & ~self.compatible).any():
            raise CacheEntryError("a pair marked free is not compatible")

    def reachable_grasps(self, arm: str) -> list[int]:
        return sorted(self.by_grasp[arm])


_CACHE: dict[tuple, Reachability] = {}


def _disk_path(grasps: GraspSet, pose: tuple[float, ...], ik: IKOptions, seed: int) -> Path | None:
    key = repr((CACHE_VERSION, [round(float(x), 9) for x in pose], ik, seed)).encode()
    key += b"".join(np.round(g.se3.homogeneous, 9).tobytes() for g in grasps.grasps)
    return disk_cache_path("ik", key)


#: Cached IK solutions are re-checked against their grasp targets within this many times
#: the IK tolerance (they were accepted within it by the same forward kinematics).
IK_CHECK_SLACK = 2.0
#: Slack on the joint limits of cached IK solutions (the solver clips to them exactly) [rad].
LIMIT_SLACK = 1e-9


def _ik_schema() -> dict[str, tuple[str, tuple[int | str, ...]]]:
    return {
        **{f"{arm}_grasp": ("iu", (f"n_{arm}",)) for arm in ARMS},
        **{f"{arm}_q": ("f", (f"n_{arm}", 7)) for arm in ARMS},
    }


def check_solutions(
    robot: Baxter,
    grasps: GraspSet,
    pose: tuple[float, ...],
    ik: IKOptions,
    arrays: dict[str, np.ndarray],
) -> None:
    """Raise :class:`forceplan.planner.io.CacheEntryError` unless every cached arm state is an IK
    solution of its grasp at ``pose``: grasp indices in range, joints finite and within the
    limits, and the gripper (batched forward kinematics, the solver's own) within
    :data:`IK_CHECK_SLACK` times ``ik.tolerance`` of the grasp target in position [m] and
    orientation [rad].

    Args:
        arrays: ``<arm>_grasp`` shape (n_arm,) int and ``<arm>_q`` shape (n_arm, 7) [rad].
    """
    T = pose_to_se3(np.array(pose)).homogeneous
    tol = IK_CHECK_SLACK * ik.tolerance
    for arm in ARMS:
        g, q = arrays[f"{arm}_grasp"], arrays[f"{arm}_q"]
        if len(g) == 0:
            continue
        if g.min() < 0 or g.max() >= len(grasps):
            raise CacheEntryError(f"{arm}: grasp index out of range [0, {len(grasps)})")
        if not np.isfinite(q).all():
            raise CacheEntryError(f"{arm}: joint positions not finite")
        a = robot.arms[arm]
        if (q < a.lower - LIMIT_SLACK).any() or (q > a.upper + LIMIT_SLACK).any():
            raise CacheEntryError(f"{arm}: joint positions outside the limits")
        used, inv = np.unique(g, return_inverse=True)
        tg = (T @ np.array([grasps.grasps[i].se3.homogeneous for i in used]))[inv]
        F, _, _ = ArmKinematics(robot, arm).forward(q.astype(float))
        ep = np.linalg.norm(tg[:, :3, 3] - F[:, :3, 3], axis=1)
        R = np.transpose(tg[:, :3, :3], (0, 2, 1)) @ F[:, :3, :3]
        eo = np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0))
        bad = np.flatnonzero((ep > tol) | (eo > tol))
        if bad.size:
            i = int(bad[0])
            raise CacheEntryError(
                f"{arm}: {bad.size} of {len(g)} joint solutions miss their grasp target "
                f"(state {i}: {ep[i]:.2e} m, {eo[i]:.2e} rad; tolerance {tol:.1e})"
            )


def _load(
    path: Path, robot: Baxter, grasps: GraspSet, pose: tuple[float, ...], ik: IKOptions
) -> dict[str, list[tuple[int, np.ndarray]]] | None:
    """The cached arm states at ``pose`` (arm -> [(grasp, q (7,) [rad])]), or None when
    the entry is missing, damaged or fails :func:`check_solutions` (then it is deleted)."""
    z = load_npz(
        path,
        version=CACHE_VERSION,
        schema=_ik_schema(),
        check=lambda a: check_solutions(robot, grasps, pose, ik, a),
    )
    if z is None:
        return None
    return {
        arm: list(zip(z[f"{arm}_grasp"].tolist(), z[f"{arm}_q"].astype(float), strict=True))
        for arm in ARMS
    }


def _save(path: Path, r: Reachability) -> None:
    arrays = {}
    for arm in ARMS:
        arrays[f"{arm}_grasp"] = np.array([s.grasp for s in r.states[arm]], dtype=np.int64)
        arrays[f"{arm}_q"] = np.array([s.q for s in r.states[arm]], dtype=float).reshape(-1, 7)
    if not save_npz(path, arrays, version=CACHE_VERSION):  # a read-only home is not an error
        log.debug("IK cache not written: %s", path)


def reachability(
    robot: Baxter, grasps: GraspSet, pose: tuple[float, ...], ik: IKOptions, seed: int = 0
) -> Reachability:
    """Cached :class:`Reachability` for (grasp set, pose, IK options).

    Cached in the process and on disk (``$FORCEPLAN_CACHE/ik``, default
    ``~/.cache/forceplan/ik``; ``FORCEPLAN_NO_DISK_CACHE=1`` disables it): IK
    depends only on (pose, grasp), never on the task. The IK restarts draw from
    ``numpy.random.default_rng(seed)`` so that the cache content does not depend
    on which task asked first. A disk entry is used only when it passes
    :func:`check_solutions` (forward kinematics against the grasp targets, joint
    limits); a damaged or wrong one is deleted with a warning and recomputed.
    """
    key = (id(grasps), tuple(round(float(x), 9) for x in pose), ik, seed)
    r = _CACHE.get(key)
    if r is None:
        path = _disk_path(grasps, pose, ik, seed)
        sols = _load(path, robot, grasps, pose, ik) if path is not None else None
        r = Reachability(robot, grasps, pose, np.random.default_rng(seed), ik, solutions=sols)
        if sols is None and path is not None:
            _save(path, r)
        if path is not None:
            r._free_path = path.with_name(path.stem + "-pairs.npz")
        _CACHE[key] = r
    return r


def clear_cache() -> None:
    """Forget every cached reachability (for cold timings)."""
    _CACHE.clear()
