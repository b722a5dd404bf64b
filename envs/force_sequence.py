"""``forceplan/BaxterForceSequence-v3``: choose a grasp pair for each revealed force.

The online setting of the greedy planner (Sec. III-A of the paper) as a
Gymnasium environment. Every verdict is the planner's exact Eq. 1 check
(:class:`forceplan.planner.stability.table.StabilityTable`), or the same verdict read off
the slot pairs' precomputed stable polytopes (:mod:`forceplan.envs.polytopes`); nothing
is learned or assumed inside the environment.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from forceplan.envs.baselines import Baselines, baselines, normalised_score
from forceplan.envs.features import force_wrenches, probe_forces
from forceplan.envs.hindsight import MAX_POOL, SlotGroups, expected_moves, pool_tasks
from forceplan.envs.lookahead import extrapolate_forces
from forceplan.envs.polytopes import board_families
from forceplan.envs.slots import (
    EnvConfigError,
    EnvConfigTypeError,
    PoseTable,
    SlotSpace,
    slot_space,
)
from forceplan.planner.config import Defaults, load_defaults
from forceplan.planner.errors import TaskFileError
from forceplan.planner.model.board import Board
from forceplan.planner.task import Force, Task, task_from_dict
from forceplan.planner.taskgen import CATEGORIES, generate_task

log = logging.getLogger(__name__)

BOX_CATEGORIES = ("random-drilling", "tick-drilling", "drilling-cutting", "circle-cutting")
DISC_CATEGORIES = ("disc-drilling",)
MAX_FORCES = 64
VERDICTS = ("stable", "unstable", "unreachable", "no_candidate")
SPLITS = ("train", "test")

#: Task seeds of the test split: task ``k`` of a category is generated from seed
#: ``TEST_SEED_START + k`` (k < ``TEST_SIZE``). Training draws task seeds below
#: ``TEST_SEED_START`` only, so no test task is ever trained on.
TEST_SEED_START = 1_000_000_000
TEST_SIZE = 10_000

#: Per-candidate features of the ``candidates`` observation (v1), in column order.
CANDIDATE_FEATURES = (
    "valid",
    "keeps_left",
    "keeps_right",
    "move_cost",
    "drill_share",
    "cut_share",
    "near_share",
)
#: Columns added with ``lookahead`` > 0 (v2), after :data:`CANDIDATE_FEATURES`.
LOOKAHEAD_FEATURES = ("kind_share", "path_run")
#: Column added with ``hindsight`` > 0 (v3), last.
HINDSIGHT_FEATURES = ("expected_moves",)
#: Probe forces within this distance of the revealed force's point count for ``near_share`` [m].
NEAR_RADIUS = 0.10

_POINT_LIM, _FORCE_LIM, _TORQUE_LIM = 2.0, 500.0, 100.0


#: Largest board mass the ``board`` observation holds (its Box upper bound) [kg].
MAX_MASS = 100.0


def _is_int(v: Any) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_)
    )


def _check_args(
    defaults: Defaults,
    *,
    categories: Any,
    mass: Any,
    board: Any,
    n_pairs: Any,
    pair_seed: Any,
    unstable_penalty: Any,
    on_unstable: Any,
    render_mode: Any,
    render_modes: tuple[str, ...],
) -> tuple[str, ...]:
    """Validate the environment's constructor arguments; return the categories.

    Raises:
        EnvConfigTypeError: An argument of the wrong type (also a ``TypeError``).
        EnvConfigError: An argument out of range (also a ``ValueError``). Both name the
            argument and the accepted values.
    """
    if not isinstance(board, str):
        raise EnvConfigTypeError(f"board must be 'box' or 'disc', got {board!r}")
    if board not in ("box", "disc"):
        raise EnvConfigError(f"board must be 'box' or 'disc', got {board!r}")
    if categories is None:
        cats = BOX_CATEGORIES if board == "box" else DISC_CATEGORIES
    else:
        if isinstance(categories, (str, bytes)) or not isinstance(categories, Iterable):
            raise EnvConfigTypeError(
                f"categories must be a list of category names (e.g. [{categories!r}]) or None, "
                f"got {categories!r}; categories: {', '.join(CATEGORIES)}"
            )
        cats = tuple(categories)
        if not cats:
            raise EnvConfigError(
                f"categories is empty; give None or a list of: {', '.join(CATEGORIES)}"
            )
        for c in cats:
            if not isinstance(c, str):
                raise EnvConfigTypeError(
                    f"categories must hold category names, got {c!r}; one of "
                    f"{', '.join(CATEGORIES)}"
                )
            if c not in CATEGORIES:
                raise EnvConfigError(
                    f"categories: unknown task category {c!r}; one of {', '.join(CATEGORIES)}"
                )
            if (c == "disc-drilling") != (board == "disc"):
                ok = DISC_CATEGORIES if board == "disc" else BOX_CATEGORIES
                raise EnvConfigError(
                    f"categories: category {c!r} does not use the {board} board "
                    f"(board={board!r} takes {', '.join(ok)})"
                )
    names = ", ".join(repr(k) for k in defaults.masses)
    if mass is not None:
        if isinstance(mass, str):
            if mass not in defaults.masses:
                raise EnvConfigError(
                    f"mass must be one of {names}, a mass in kg in (0, {MAX_MASS:g}] or None, "
                    f"got {mass!r}"
                )
        elif not _is_real(mass):
            raise EnvConfigTypeError(
                f"mass must be one of {names}, a mass in kg in (0, {MAX_MASS:g}] or None, "
                f"got {mass!r} ({type(mass).__name__})"
            )
        elif not (math.isfinite(float(mass)) and 0.0 < float(mass) <= MAX_MASS):
            raise EnvConfigError(
                f"mass must be one of {names} or a mass in kg in (0, {MAX_MASS:g}], got {mass!r}"
            )
    if not _is_int(n_pairs):
        raise EnvConfigTypeError(
            f"n_pairs must be an int >= 1, got {n_pairs!r} ({type(n_pairs).__name__})"
        )
    if n_pairs < 1:
        raise EnvConfigError(f"n_pairs must be an int >= 1, got {n_pairs}")
    if not _is_int(pair_seed):
        raise EnvConfigTypeError(
            f"pair_seed must be an int >= 0, got {pair_seed!r} ({type(pair_seed).__name__})"
        )
    if pair_seed < 0:
        raise EnvConfigError(f"pair_seed must be an int >= 0, got {pair_seed}")
    if not _is_real(unstable_penalty):
        raise EnvConfigTypeError(
            f"unstable_penalty must be a finite number >= 0, got {unstable_penalty!r} "
            f"({type(unstable_penalty).__name__})"
        )
    if not (math.isfinite(float(unstable_penalty)) and unstable_penalty >= 0):
        raise EnvConfigError(
            f"unstable_penalty must be a finite number >= 0, got {unstable_penalty!r}"
        )
    if not isinstance(on_unstable, str):
        raise EnvConfigTypeError(
            f"on_unstable must be 'continue' or 'terminate', got {on_unstable!r}"
        )
    if on_unstable not in ("continue", "terminate"):
        raise EnvConfigError(f"on_unstable must be 'continue' or 'terminate', got {on_unstable!r}")
    if render_mode is not None and render_mode not in render_modes:
        modes = " or ".join(repr(m) for m in render_modes)
        err = EnvConfigError if isinstance(render_mode, str) else EnvConfigTypeError
        raise err(f"render_mode must be None or {modes}, got {render_mode!r}")
    return cats


def _ranking_arg(name: str, value: Any, hi: int, n_candidates: int) -> int:
    """Validate ``lookahead`` or ``hindsight``: an int in [0, hi], nonzero only with candidates.

    Raises:
        EnvConfigTypeError: not an int. EnvConfigError: out of range, or without candidates.
    """
    if not _is_int(value) or not 0 <= value <= hi:
        err = EnvConfigError if _is_int(value) else EnvConfigTypeError
        raise err(f"{name} must be an int in [0, {hi}], got {value!r}")
    if value and not n_candidates:
        raise EnvConfigError(f"{name} ranks candidates; give candidates >= 1 with it")
    return int(value)


def _wrenches(task: Task) -> np.ndarray:
    """``task.wrenches()`` in one vectorised pass (same arithmetic). Shape (m, 6) [N, N·m]."""
    g = task.board.gravity_wrench(np.array(task.pose))
    if not task.forces:
        return np.zeros((0, 6))
    p = np.array([f.point for f in task.forces], dtype=float)
    f = np.array([f.force for f in task.forces], dtype=float)
    t = np.array([f.torque for f in task.forces], dtype=float)
    return np.concatenate([f, np.cross(p, f) + t], axis=1) + g


def encode_force(force: Force | None) -> np.ndarray:
    """The ``force`` observation: [point (3) m, force (3) N, torque (3) N·m], object frame.

    Returns zeros for None (after the last force). Shape (9,) float32, clipped to the
    observation bounds.
    """
    if force is None:
        return np.zeros(9, dtype=np.float32)
    v = np.concatenate([force.point, force.force, force.torque]).astype(np.float64)
    lim = np.repeat([_POINT_LIM, _FORCE_LIM, _TORQUE_LIM], 3)
    return np.clip(v, -lim, lim).astype(np.float32)


def encode_board(board: Board) -> np.ndarray:
    """The ``board`` observation: [is_disc, size_0, size_1, mass] (m, m, kg). Shape (4,) float32.

    A box gives (x, y) sizes, a disc (radius, thickness).
    """
    return np.array(
        [float(board.shape == "disc"), board.size[0], board.size[1], board.mass], dtype=np.float32
    )


class BaxterForceSequenceEnv(gym.Env):
    """A bimanual Baxter holds a board while forces are applied to it one at a time.

    One episode is one task: the forces of the task are revealed in
    order, and at each step the agent chooses the grasp pair that must resist
    the force just revealed (together with the board's weight). Keeping the
    current pair is one of the choices. The step checks the choice with the
    planner's exact LP stability test (Eq. 1) at the task's object pose.

    **Grasp slots.** A slot is a grasp candidate of the board (edge point ×
    flip × approach yaw, ``forceplan.planner.model.grasps.GraspSet``; 216 for the default
    0.60 × 0.40 m box). At the task pose a slot maps to the first IK solution
    of the arm. The actions are a fixed list of ``n_pairs`` compatible
    reachable (left slot, right slot) pairs at the reference pose, drawn once
    with ``pair_seed`` (``env.unwrapped.pair_slots``).

    **Action space** ``Discrete(n_pairs)``:

    ========  =====================================================================
    action    meaning
    ========  =====================================================================
    ``j``     hold the board with the slot pair ``pair_slots[j] = (left, right)``
    ========  =====================================================================

    **Observation space** ``Dict``:

    ============  =======================  ===============================================
    key           space                    content
    ============  =======================  ===============================================
    ``force``     Box(-lim, lim, (9,))     revealed force: point (m), force (N),
                                           torque (N·m), object frame; zeros when done
    ``grasps``    Box(-2, 2, (2, 6))       per gripper (left, right): [held, x, y,
                                           approach x, approach y, flip] of its slot
    ``slots``     MultiDiscrete([S+1]*2)   current (left, right) slot; S = no grasp yet
    ``progress``  Box(0, 1, (2,))          [forces done / forces, forces / 64]
    ``board``     Box(0, 100, (4,))        [is_disc, size_0, size_1, mass] (m, kg)
    ``candidates``  Box(0, 1, (K, C))      v1-v3: the features of the K candidates
                                           (C = 7 in v1, 9 in v2, 10 in v3)
    ============  =======================  ===============================================

    **Candidates (v1).** With ``candidates=K`` (``-v1``: K = 16) the action is an index into
    a short list the environment ranks at every step: the stable reachable pairs for the
    revealed force, ordered by gripper moves from the held grasps (fewest first), then by
    robustness (``drill_share + cut_share``, most first), then by pair id. Action ``k``
    takes candidate ``k`` (``env.unwrapped.candidate_pairs`` holds their pair ids; -1 past
    the end); an empty slot is refused like an unstable pair. Action 0 is therefore
    "greedy, with robust tie-breaks"; a learner improves on it by trading a dearer move
    now for a pair that will hold through more of the forces to come. The mask
    (:meth:`action_masks`) marks the filled candidates. Each candidate's row of the
    ``candidates`` observation:

    ===============  ==============================================================
    column           meaning
    ===============  ==============================================================
    ``valid``        1 where the slot holds a candidate (the mask)
    ``keeps_left``   1 if its left slot is the one held now
    ``keeps_right``  1 if its right slot is the one held now
    ``move_cost``    gripper moves of choosing it now, / 2 (0 for the first choice)
    ``drill_share``  share of the board's probe drill points it resists
    ``cut_share``    share of the board's probe cuts (points x 8 directions) it resists
    ``near_share``   share of the probe forces within 10 cm of the revealed force's
                     point it resists (the forces of a tick or a circle come in order)
    ===============  ==============================================================

    The probe shares are computed once per board and pose over a fixed probe set of the
    board (:mod:`forceplan.envs.features`), never from the episode's own forces.

    **Lookahead (v2).** With ``lookahead=h`` (``-v2``: h = 8) the environment also
    extrapolates the path the revealed forces follow (a row of drill holes, a cut moving
    along its force, a circle; :mod:`forceplan.envs.lookahead`, from the revealed forces
    only) up to h forces ahead, and ranks the candidates by gripper moves, then by how
    far along that predicted path they hold, then by the share of probe forces of the
    revealed force's kind they resist. Two columns are added:

    ===============  ==============================================================
    ``kind_share``   ``drill_share`` for a drill, ``cut_share`` for a cut
    ``path_run``     predicted path forces resisted before the first failure, / h
                     (0 for every candidate where the forces follow no path)
    ===============  ==============================================================

    The verdicts on predicted forces are the environment's own (like the probe
    verdicts) and do not count in ``info["checks"]``.

    **Hindsight (v3).** With ``hindsight=N`` (``-v3``: N = 32) the environment also
    estimates, for every candidate, the gripper moves from now to the task's end over
    sampled futures (:mod:`forceplan.envs.hindsight`): each future is the predicted path
    (as far as it goes, not only h forces) followed by the rest of a training-split task with as many forces and the same force
    kinds so far (N such pool tasks per category, from fixed seeds); the moves to come
    over each future are solved exactly and averaged. The candidates are ranked by that
    estimate (fewest first), then as in v2, so candidate 0 is the hindsight-optimisation
    choice (keeping a pair that still holds is never ranked below another). One column is
    added:

    ==================  ===========================================================
    ``expected_moves``  moves now + mean fewest moves to come, / (2 x forces left,
                        this one included), in [0, 1]
    ==================  ===========================================================

    The futures never contain the episode's own forces still to come, and their verdicts
    do not count in ``info["checks"]``.

    **Starting state.** ``reset`` draws a category (uniformly from ``categories``) and a
    task seed, generates the task (:func:`forceplan.planner.taskgen.generate_task`) at
    the configs' object pose, and reveals its first force; no grasp is held yet, so the
    first choice costs no gripper move.

    **Splits.** ``reset(options={"split": "test"})`` plays the test split: task ``k``
    of a category is generated from seed ``TEST_SEED_START + k`` (1,000,000,000 + k,
    k < 10,000; ``options["task_index"]`` picks ``k``, else it is drawn). The default
    ``"train"`` split draws task seeds below 1,000,000,000 only, so no test task is
    trained on. ``info["task_seed"]`` names the task.

    **Reward.** Minus the gripper moves of the step (0, 1 or 2; each gripper
    whose slot changes counts one, the first choice is free). An unstable or
    unreachable choice gives ``-unstable_penalty`` (default -5): the choice is
    refused, the grasps stay as they were, the force counts as failed
    (``info["failed_choices"]``) and, with ``on_unstable="continue"`` (default)
    the episode goes on with the next force; with ``"terminate"`` it ends.

    **Episode end.** ``terminated`` after the last force (or the first failure
    with ``on_unstable="terminate"``); never truncated (the length is the
    task's number of forces).

    **Baselines.** At the episode's end, ``info["baseline"] = {"greedy": int,
    "min_regrasp": int}``: the gripper moves of greedy and of the exact min-regrasp over
    the same task and the same pairs (:mod:`forceplan.envs.baselines`), and
    ``info["score"]``, the agent's moves normalised to 0 = greedy, 1 = min-regrasp
    (:func:`forceplan.envs.baselines.normalised_score`; a refused choice where a stable
    pair existed counts as 2 moves). ``info["avoidable_failures"]`` counts those.

    **Info.** ``verdict`` (stable | unstable | unreachable), ``moves`` (this
    step), ``gripper_moves`` and ``failed_choices`` (episode totals),
    ``checks`` (Eq. 1 verdicts computed since the previous step, the mask's
    included), ``total_checks``, ``force_index``, ``pair`` (the chosen slots),
    ``category``.

    :meth:`action_masks` gives the stable choices for the revealed force, for
    ``MaskablePPO``. At the first mask of an episode the environment checks every
    pair against every force of the task in one batched check with the exact
    check's verdicts (``forceplan.envs.slots.EnvStabilityTable``: the pairs' precomputed
    stable polytopes within the board's drilling and cutting wrench families,
    ``forceplan.envs.polytopes``, the exact stages for the rest); without masks a step checks
    its one pair.
    ``checks`` counts what an online agent asks for either way.

    Args:
        categories: Task categories reset draws from (uniformly) when no task is given:
            a non-empty list or tuple of names of the board's categories, or None for
            all of them.
        mass: ``light``, ``heavy`` (the configs' names), kg in (0, 100], or None for the
            configs' default.
        board: ``box`` or ``disc`` (the slots belong to one board geometry).
        n_pairs: Number of slot pairs (actions), an int >= 1.
        pair_seed: Seed of the draw of the slot pairs, an int >= 0.
        unstable_penalty: Reward penalty of a failed choice, a finite number >= 0.
        on_unstable: ``continue`` or ``terminate`` after a failed choice.
        render_mode: None or ``rgb_array``.
        candidates: 0 (v0): the action is a pair id; K >= 1 (``-v1``, ``-v2``: 16): the
            action is one of K ranked candidates, with the ``candidates`` observation.
        lookahead: 0 (v0, v1), or h in [1, 64] (``-v2``, ``-v3``: 8; needs ``candidates``):
            rank and describe the candidates with the predicted path of h forces.
        hindsight: 0 (v0-v2), or N in [1, 1000] (``-v3``: 32; needs ``candidates``): rank
            and describe the candidates by their expected moves over sampled futures, N
            pool tasks per category.

    **Version history.**

    * v3: the candidates are ranked by their expected gripper moves over sampled futures
      (``hindsight=32``) and described by one more column, ``expected_moves``
      (``candidates`` is (16, 10)). Everything else as in v2.
    * v2: the candidates are ranked with the revealed forces' predicted path
      (``lookahead=8``) and described by two more columns, ``kind_share`` and
      ``path_run`` (``candidates`` is (16, 9)). Everything else as in v1.

    * v1: ranked candidates as actions (``Discrete(16)``) and the ``candidates``
      observation; the ``split`` and ``task_index`` reset options; the baselines and
      score in the last step's info. Task draws go through a task seed
      (``info["task_seed"]``).
    * v0: the first version: a pair id as the action, no ``candidates`` observation
      (the split, task seeds and baselines are offered too, as additions to its
      options and info).

    Raises:
        EnvConfigError: (a ``ValueError``) an argument out of range, or
            ``EnvConfigTypeError`` (also a ``TypeError``) one of the wrong type; the
            message names the argument and what it accepts.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        categories: tuple[str, ...] | list[str] | None = None,
        mass: str | float | None = None,
        board: str = "box",
        n_pairs: int = 256,
        pair_seed: int = 0,
        unstable_penalty: float = 5.0,
        on_unstable: str = "continue",
        render_mode: str | None = None,
        candidates: int = 0,
        lookahead: int = 0,
        hindsight: int = 0,
    ) -> None:
        self.defaults = load_defaults()
        cats = _check_args(
            self.defaults,
            categories=categories,
            mass=mass,
            board=board,
            n_pairs=n_pairs,
            pair_seed=pair_seed,
            unstable_penalty=unstable_penalty,
            on_unstable=on_unstable,
            render_mode=render_mode,
            render_modes=tuple(self.metadata["render_modes"]),
        )
        self.categories = cats
        self.mass = mass
        self.unstable_penalty = float(unstable_penalty)
        self.on_unstable = on_unstable
        self.render_mode = render_mode
        self._board0 = self.defaults.board(board, mass)
        self.space: SlotSpace = slot_space(
            self._board0, tuple(self.defaults.pose), int(n_pairs), int(pair_seed)
        )
        self.pair_slots = self.space.pair_slots
        S = self.space.n_slots
        self.n_slots = S
        self.action_space = spaces.Discrete(self.space.n_pairs)
        flim = np.repeat([_POINT_LIM, _FORCE_LIM, _TORQUE_LIM], 3).astype(np.float32)
        self.observation_space = spaces.Dict(
            {
                "force": spaces.Box(-flim, flim, dtype=np.float32),
                "grasps": spaces.Box(-2.0, 2.0, (2, 6), dtype=np.float32),
                "slots": spaces.MultiDiscrete([S + 1, S + 1]),
                "progress": spaces.Box(0.0, 1.0, (2,), dtype=np.float32),
                "board": spaces.Box(0.0, 100.0, (4,), dtype=np.float32),
            }
        )
        if not _is_int(candidates) or not 0 <= candidates <= self.space.n_pairs:
            err = EnvConfigError if _is_int(candidates) else EnvConfigTypeError
            raise err(
                f"candidates must be an int in [0, n_pairs={self.space.n_pairs}], got "
                f"{candidates!r}"
            )
        self.n_candidates = int(candidates)
        self.lookahead = _ranking_arg("lookahead", lookahead, MAX_FORCES, self.n_candidates)
        self.hindsight = _ranking_arg("hindsight", hindsight, MAX_POOL, self.n_candidates)
        self.candidate_features = (
            CANDIDATE_FEATURES
            + (LOOKAHEAD_FEATURES if lookahead else ())
            + (HINDSIGHT_FEATURES if hindsight else ())
        )
        self._groups = SlotGroups.of(self.pair_slots) if hindsight else None
        self._pool: list[Task] | None = None
        self._pool_kinds: list[tuple[str, ...]] = []  # per pool task, its force kinds in order
        self._pool_verdicts: dict[tuple, list[np.ndarray]] = {}
        self.candidate_pairs = np.full(self.n_candidates, -1, dtype=np.int64)
        if self.n_candidates:
            self.action_space = spaces.Discrete(self.n_candidates)
            self.observation_space = spaces.Dict(
                {
                    **self.observation_space.spaces,
                    "candidates": spaces.Box(
                        0.0,
                        1.0,
                        (self.n_candidates, len(self.candidate_features)),
                        dtype=np.float32,
                    ),
                }
            )
        self._task: Task | None = None
        self._table: PoseTable | None = None
        self._probes: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._renderer = None

    # ------------------------------------------------------------------ episode
    def _draw_task(self, category: str | None, split: str, index: int | None) -> Task:
        if category is None:
            category = self.categories[int(self.np_random.integers(len(self.categories)))]
        if split == "test":
            k = int(self.np_random.integers(TEST_SIZE)) if index is None else index
            seed = TEST_SEED_START + k
        else:
            seed = int(self.np_random.integers(TEST_SEED_START))
        self._task_seed = seed
        rng = np.random.default_rng(seed)
        return generate_task(
            category, rng, self.defaults, mass=self.mass, name=f"{category}-{seed}"
        )

    def _check_split(self, options: Mapping) -> tuple[str, int | None]:
        """Validate the ``split`` and ``task_index`` reset options."""
        split = options.get("split", "train")
        if not isinstance(split, str):
            raise EnvConfigTypeError(f"reset option split must be 'train' or 'test', got {split!r}")
        if split not in SPLITS:
            raise EnvConfigError(f"reset option split must be 'train' or 'test', got {split!r}")
        index = options.get("task_index")
        if index is not None:
            if not _is_int(index):
                raise EnvConfigTypeError(
                    f"reset option task_index must be an int in [0, {TEST_SIZE}), got {index!r}"
                )
            if split != "test":
                raise EnvConfigError(
                    "reset option task_index picks a test task; give it with split='test'"
                )
            if not 0 <= index < TEST_SIZE:
                raise EnvConfigError(
                    f"reset option task_index must be in [0, {TEST_SIZE}), got {index}"
                )
            index = int(index)
        return split, index

    def _check_options(self, options: Any) -> tuple[Task | None, str | None]:
        """Validate ``reset(options=...)``: (the task to play or None, the category or None)."""
        self._split, self._index = "train", None
        if options is None:
            return None, None
        if not isinstance(options, Mapping):
            raise EnvConfigTypeError(
                f"reset options must be a mapping with keys 'task', 'category', 'split' or "
                f"'task_index', got {type(options).__name__}"
            )
        bad = sorted(str(k) for k in set(options) - {"task", "category", "split", "task_index"})
        if bad:
            raise EnvConfigError(
                f"unknown reset option {bad[0]!r}; the options are 'task', 'category', "
                "'split' and 'task_index'"
            )
        task = options.get("task")
        category = options.get("category")
        self._split, self._index = self._check_split(options)
        if task is not None and category is not None:
            raise EnvConfigError(
                "reset options 'task' and 'category' exclude each other (a category draws a task)"
            )
        if task is not None and ("split" in options or "task_index" in options):
            raise EnvConfigError(
                "reset option 'task' plays the task given; 'split' and 'task_index' draw one"
            )
        if category is not None:
            if not isinstance(category, str):
                raise EnvConfigTypeError(
                    f"reset option category must be a category name, got {category!r}; "
                    f"one of {list(self.categories)}"
                )
            if category not in self.categories:
                raise EnvConfigError(
                    f"reset option category {category!r} is not one of this "
                    f"environment's categories {list(self.categories)}"
                )
            return None, category
        if task is None:
            return None, None
        if isinstance(task, Mapping):
            try:
                task = task_from_dict(
                    dict(task), "<reset options task>", default_board=self._board0
                )
            except TaskFileError as e:
                raise EnvConfigError(f"reset option task: {e}") from e
        elif not isinstance(task, Task):
            raise EnvConfigTypeError(
                f"reset option task must be a forceplan.planner.task.Task or a task mapping, got "
                f"{type(task).__name__}"
            )
        b = task.board
        if b.shape != self._board0.shape or tuple(b.size) != tuple(self._board0.size):
            raise EnvConfigError(
                f"reset option task: board {b.shape} {list(b.size)} m differs from this "
                f"environment's {self._board0.shape} {list(self._board0.size)} m (its grasp slots)"
            )
        if not (math.isfinite(b.mass) and 0.0 < b.mass <= MAX_MASS):
            raise EnvConfigError(
                f"reset option task: board mass must be in (0, {MAX_MASS:g}] kg, got {b.mass!r}"
            )
        if not 1 <= len(task.forces) <= MAX_FORCES:
            raise EnvConfigError(
                f"reset option task: has {len(task.forces)} forces, 1 to {MAX_FORCES} are accepted"
            )
        return task, None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a task.

        Args:
            seed: Seeds ``self.np_random`` (the only randomness).
            options: ``task``: a :class:`forceplan.planner.task.Task` or a task mapping to
                play (the environment's board geometry, 1 to 64 forces, mass in (0, 100] kg);
                ``category``: the category to draw from (one of the environment's
                ``categories``), instead of ``task``; ``split``: ``train`` (default) or
                ``test``; ``task_index``: with ``split="test"``, the test task ``k`` in
                [0, 10,000) (else drawn).

        Raises:
            EnvConfigError: (a ``ValueError``) an unknown option or a bad value, or
                ``EnvConfigTypeError`` (also a ``TypeError``) a value of the wrong type;
                the message names the option.
        """
        task, category = self._check_options(options)
        super().reset(seed=seed)
        self._task_seed: int | None = None
        if task is None:
            task = self._draw_task(category, self._split, self._index)
        self._task = task
        self._table = self.space.at_pose(task.pose)
        self._wrenches = _wrenches(task)
        self._families = board_families(
            task.board.gravity_wrench(np.array(task.pose)), task.board.thickness / 2
        )
        m = len(task.forces)
        # verdicts: one pair at a time while no mask is asked for; at the first mask of the
        # episode, every pair against every force in one batched exact check (the agent
        # sees none of it: info["checks"] counts the verdicts an online agent asks for,
        # a mask = every reachable pair, a step = one)
        self._S: np.ndarray | None = None
        self._col_counted = np.zeros(m, dtype=bool)
        self._known: list[dict[int, bool]] = [{} for _ in range(m)]
        self._i = 0
        self._cur: tuple[int, int] | None = None  # current slot pair
        self._moves = 0
        self._failed = 0
        self._checks_total = 0
        self._checks_pending = 0
        self._last_force: int | None = None
        self._avoidable = 0
        self._predicted_at: tuple[int, np.ndarray] | None = None
        return self._obs(), {
            "task_seed": self._task_seed,
            "split": self._split if self._task_seed is not None else None,
            "category": task.category,
            "forces": m,
            "pairs": self.space.n_pairs,
            "reachable_pairs": self._table.n_reachable,
        }

    def _all(self) -> np.ndarray:
        if self._S is None:
            assert self._table is not None
            self._S = self._table.columns(self._wrenches, self._families)
        return self._S

    def _column(self, i: int) -> np.ndarray:
        S = self._all()
        if not self._col_counted[i]:
            assert self._table is not None
            self._col_counted[i] = True
            n = self._table.n_reachable - sum(1 for j in self._known[i] if self._table.reachable[j])
            self._checks_total += n
            self._checks_pending += n
        return S[:, i]

    def _verdict(self, i: int, j: int) -> bool:
        known = self._known[i]
        if j in known:
            return known[j]
        if self._col_counted[i]:
            assert self._S is not None
            return bool(self._S[j, i])
        assert self._table is not None
        v = bool(self._S[j, i]) if self._S is not None else self._table.single(j, self._wrenches[i])
        known[j] = v
        if self._table.reachable[j]:
            self._checks_total += 1
            self._checks_pending += 1
        return v

    def action_masks(self) -> np.ndarray:
        """Stable choices for the revealed force. Shape (n_pairs,) bool, or (K,) with K
        candidates (the filled ones).

        All True once the episode is over (no force to resist), and, with candidates, where
        no pair resists the force (every choice is refused there).
        """
        if self._task is None:
            raise EnvConfigError("call reset() before action_masks()")
        if self.n_candidates:
            if self._i >= len(self._task.forces) or self.candidate_pairs[0] < 0:
                return np.ones(self.n_candidates, dtype=bool)  # nothing to choose: any is refused
            return self.candidate_pairs >= 0
        if self._i >= len(self._task.forces):
            return np.ones(self.space.n_pairs, dtype=bool)
        return self._column(self._i).copy()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._task is None:
            raise EnvConfigError("call reset() before step()")
        m = len(self._task.forces)
        if self._i >= m:
            raise EnvConfigError("step() after the episode ended; call reset()")
        if not self.action_space.contains(action):
            raise EnvConfigError(f"action {action!r} is not in {self.action_space}")
        j = int(action)
        i = self._i
        assert self._table is not None
        if self.n_candidates:
            j = int(self.candidate_pairs[j])
        pair = (-1, -1) if j < 0 else (int(self.pair_slots[j, 0]), int(self.pair_slots[j, 1]))
        if j < 0:
            verdict = "no_candidate"
        elif not self._table.reachable[j]:
            verdict = "unreachable"
        else:
            verdict = "stable" if self._verdict(i, j) else "unstable"
        moves = 0
        if verdict == "stable":
            if self._cur is not None:
                moves = int(pair[0] != self._cur[0]) + int(pair[1] != self._cur[1])
            self._cur = pair
            reward = -float(moves)
            self._moves += moves
        else:
            self._failed += 1
            if self._all()[:, i].any():
                self._avoidable += 1
            reward = -self.unstable_penalty
        self._last_force = i
        self._i += 1
        terminated = self._i >= m or (verdict != "stable" and self.on_unstable == "terminate")
        if terminated:
            self._i = m
        checks = self._checks_pending
        self._checks_pending = 0
        info = {
            "verdict": verdict,
            "moves": moves,
            "gripper_moves": self._moves,
            "failed_choices": self._failed,
            "checks": checks,
            "total_checks": self._checks_total,
            "force_index": i,
            "pair": pair,
            "category": self._task.category,
        }
        if terminated:
            b = self.baselines()
            info["baseline"] = b.as_info()
            info["score"] = normalised_score(self._moves, self._avoidable, b)
            info["avoidable_failures"] = self._avoidable
            info["task_seed"] = self._task_seed
        return self._obs(), reward, terminated, False, info

    def baselines(self) -> Baselines:
        """Greedy's and min-regrasp's gripper moves on this episode's task and pairs.

        Computed from the environment's own verdicts; they do not count as the agent's
        checks. Greedy's ties are broken with a generator seeded by the task seed (or 0
        for a task given in the options).
        """
        if self._task is None:
            raise EnvConfigError("call reset() before baselines()")
        assert self._table is not None
        seed = 0 if self._task_seed is None else self._task_seed
        return baselines(self._all(), self.pair_slots, self._table.reachable, seed)

    # -------------------------------------------------------------- observation
    def _obs(self) -> dict[str, np.ndarray]:
        assert self._task is not None
        t = self._task
        m = len(t.forces)
        S = self.n_slots
        force = t.forces[self._i] if self._i < m else None
        grasps = np.zeros((2, 6), dtype=np.float32)
        slots = np.array([S, S], dtype=np.int64)
        if self._cur is not None:
            for k in range(2):
                s = self._cur[k]
                slots[k] = s
                grasps[k, 0] = 1.0
                grasps[k, 1:] = self.space.slot_features[s]
        obs = {
            "force": encode_force(force),
            "grasps": grasps,
            "slots": slots,
            "progress": np.array([self._i / m, m / MAX_FORCES], dtype=np.float32),
            "board": encode_board(t.board),
        }
        if self.n_candidates:
            obs["candidates"] = self._candidates()
        return obs

    def _probe_verdicts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The probe forces at the task's board and pose, once per board and pose.

        Returns:
            (verdicts (P, n) bool of every pair against every probe, probe points (n, 2) [m],
            is_drill (n,) bool).
        """
        assert self._task is not None and self._table is not None
        b = self._task.board
        key = (b.shape, tuple(b.size), b.mass, tuple(self._task.pose))
        out = self._probes.get(key)
        if out is None:
            drills, cuts = probe_forces(b, self.defaults)
            forces = drills + cuts
            g = b.gravity_wrench(np.array(self._task.pose))
            V = self._table.columns(force_wrenches(forces, g))
            pts = np.array([f.point[:2] for f in forces])
            is_drill = np.arange(len(forces)) < len(drills)
            out = self._probes[key] = (V, pts, is_drill)
        return out

    def _candidates(self) -> np.ndarray:
        """Rank the candidates for the revealed force (sets ``candidate_pairs``) and return
        their features, ``candidate_features`` per row. Shape (K, 7), or (K, 9) with
        ``lookahead``, float32."""
        assert self._task is not None and self._table is not None
        K = self.n_candidates
        f = np.zeros((K, len(self.candidate_features)), dtype=np.float32)
        self.candidate_pairs = np.full(K, -1, dtype=np.int64)
        if self._i >= len(self._task.forces):
            return f
        V, pts, is_drill = self._probe_verdicts()
        stable = np.flatnonzero(self._column(self._i))
        if stable.size == 0:
            return f
        slots = self.pair_slots[stable]
        keep = np.zeros((stable.size, 2), dtype=np.float32)
        if self._cur is not None:
            keep[:, 0] = slots[:, 0] == self._cur[0]
            keep[:, 1] = slots[:, 1] == self._cur[1]
        cost = (2.0 - keep.sum(axis=1)) if self._cur is not None else np.zeros(stable.size)
        drill = V[stable][:, is_drill].mean(axis=1) if is_drill.any() else np.zeros(stable.size)
        cut = V[stable][:, ~is_drill].mean(axis=1) if (~is_drill).any() else np.zeros(stable.size)
        force = self._task.forces[self._i]
        p = np.array(force.point[:2])
        near = np.linalg.norm(pts - p, axis=1) <= NEAR_RADIUS
        near_share = V[stable][:, near].mean(axis=1) if near.any() else np.zeros(stable.size)
        kind = {"drill": drill, "cut": cut}.get(force.kind, (drill + cut) / 2)
        run = self._path_run(stable) if self.lookahead else np.zeros(stable.size)
        if self.hindsight:
            q = self._expected_moves(stable, cost)
            order = np.lexsort((stable, -kind, -run, cost, q))[:K]
        elif self.lookahead:
            order = np.lexsort((stable, -kind, -run, cost))[:K]
        else:
            order = np.lexsort((stable, -(drill + cut), cost))[:K]
        n = order.size
        self.candidate_pairs[:n] = stable[order]
        f[:n, 0] = 1.0
        f[:n, 1:3] = keep[order]
        f[:n, 3] = cost[order] / 2.0
        f[:n, 4] = drill[order]
        f[:n, 5] = cut[order]
        f[:n, 6] = near_share[order]
        if self.lookahead:
            f[:n, 7] = kind[order]
            f[:n, 8] = run[order]
        if self.hindsight:
            # Q <= 2 moves now + 2 per force to come, so the column lies in [0, 1]
            f[:n, -1] = q[order] / (2.0 * (len(self._task.forces) - self._i))
        return f

    def _path_run(self, pairs: np.ndarray) -> np.ndarray:
        """Share of the predicted path forces each pair resists before its first failure.

        The prediction (:func:`forceplan.envs.lookahead.extrapolate_forces`) uses the
        revealed forces only. Shape (len(pairs),) in [0, 1]: consecutive predicted forces
        resisted / ``lookahead``; 0 everywhere when the forces follow no path.
        """
        Vp = self._predicted()[pairs, : self.lookahead]
        if Vp.shape[1] == 0:
            return np.zeros(pairs.size)
        return np.cumprod(Vp, axis=1).sum(axis=1) / self.lookahead

    def _predicted(self) -> np.ndarray:
        """Verdicts of every pair against the revealed forces' predicted path (once per force).

        The path is predicted ``lookahead`` forces ahead, and with ``hindsight`` as far as
        the task's forces go (the sampled futures follow it to its end; ``path_run`` reads
        its first ``lookahead``). Shape (P, L) bool (0 columns where the forces follow no
        path).
        """
        assert self._task is not None and self._table is not None
        if self._predicted_at is not None and self._predicted_at[0] == self._i:
            return self._predicted_at[1]
        t = self._task
        h = self.lookahead
        if self.hindsight:
            h = max(h, len(t.forces) - self._i - 1)
        pred = extrapolate_forces(t.forces[: self._i + 1], t.board, h)
        if pred:
            g = t.board.gravity_wrench(np.array(t.pose))
            Vp = self._table.columns(force_wrenches(pred, g), self._families)
        else:
            Vp = np.zeros((self.space.n_pairs, 0), dtype=bool)
        self._predicted_at = (self._i, Vp)
        return Vp

    def _pool_columns(self) -> list[np.ndarray]:
        """Verdicts of every pair against each pool task's forces, once per board and pose.

        The pool (:func:`forceplan.envs.hindsight.pool_tasks`): ``hindsight`` training-split
        tasks of each of the environment's categories. Returns one (P, m_t) bool per task.
        """
        assert self._task is not None and self._table is not None
        if self._pool is None:
            self._pool = pool_tasks(self.categories, self.hindsight, self.defaults, self.mass)
            self._pool_kinds = [tuple(f.kind for f in p.forces) for p in self._pool]
        b = self._task.board
        key = (b.shape, tuple(b.size), b.mass, tuple(self._task.pose))
        out = self._pool_verdicts.get(key)
        if out is None:
            g = b.gravity_wrench(np.array(self._task.pose))
            forces = [f for t in self._pool for f in t.forces]
            V = self._table.columns(force_wrenches(forces, g), self._families)
            ends = np.cumsum([len(t.forces) for t in self._pool])[:-1]
            out = self._pool_verdicts[key] = np.split(V, ends, axis=1)
        return out

    def _futures(self) -> np.ndarray | None:
        """Verdicts of every pair against the sampled futures of the revealed force.

        A future is the predicted path, then the rest of a pool task with as many forces as
        this task and the same kinds revealed so far (:mod:`forceplan.envs.hindsight`).
        Shape (N, P, n) bool with n the forces still to come, or None when none is to come
        (or no pool task matches and no path is predicted).
        """
        assert self._task is not None
        t = self._task
        m, i = len(t.forces), self._i
        rem = m - i - 1
        if rem <= 0:
            return None
        Vp = (
            self._predicted()[:, :rem]
            if self.lookahead
            else np.zeros((self.space.n_pairs, 0), bool)
        )
        L = Vp.shape[1]
        if L == rem:
            return Vp[None]
        cols = self._pool_columns()
        kinds = tuple(f.kind for f in t.forces[: i + 1])
        rest = [
            V[:, i + 1 + L :]
            for pk, V in zip(self._pool_kinds, cols, strict=True)
            if len(pk) == m and pk[: i + 1] == kinds
        ]
        if not rest:
            return Vp[None] if L else None
        return np.stack([np.concatenate([Vp, r], axis=1) for r in rest])

    def _expected_moves(self, stable: np.ndarray, cost: np.ndarray) -> np.ndarray:
        """Q of each stable pair (:func:`forceplan.envs.hindsight.expected_moves`). Shape (c,)."""
        assert self._table is not None and self._groups is not None
        return expected_moves(stable, cost, self._futures(), self._groups, self._table.reachable)

    # ------------------------------------------------------------------ helpers
    @property
    def task(self) -> Task | None:
        """The task of the current episode."""
        return self._task

    @property
    def force_index(self) -> int:
        """Index of the revealed force (== number of forces once done)."""
        return self._i

    @property
    def current_pair(self) -> tuple[int, int] | None:
        """The (left, right) slots held, or None before the first choice."""
        return self._cur

    def stability_matrix(self) -> np.ndarray:
        """Verdicts of every pair against every force of the task (for offline baselines).

        Counts as checks. Shape (n_pairs, m) bool.
        """
        if self._task is None:
            raise EnvConfigError("call reset() before stability_matrix()")
        assert self._table is not None
        pending = self._checks_pending
        for i in range(len(self._task.forces)):
            self._column(i)
        self._checks_pending = pending
        return self._all().copy()

    # ------------------------------------------------------------------ render
    def render(self) -> np.ndarray | None:
        """The MuJoCo scene (``rgb_array``): robot at the held slots, board, grasps, the revealed force.

        Uses ``forceplan.envs.scene.render_rgb(state)`` when the MuJoCo scene provides it, else
        matplotlib. Returns an (H, W, 3) uint8 array, or None without a render mode.
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; use render_mode='rgb_array'")
            return None
        if self._task is None:
            raise EnvConfigError("call reset() before render()")
        from forceplan.envs.render import render_state, scene_renderer

        b = self._task.board
        key = (b.shape, tuple(b.size))
        if self._renderer is None or self._renderer[0] != key:
            self.close()
            self._renderer = (key, scene_renderer(b))
        return render_state(self.render_state(), renderer=self._renderer[1])

    def close(self) -> None:
        """Release the renderer's OpenGL context (the environment stays usable)."""
        if self._renderer is not None and self._renderer[1] is not None:
            self._renderer[1].close()
        self._renderer = None
        super().close()

    def __getstate__(self) -> dict[str, Any]:
        """Pickle without the renderer (an OpenGL context); it is reopened on render."""
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d

    def render_state(self) -> dict[str, Any]:
        """What a picture shows: task, slots held (object-frame poses), the revealed force."""
        assert self._task is not None
        g = self.space.grasps
        held = {}
        for k, arm in enumerate(("left", "right")):
            held[arm] = None if self._cur is None else g.grasps[self._cur[k]]
        i = self._i if self._i < len(self._task.forces) else self._last_force
        joints: dict[str, float] = {}
        if self._cur is not None and self._table is not None:
            from forceplan.planner.model.robot import ARM_JOINTS

            for k, arm in enumerate(("left", "right")):
                states = self._table.reach.by_grasp[arm].get(int(self._cur[k]))
                if states:
                    q = self._table.reach.states[arm][states[0]].q
                    joints.update(zip(ARM_JOINTS[arm], (float(x) for x in q), strict=True))
        return {
            "task": self._task,
            "grasps": held,
            "force_index": i,
            "slot_points": g.points,
            "pose": self._task.pose,
            "joint_positions": joints,
        }
