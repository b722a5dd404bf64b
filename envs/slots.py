"""Grasp slots and slot pairs: the discrete choices of the environment, with cached checks.

A *grasp slot* is one grasp candidate of the board's :class:`forceplan.planner.model.grasps.GraspSet`
(edge point × flip × approach yaw); at an object pose a slot maps to an arm
state, the first IK solution of that arm for the grasp (or to nothing when the
arm does not reach it). A *slot pair* (left slot, right slot) is one action of
the environment. The pair list is fixed when the environment is built, from
the compatible, reachable, collision-free pairs at the reference pose, so the action space does
not change between episodes.

What depends only on (pose, slot pairs) -- arm states, Jacobians, the batched
:class:`forceplan.planner.stability.table.StabilityTable` with its per-pair factorisations --
is computed once per process and shared by every environment instance
(:func:`slot_space`, :meth:`SlotSpace.at_pose`), and so are the pairs' stable
sets within the tasks' wrench families (:mod:`forceplan.envs.polytopes`, also cached on
disk). What depends on the forces is one batched check of every pair against
every force of the task at the first mask (:class:`EnvStabilityTable`): a few
matrix products against the polytopes, the exact stages for what they leave open.

:class:`EnvTableCheck` offers that table through the common interface
:class:`forceplan.planner.stability.base.StabilityCheck`.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from forceplan.envs.polytopes import FamilyPolytopes, WrenchFamily, build_polytopes
from forceplan.planner.config import Defaults, load_defaults
from forceplan.planner.errors import ForceplanError
from forceplan.planner.model.board import Board
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.model.reachability import Reachability, reachability
from forceplan.planner.model.robot import Baxter, load_baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.sequence.problem import default_grasp_set, pair_cache_for
from forceplan.planner.stability.lp import Grip
from forceplan.planner.stability.table import StabilityTable, TableCheck

log = logging.getLogger(__name__)


class EnvConfigError(ForceplanError, ValueError):
    """An environment argument or reset option is invalid (the message names it)."""


class EnvConfigTypeError(EnvConfigError, TypeError):
    """An environment argument or reset option has the wrong type (the message names it)."""


_BLAS: list[tuple[object, object]] | None = None


def _openblas_handles() -> list[tuple[object, object]]:
    """(get, set) thread-count functions of the OpenBLAS libraries loaded in this process."""
    global _BLAS
    if _BLAS is None:
        _BLAS = []
        try:
            with open("/proc/self/maps") as fh:
                maps = fh.read()
            libs = sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", maps)))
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

    With wrench families (:mod:`forceplan.envs.polytopes`), the wrenches of a family are
    decided by each configuration's precomputed inner and outer polytopes (a few
    small matrix products per force); the undecided rest, and every wrench outside
    the families, by the planner's exact stages (the facets and null-space data it
    caches per configuration persist with the table), with a shorter projection
    stage before the null-space search and one BLAS thread.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("project_iterations", 30)
        super().__init__(*args, **kwargs)
        self._poly: dict[bytes, FamilyPolytopes] = {}

    def polytopes(self, fam: WrenchFamily) -> FamilyPolytopes:
        """The (cached) family polytopes of every configuration of the table."""
        k = fam.key()
        p = self._poly.get(k)
        if p is None:
            W = np.array([g.W for g in self.geoms]).reshape(self.C, 6, 12)
            with single_blas_thread():
                p = build_polytopes(W, self.A, self.t, self.lo, self.hi, fam)
            self._poly[k] = p
        return p

    def check(self, wrenches: np.ndarray, families: tuple[WrenchFamily, ...] = ()) -> np.ndarray:
        """Verdicts of every configuration against every wrench.

        Args:
            wrenches: Shape (m, 6) [N, N·m], weight included.
            families: Wrench families to decide by polytopes (all are built at the
                first call that names them); the exact stages decide the rest.

        Returns:
            Shape (C, m) bool.
        """
        w = np.atleast_2d(np.asarray(wrenches, dtype=float))
        if not families:
            with single_blas_thread():
                return super().check(w)
        polys = [self.polytopes(f) for f in families]
        m = w.shape[0]
        out = np.zeros((self.C, m), dtype=bool)
        todo = np.ones((self.C, m), dtype=bool)
        member_any = np.zeros(m, dtype=bool)
        for fam, poly in zip(families, polys, strict=True):
            u, member = fam.coords(w)
            cols = np.flatnonzero(member & ~member_any)
            member_any |= member
            if not cols.size:
                continue
            st, un = poly.classify(u[cols])
            out[:, cols] = st
            todo[:, cols] = ~(st | un)
            self.counters.accepted_by_certificate += int(st.sum())
            self.counters.rejected_by_zonotope += int(un.sum())
        with single_blas_thread():
            rest = np.flatnonzero(~member_any)
            if rest.size:
                out[:, rest] = super().check(w[rest])
            todo[:, rest] = False
            ci, mi = np.nonzero(todo)
            if ci.size:
                out[ci, mi] = self.check_pairs(ci, w[mi])
        return out

    def check_pairs(self, c: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The exact stages of :meth:`StabilityTable.check` for single (configuration, wrench) pairs.

        Args:
            c: Configuration indices. Shape (P,) int.
            w: One wrench per index. Shape (P, 6) [N, N·m].

        Returns:
            Shape (P,) bool.
        """
        c = np.asarray(c, dtype=int)
        self._candidates(c)
        w = np.atleast_2d(np.asarray(w, dtype=float))
        out = np.zeros(len(c), dtype=bool)
        line = np.einsum("pj,pj->p", self.line_dir[c], w)
        live = ~(np.abs(line) > self.line_limit[c] * (1 + 1e-7) + 1e-7)
        idx = np.flatnonzero(live)
        f = self.f0[c[idx]] + np.einsum("pij,pj->pi", self.K[c[idx]], w[idx])
        acc = self._feasible(f, c[idx])
        r = idx[~acc]
        f2 = self._f02[c[r]] + np.einsum("pij,pj->pi", self._K2[c[r]], w[r])
        acc2 = self._feasible(f2, c[r])
        out[idx[acc]] = True
        out[r[acc2]] = True
        idx = r[~acc2]
        if idx.size:
            idx = idx[~self._outside_zonotope(c[idx], w[idx])]
        if idx.size:
            ok = self._project(c[idx], w[idx], self.project_iterations)
            ok[~ok] = self._nullspace(c[idx][~ok], w[idx][~ok])
            out[idx[ok]] = True
            idx = idx[~ok]
        for i in idx:
            out[i] = self._lp_verdict(int(c[i]), w[i])
        return out


class EnvTableCheck(TableCheck):
    """An :class:`EnvStabilityTable` of the given configurations (two grips each), per call.

    Args:
        box: Grasp wrench box.
        families: Wrench families decided by the polytopes (:meth:`EnvStabilityTable.check`).
        chunk: The table's ``chunk``.
        project_iterations: The table's ``project_iterations`` (its default where None).
    """

    table_type = EnvStabilityTable

    def __init__(
        self,
        box: WrenchBox,
        families: Sequence[WrenchFamily] = (),
        chunk: int | None = None,
        project_iterations: int | None = None,
    ) -> None:
        super().__init__(box, chunk, project_iterations)
        self.families = tuple(families)

    def _run(self, table: StabilityTable, wrenches: np.ndarray) -> np.ndarray:
        assert isinstance(table, EnvStabilityTable)
        return table.check(wrenches, self.families)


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
        self._table: EnvStabilityTable | None = None
        self._single: dict[int, StabilityTable] = {}

    def grips(self, left: int, right: int) -> list[Grip]:
        """The two grips of an arm-state pair."""
        r, g, rob = self.reach, self.space.grasps, self.space.robot
        sl, sr = r.states["left"][left], r.states["right"][right]
        return [
            Grip(g.grasps[sl.grasp].se3, sl.jacobian, rob.arms["left"].effort),
            Grip(g.grasps[sr.grasp].se3, sr.jacobian, rob.arms["right"].effort),
        ]

    def _make_table(self, rows: np.ndarray) -> EnvStabilityTable:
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

    def columns(self, wrenches: np.ndarray, families: tuple[WrenchFamily, ...] = ()) -> np.ndarray:
        """Verdicts of every slot pair against many wrenches. Shape (m, 6) -> (P, m) bool.

        ``families`` (:func:`forceplan.envs.polytopes.board_families`): wrench families whose
        members are decided by the pairs' precomputed polytopes (same verdicts).
        """
        w = np.atleast_2d(np.asarray(wrenches, dtype=float))
        out = np.zeros((len(self.reachable), w.shape[0]), dtype=bool)
        if self._rows.size:
            out[self._rows] = self.table.check(w, families)
        return out

    @property
    def table(self) -> EnvStabilityTable:
        """The batched table of the reachable slot pairs (built on first use)."""
        if self._table is None:
            self._table = self._make_table(self._rows)
        return self._table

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
