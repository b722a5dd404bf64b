"""Layer 1 (Alg. 1, PlanStableSequence lines 1-2): sampled configurations at x and
the forces each resists.

:class:`Layer1Problem` draws the grasp-pair samples, solves (or reuses) IK and
fills the stability matrix stable[c, i] (configuration c resists force i,
weight included). The planners in :mod:`forceplan.planner.sequence` search it.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forceplan.planner.config import Defaults, load_defaults
from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.model.grasps import GraspSet
from forceplan.planner.model.reachability import Reachability, reachability
from forceplan.planner.model.robot import Baxter, load_baxter
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.lp import Grip
from forceplan.planner.stability.table import GraspPairCache, StabilityTable
from forceplan.planner.task import Task

log = logging.getLogger(__name__)

#: A proposer maps (reachability, rng, n) to n (left state, right state) index pairs,
#: or returns weights over grasp slots; see :class:`forceplan.planner.sequence.problem.PairSampler`.
Proposer = Callable[["Reachability", np.random.Generator, int], np.ndarray]


@dataclass(frozen=True)
class SelectedConfiguration:
    """One configuration of a stable sequence.

    Attributes:
        left: Left arm-state index in the :class:`Reachability`.
        right: Right arm-state index.
        forces: Indices of the task forces it resists, in order.
    """

    left: int
    right: int
    forces: tuple[int, ...]


@dataclass(frozen=True)
class StableSequence:
    """What layer 1 returns.

    Attributes:
        configurations: The sequence Q.
        gripper_moves: Arm-state changes between consecutive configurations.
        stability_checks: (configuration, force) verdicts computed.
        samples: Configurations sampled (the whole candidate set when ``exhaustive``).
        samples_per_force: Random baseline only: samples drawn per force that needed sampling.
        timing_s: Seconds spent, key ``stable_sequence``.
        exhaustive: Whether the planner searched every reachable, collision-free grasp pair at
            the pose (then min-regrasp is the exact optimum over the grasp candidates) rather
            than a sample of them.
        candidates: Size of the whole candidate set (reachable, collision-free pairs).
        pose_search: When layer 1 chose the pose: the poses evaluated, how many resisted
            every force, and the time the search took (``timing_s`` includes it).
    """

    configurations: tuple[SelectedConfiguration, ...]
    gripper_moves: int
    stability_checks: int
    samples: int
    samples_per_force: float | None = None
    timing_s: dict[str, float] = field(default_factory=dict)
    exhaustive: bool = False
    candidates: int | None = None
    pose_search: dict[str, object] | None = None


def count_moves(seq: list[SelectedConfiguration] | tuple[SelectedConfiguration, ...]) -> int:
    """Gripper moves: per arm, each change of arm state between consecutive configurations."""
    n = 0
    for a, b in zip(seq[:-1], seq[1:], strict=True):
        n += int(a.left != b.left) + int(a.right != b.right)
    return n


@functools.lru_cache(maxsize=8)
def grasp_set_for(
    shape: str,
    size: tuple[float, ...],
    spacing: float,
    corner_margin: float,
    yaws: tuple[float, ...],
    flips: tuple[int, ...],
    min_sep: float,
) -> GraspSet:
    """The grasp candidates of a board geometry (cached; mass does not matter)."""
    from forceplan.planner.model.board import Board

    return GraspSet(Board(shape, size, 1.0), spacing, corner_margin, yaws, flips, min_sep)


def default_grasp_set(shape: str, size: tuple[float, ...], defaults: Defaults) -> GraspSet:
    """The grasp candidates of a board geometry under the configured grasp options."""
    g = defaults.grasps
    return grasp_set_for(
        shape,
        tuple(size),
        g.spacing,
        g.corner_margin,
        tuple(g.yaws_deg),
        tuple(g.flips),
        g.min_separation,
    )


_PAIR_CACHES: dict[tuple, GraspPairCache] = {}


def pair_cache_for(grasps: GraspSet, box: WrenchBox) -> GraspPairCache:
    """Per grasp-pair factorisations, cached per (grasp set, wrench box)."""
    key = (id(grasps), box)
    c = _PAIR_CACHES.get(key)
    if c is None:
        c = GraspPairCache(box, n_grasps=len(grasps))
        _PAIR_CACHES[key] = c
    return c


def clear_caches() -> None:
    """Forget IK and factorisation caches (cold timings)."""
    from forceplan.planner.model.reachability import clear_cache

    clear_cache()
    _PAIR_CACHES.clear()


class Layer1Problem:
    """The sampled configurations of one task and their stability against its forces.

    Args:
        task: The task.
        robot: The Baxter (default: shared instance).
        defaults: Parsed configs/defaults.yaml.
    """

    def __init__(
        self, task: Task, robot: Baxter | None = None, defaults: Defaults | None = None
    ) -> None:
        t0 = time.perf_counter()
        self.task = task
        self.robot = robot or load_baxter()
        self.defaults = defaults or load_defaults()
        self.grasps = default_grasp_set(task.board.shape, tuple(task.board.size), self.defaults)
        self.box = self.defaults.wrench_box
        self.reach: Reachability = reachability(
            self.robot, self.grasps, task.pose, self.defaults.ik
        )
        nl, nr = len(self.reach.states["left"]), len(self.reach.states["right"])
        if nl == 0 or nr == 0 or not self.reach.compatible.any():
            raise InfeasibleTaskError(
                f"no grasp pair is reachable at pose {list(task.pose)}: {nl} left and {nr} right "
                f"arm states of {len(self.grasps)} grasp candidates"
            )
        self.wrenches = task.wrenches()
        self._pair_cache = pair_cache_for(self.grasps, self.box)
        #: Seconds spent here (grasp candidates, IK unless cached); layer-1 timings include it.
        self.setup_s = time.perf_counter() - t0

    # ---------------------------------------------------------------- sampling
    def sample_pairs(
        self, n: int, rng: np.random.Generator, proposer: Proposer | None = None, mix: float = 0.5
    ) -> np.ndarray:
        """n distinct compatible, collision-free (left state, right state) pairs.

        Uniform over compatible arm-state pairs; with a proposer, its proposals come
        first and a fraction ``mix`` of the samples is still drawn uniformly, so the
        sampler stays complete.

        Returns:
            Shape (n', 2) int, n' <= n (fewer when fewer pairs exist).
        """
        comp = self.reach.compatible
        nl, nr = comp.shape
        if proposer is not None:
            k = int(round(n * (1 - mix)))
            prop = np.asarray(proposer(self.reach, rng, k), dtype=int).reshape(-1, 2)
        else:
            prop = np.zeros((0, 2), dtype=int)
        seen: set[int] = set()
        out: list[tuple[int, int]] = []
        # compatible and collision-free, every pair at once (cached on disk with the IK)
        free = self.reach.free_matrix()

        def take(cands: np.ndarray) -> None:
            cands = np.asarray(cands, dtype=int).reshape(-1, 2)
            for a, b in cands[free[cands[:, 0], cands[:, 1]]]:  # in the order drawn
                if len(out) >= n:
                    return
                a, b = int(a), int(b)
                key = a * nr + b
                if key not in seen:
                    seen.add(key)
                    out.append((a, b))

        take(prop)
        # uniform over compatible pairs: a random permutation, consumed until n are collision-free
        allp = np.argwhere(comp)
        for start in range(0, len(allp), 4 * n + 64):
            if len(out) >= n:
                break
            if start == 0:
                order = rng.permutation(len(allp))
            take(allp[order[start : start + 4 * n + 64]])
        if not out:
            return np.zeros((0, 2), dtype=int)
        return np.array(out, dtype=int)

    def all_pairs(self) -> np.ndarray:
        """Every compatible, collision-free (left state, right state) pair at the pose, in
        row-major order. Shape (n, 2) int."""
        return np.argwhere(self.reach.free_matrix())

    def candidate_count(self) -> int:
        """Reachable, collision-free pairs at the pose (the whole candidate set)."""
        return int(self.reach.free_matrix().sum())

    def candidate_pairs(
        self,
        rng: np.random.Generator,
        max_exhaustive: int | None = None,
        samples: int | None = None,
        proposer: Proposer | None = None,
        mix: float = 0.5,
    ) -> tuple[np.ndarray, bool]:
        """The configurations a planner searches: every reachable, collision-free pair when
        there are at most ``max_exhaustive`` of them (default configs/defaults.yaml
        ``layer1.max_exhaustive``) and neither ``samples`` nor a proposer is given; else
        :meth:`sample_pairs` of ``samples`` (default ``layer1.samples``).

        Returns:
            pairs: Shape (n, 2) int.
            exhaustive: Whether ``pairs`` is the whole candidate set.
        """
        limit = self.defaults.max_exhaustive if max_exhaustive is None else max_exhaustive
        if samples is None and proposer is None:
            allp = self.all_pairs()
            if len(allp) <= limit:
                return allp, True
        n = self.defaults.samples if samples is None else samples
        pairs = self.sample_pairs(n, rng, proposer, mix)
        return pairs, False

    def grips(self, left: int, right: int) -> list[Grip]:
        """The two :class:`Grip` of configuration (left state, right state)."""
        sl = self.reach.states["left"][left]
        sr = self.reach.states["right"][right]
        return [
            Grip(self.grasps.grasps[sl.grasp].se3, sl.jacobian, self.robot.arms["left"].effort),
            Grip(self.grasps.grasps[sr.grasp].se3, sr.jacobian, self.robot.arms["right"].effort),
        ]

    def table(self, pairs: np.ndarray) -> StabilityTable:
        """A :class:`StabilityTable` for the configurations ``pairs`` (n, 2), built from
        arrays: one geometry per distinct grasp pair, Jᵀ per arm state, effort limits per
        configuration, the :class:`Grip` objects only for the configurations the LP
        decides."""
        pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        gl = self.reach.grasp_of["left"][pairs[:, 0]]
        gr = self.reach.grasp_of["right"][pairs[:, 1]]
        code = gl * len(self.grasps) + gr
        ucode, pair_index = np.unique(code, return_inverse=True)
        ul, ur = ucode // len(self.grasps), ucode % len(self.grasps)
        keys = list(zip(ul.tolist(), ur.tolist(), strict=True))
        H = self._grasp_poses()
        geoms = self._pair_cache.get_many(keys, H[ul], H[ur])
        self._ensure_facets(keys)
        JL, JR = self._jacobians("left"), self._jacobians("right")
        t = np.concatenate([self.robot.arms["left"].effort, self.robot.arms["right"].effort])
        effort = np.broadcast_to(t, (len(pairs), 14))
        return StabilityTable(
            geoms,
            _LazyGrips(self, pairs),
            self.box,
            keys=keys,
            cache=self._pair_cache,
            pair_index=pair_index.reshape(-1),
            effort=effort,
            states=pairs,
            blocks=(JL.transpose(0, 2, 1), JR.transpose(0, 2, 1)),
        )

    def _ensure_facets(self, keys: list[tuple[int, int]]) -> None:
        """Bring the compact zonotope facets of the grasp pairs ``keys`` into memory: those of
        every distinct grasp pair of the pose's candidate set, from the disk cache
        (``$FORCEPLAN_CACHE/facets``) or computed once and written there. A few missing
        pairs are left to be computed when the stability check needs them."""
        cache = self._pair_cache
        if cache.has_compact(keys):
            return
        free = np.argwhere(self.reach.free_matrix())
        gl = self.reach.grasp_of["left"][free[:, 0]]
        gr = self.reach.grasp_of["right"][free[:, 1]]
        ucode = np.unique(gl * len(self.grasps) + gr)
        every = list(
            zip(
                (ucode // len(self.grasps)).tolist(),
                (ucode % len(self.grasps)).tolist(),
                strict=True,
            )
        )
        if len(every) < 64:
            return
        H = self._grasp_poses()
        cache.get_many(every, H[ucode // len(self.grasps)], H[ucode % len(self.grasps)])
        path = self._facets_path()
        if not cache.load_compact(path, every):
            cache.save_compact(path, every)

    def _facets_path(self) -> Path | None:
        """The disk entry of the compact facets of the pose's grasp pairs."""
        from forceplan.planner.io import disk_cache_path

        b = self.box
        key = repr(
            (
                self._pair_cache.FACETS_VERSION,
                [round(float(x), 9) for x in self.task.pose],
                [round(float(x), 12) for x in np.concatenate([b.lower, b.upper])],
            )
        ).encode()
        key += self._grasp_poses().round(9).tobytes()
        key += self.reach.free_matrix().tobytes()
        return disk_cache_path("facets", key)

    def _grasp_poses(self) -> np.ndarray:
        """object_T_gripper of every grasp candidate, homogeneous. Shape (n_grasps, 4, 4)."""
        H = getattr(self, "_H", None)
        if H is None:
            H = self._H = np.array([g.se3.homogeneous for g in self.grasps.grasps]).reshape(
                -1, 4, 4
            )
        return H

    def _jacobians(self, arm: str) -> np.ndarray:
        """Gripper Jacobians of the arm's states. Shape (n_arm, 6, 7)."""
        cache = self.__dict__.setdefault("_J", {})
        J = cache.get(arm)
        if J is None:
            J = cache[arm] = np.array([s.jacobian for s in self.reach.states[arm]]).reshape(
                -1, 6, 7
            )
        return J

    def stability(self, pairs: np.ndarray) -> tuple[np.ndarray, int]:
        """stable[c, i] for configurations ``pairs`` and every task force, and the checks spent."""
        t = self.table(pairs)
        S = t.check(self.wrenches)
        return S, S.size

    def gravity_stability(self, pairs: np.ndarray) -> np.ndarray:
        """Whether each configuration holds the board against its weight alone at x (no task
        force: before, between and after the forces, and while the robot regrasps).

        A configuration stable against weight + force need not be stable against the weight
        alone: a drill pushing down beside the grip line can cancel the weight's moment about
        it. For the light board nearly every configuration passes (3 in 1,500 fail); for the
        1 kg board about two thirds of the sampled pairs fail.

        Returns:
            Shape (n,) bool.
        """
        w = self.task.board.gravity_wrench(np.array(self.task.pose))
        return self.table(pairs).check(np.asarray(w, dtype=float).reshape(1, 6))[:, 0]


class _LazyGrips(Sequence):
    """The :class:`Grip` pairs of configurations, built when read."""

    def __init__(self, problem: Layer1Problem, pairs: np.ndarray) -> None:
        self._problem, self._pairs = problem, pairs

    def __len__(self) -> int:
        return len(self._pairs)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        a, b = self._pairs[i]
        return self._problem.grips(int(a), int(b))


def first_uncovered(S: np.ndarray) -> int | None:
    """Index of the first force no configuration resists, or None."""
    cov = S.any(axis=0)
    if cov.all():
        return None
    return int(np.flatnonzero(~cov)[0])


def force_no_pair_holds(problem: Layer1Problem, chunk: int = 4000) -> int | None:
    """The first force that no configuration of the robot resists while also holding the
    board against its weight alone at x, checked over *every* compatible pair of reachable
    arm states (not samples; collisions ignored, so a pair that collides counts as able).

    A force returned here makes the task infeasible for planning with motion, whatever the
    samples (within the grasp candidates and the IK solutions of
    :func:`forceplan.planner.model.reachability.reachability`).

    Returns:
        The force index, or None when every force has such a pair.
    """
    allp = np.argwhere(problem.reach.compatible)
    covered = np.zeros(len(problem.wrenches), dtype=bool)
    for k in range(0, len(allp), chunk):
        p = allp[k : k + chunk]
        p = p[problem.gravity_stability(p)]
        if len(p):
            covered |= problem.table(p).check(problem.wrenches).any(axis=0)
        if covered.all():
            return None
    return int(np.flatnonzero(~covered)[0])


def raise_uncovered(
    task: Task, S: np.ndarray, n: int, which: str = "", exhaustive: bool = False
) -> None:
    """Raise :class:`InfeasibleTaskError` if some force is resisted by no candidate.

    ``which`` qualifies the candidates in the message (e.g. "that hold the board ...");
    ``exhaustive``: they are every reachable, collision-free pair at the pose, not samples."""
    i = first_uncovered(S)
    if i is not None:
        f = task.forces[i]
        kind = "reachable, collision-free" if exhaustive else "sampled"
        raise InfeasibleTaskError(
            f"force {i} ({f.kind} {list(f.force)} N at {list(f.point)} m) is resisted by none of "
            f"the {n} {kind} configurations at pose {list(task.pose)}"
            f"{' ' + which if which else ''} "
            f"(weight {task.board.mass} kg included)",
            force_index=i,
        )


def timed() -> Callable[[], float]:
    t0 = time.perf_counter()
    return lambda: time.perf_counter() - t0
