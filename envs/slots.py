"""Grasp slots and slot pairs: the discrete choices of the environment, with cached checks.

A *grasp slot* is one grasp candidate of the board's :class:`planner.grasps.GraspSet`
(edge point × flip × approach yaw); at an object pose a slot maps to an arm
state, the first IK solution of that arm for the grasp (or to nothing when the
arm does not reach it). A *slot pair* (left slot, right slot) is one action of
the environment. The pair list is fixed when the environment is built, from
the compatible, reachable, collision-free pairs at the reference pose, so the action space does
not change between episodes.

What depends only on (pose, slot pairs) -- arm states, Jacobians, the batched
:class:`planner.stability_table.StabilityTable` with its per-pair factorisations --
is computed once per process and shared by every environment instance
(:func:`slot_space`, :meth:`SlotSpace.at_pose`). What depends on the forces is
one batched check of every pair against every force of the task at reset
(:class:`EnvStabilityTable`).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import re
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from planner.board import Board
from planner.config import Defaults, load_defaults
from planner.errors import ForceplanError
from planner.grasps import GraspSet
from planner.layer1 import default_grasp_set, pair_cache_for
from planner.reachability import Reachability, reachability
from planner.robot import Baxter, load_baxter
from planner.stability import Grip
from planner.stability_table import StabilityTable

log = logging.getLogger(__name__)


class EnvConfigError(ForceplanError):
    """An environment argument or reset option is invalid (the message names it)."""


_BLAS: list[tuple[object, object]] | None = None


def _openblas_handles() -> list[tuple[object, object]]:
    """(get, set) thread-count functions of the OpenBLAS libraries loaded in this process."""
    global _BLAS
    if _BLAS is None:
        _BLAS = []
        try:
            libs = sorted(
                set(re.findall(r"(/\S*openblas\S*\.so\S*)", open("/proc/self/maps").read()))
            )
        except OSError:
            libs = []
        for path in libs:
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for get, put in (
                ("scipy_openblas_get_num_threads64_", "scipy_openblas_set_num_threads64_"),
                ("openblas_get_num_threads64_", "openblas_set_num_threads64_"),
                ("openblas_get_num_threads", "openblas_set_num_threads"),
            ):
                if hasattr(lib, get) and hasattr(lib, put):
                    _BLAS.append((getattr(lib, get), getattr(lib, put)))
                    break
    return _BLAS


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the block with one OpenBLAS thread (restored after; no-op without OpenBLAS).

    The environment's checks are many small products: with other processes on the
    cores, OpenBLAS's threads cost far more than they save (measured 1.9 s vs 0.17 s
    for the facet stage of 516 forces on the 2-core box).
    """
    hs = _openblas_handles()
    saved = [g() for g, _ in hs]
    for _, put in hs:
        put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(hs, saved, strict=True):
            put(n)


class EnvStabilityTable(StabilityTable):
    """:class:`StabilityTable` for a fixed set of configurations checked many times.

    The planner's exact stages unchanged (the facets and null-space data it caches
    per configuration persist with the table), with a shorter projection stage
    before the null-space search and one BLAS thread.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("project_iterations", 30)
        super().__init__(*args, **kwargs)

    def check(self, wrenches: np.ndarray) -> np.ndarray:
        """Verdicts of every configuration against every wrench. Shape (m, 6) -> (C, m) bool."""
        with single_blas_thread():
            return super().check(wrenches)


def slot_states(reach: Reachability, slots: np.ndarray) -> np.ndarray:
    """Arm-state indices of slot pairs at a pose (first IK solution of each grasp).

    Args:
        reach: Reachability at the pose.
        slots: (left grasp, right grasp) pairs. Shape (P, 2) int.

    Returns:
        (left state, right state) per pair, -1 where the arm does not reach the
        grasp or the two grasps are incompatible. Shape (P, 2) int.
    """
    slots = np.asarray(slots, dtype=int).reshape(-1, 2)
    out = np.full(slots.shape, -1, dtype=int)
    for k, arm in enumerate(("left", "right")):
        bg = reach.by_grasp[arm]
        out[:, k] = [bg[int(g)][0] if int(g) in bg else -1 for g in slots[:, k]]
    ok = (out >= 0).all(axis=1)
    ok[ok] = reach.compatible[out[ok, 0], out[ok, 1]]
    out[~ok] = -1
    return out


class PoseTable:
    """The slot pairs at one object pose: arm states and batched stability checks.

    Attributes:
        states: Arm-state pair of each slot pair, -1 where unreachable or colliding. Shape (P, 2).
        reachable: Slot pairs that are collision-free configurations at this pose. Shape (P,) bool.
    """

    def __init__(self, space: SlotSpace, pose: tuple[float, ...]) -> None:
        self.space = space
        self.pose = tuple(pose)
        self.reach = reachability(space.robot, space.grasps, self.pose, space.defaults.ik)
        self.states = slot_states(self.reach, space.pair_slots)
        ok = (self.states >= 0).all(axis=1)
        ok[ok] = [self.reach.pair_free(int(a), int(b)) for a, b in self.states[ok]]
        self.states[~ok] = -1
        self.reachable = ok
        self._rows = np.flatnonzero(self.reachable)
        self._table: StabilityTable | None = None
        self._single: dict[int, StabilityTable] = {}

    def grips(self, left: int, right: int) -> list[Grip]:
        """The two grips of an arm-state pair."""
        r, g, rob = self.reach, self.space.grasps, self.space.robot
        sl, sr = r.states["left"][left], r.states["right"][right]
        return [
            Grip(g.grasps[sl.grasp].se3, sl.jacobian, rob.arms["left"].effort),
            Grip(g.grasps[sr.grasp].se3, sr.jacobian, rob.arms["right"].effort),
        ]

    def _make_table(self, rows: np.ndarray) -> StabilityTable:
        cache = pair_cache_for(self.space.grasps, self.space.box)
        L, R = self.reach.states["left"], self.reach.states["right"]
        geoms, grips = [], []
        for left, right in self.states[rows]:
            gr = self.grips(int(left), int(right))
            geoms.append(cache.get((L[left].grasp, R[right].grasp), gr[0].grasp, gr[1].grasp))
            grips.append(gr)
        return EnvStabilityTable(geoms, grips, self.space.box)

    def column(self, wrench: np.ndarray) -> np.ndarray:
        """Verdicts of every slot pair against one wrench (one batched check).

        Args:
            wrench: External wrench, weight included. Shape (6,) [N, N·m].

        Returns:
            Shape (P,) bool; unreachable pairs are False.
        """
        return self.columns(np.asarray(wrench, dtype=float)[None])[:, 0]

    def columns(self, wrenches: np.ndarray) -> np.ndarray:
        """Verdicts of every slot pair against many wrenches. Shape (P, m) bool."""
        w = np.atleast_2d(np.asarray(wrenches, dtype=float))
        out = np.zeros((len(self.reachable), w.shape[0]), dtype=bool)
        if self._rows.size:
            if self._table is None:
                self._table = self._make_table(self._rows)
            out[self._rows] = self._table.check(w)
        return out

    def single(self, pair: int, wrench: np.ndarray) -> bool:
        """Verdict of one slot pair against one wrench (same algorithm as :meth:`column`)."""
        if not self.reachable[pair]:
            return False
        t = self._single.get(pair)
        if t is None:
            t = self._make_table(np.array([pair]))
            self._single[pair] = t
        return bool(t.check(np.asarray(wrench, dtype=float)[None])[0, 0])

    @property
    def n_reachable(self) -> int:
        return int(self._rows.size)


@dataclass(frozen=True)
class SlotKey:
    """What determines a slot space: board geometry, reference pose, pair selection."""

    shape: str
    size: tuple[float, ...]
    pose: tuple[float, ...]
    n_pairs: int
    pair_seed: int


class SlotSpace:
    """The grasp slots of a board geometry and the fixed list of slot pairs.

    Args:
        key: Board geometry, reference pose, number of pairs and the seed that picks them.

    Attributes:
        grasps: The board's grasp candidates; slot s is ``grasps.grasps[s]``.
        n_slots: Number of grasp slots per gripper.
        pair_slots: The actions: (left slot, right slot). Shape (P, 2) int.
        slot_features: Per slot [x, y, inward-approach x, inward-approach y, flip] in the
            object frame. Shape (n_slots, 5) [m, -, -, -].
    """

    def __init__(
        self, key: SlotKey, robot: Baxter | None = None, defaults: Defaults | None = None
    ) -> None:
        self.key = key
        self.robot = robot or load_baxter()
        self.defaults = defaults or load_defaults()
        self.grasps: GraspSet = default_grasp_set(key.shape, tuple(key.size), self.defaults)
        self.box = self.defaults.wrench_box
        self.n_slots = len(self.grasps)
        reach = reachability(self.robot, self.grasps, key.pose, self.defaults.ik)
        gl = sorted(reach.by_grasp["left"])
        gr = sorted(reach.by_grasp["right"])
        cand = np.array([(a, b) for a in gl for b in gr], dtype=int).reshape(-1, 2)
        if len(cand):
            cand = cand[(slot_states(reach, cand) >= 0).all(axis=1)]
        if len(cand) == 0:
            raise EnvConfigError(
                f"no grasp pair of the {key.shape} board {list(key.size)} m is "
                f"reachable at pose {list(key.pose)}"
            )
        # the first n_pairs collision-free pairs of a seeded permutation (both arms at their
        # states, Reachability.pair_free), in candidate order
        st = slot_states(reach, cand)
        keep: list[int] = []
        for i in np.random.default_rng(key.pair_seed).permutation(len(cand)):
            if reach.pair_free(int(st[i, 0]), int(st[i, 1])):
                keep.append(int(i))
                if len(keep) >= key.n_pairs:
                    break
        if not keep:
            raise EnvConfigError(
                f"no collision-free grasp pair of the {key.shape} board {list(key.size)} m "
                f"at pose {list(key.pose)}"
            )
        cand = cand[np.sort(keep)]
        self.pair_slots = cand
        feats = []
        for gg in self.grasps.grasps:
            z = gg.rotation[:, 2]
            feats.append([gg.position[0], gg.position[1], z[0], z[1], float(gg.flip)])
        self.slot_features = np.array(feats, dtype=np.float32)
        self._tables: dict[tuple[float, ...], PoseTable] = {}
        log.info("slot space %s: %d slots, %d pairs", key, self.n_slots, len(self.pair_slots))

    @property
    def n_pairs(self) -> int:
        return len(self.pair_slots)

    def at_pose(self, pose: tuple[float, ...]) -> PoseTable:
        """The (cached) :class:`PoseTable` at an object pose."""
        k = tuple(round(float(x), 9) for x in pose)
        t = self._tables.get(k)
        if t is None:
            t = PoseTable(self, tuple(pose))
            self._tables[k] = t
        return t


_SPACES: dict[SlotKey, SlotSpace] = {}


def slot_space(board: Board, pose: tuple[float, ...], n_pairs: int, pair_seed: int) -> SlotSpace:
    """The process-wide cached :class:`SlotSpace` of a board geometry (mass does not matter)."""
    key = SlotKey(
        board.shape,
        tuple(float(s) for s in board.size),
        tuple(round(float(x), 9) for x in pose),
        int(n_pairs),
        int(pair_seed),
    )
    s = _SPACES.get(key)
    if s is None:
        s = SlotSpace(key)
        _SPACES[key] = s
    return s
