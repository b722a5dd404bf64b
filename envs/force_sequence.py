"""``forceplan/BaxterForceSequence-v0``: choose a grasp pair for each revealed force.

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
VERDICTS = ("stable", "unstable", "unreachable")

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
    ============  =======================  ===============================================

    **Reward.** Minus the gripper moves of the step (0, 1 or 2; each gripper
    whose slot changes counts one, the first choice is free). An unstable or
    unreachable choice gives ``-unstable_penalty`` (default -5): the choice is
    refused, the grasps stay as they were, the force counts as failed
    (``info["failed_choices"]``) and, with ``on_unstable="continue"`` (default)
    the episode goes on with the next force; with ``"terminate"`` it ends.

    **Episode end.** ``terminated`` after the last force (or the first failure
    with ``on_unstable="terminate"``); never truncated (the length is the
    task's number of forces).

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
        self._task: Task | None = None
        self._table: PoseTable | None = None

    # ------------------------------------------------------------------ episode
    def _draw_task(self, category: str | None) -> Task:
        if category is None:
            category = self.categories[int(self.np_random.integers(len(self.categories)))]
        elif category not in self.categories:
            raise EnvConfigError(
                f"reset option category {category!r} is not one of this "
                f"environment's categories {list(self.categories)}"
            )
        return generate_task(category, self.np_random, self.defaults, mass=self.mass, name=category)

    def _check_options(self, options: Any) -> tuple[Task | None, str | None]:
        """Validate ``reset(options=...)``: (the task to play or None, the category or None)."""
        if options is None:
            return None, None
        if not isinstance(options, Mapping):
            raise EnvConfigTypeError(
                f"reset options must be a mapping with keys 'task' or 'category', got "
                f"{type(options).__name__}"
            )
        bad = sorted(str(k) for k in set(options) - {"task", "category"})
        if bad:
            raise EnvConfigError(
                f"unknown reset option {bad[0]!r}; the options are 'task' and 'category'"
            )
        task = options.get("task")
        category = options.get("category")
        if task is not None and category is not None:
            raise EnvConfigError(
                "reset options 'task' and 'category' exclude each other (a category draws a task)"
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
                ``categories``), instead of ``task``.

        Raises:
            EnvConfigError: (a ``ValueError``) an unknown option or a bad value, or
                ``EnvConfigTypeError`` (also a ``TypeError``) a value of the wrong type;
                the message names the option.
        """
        task, category = self._check_options(options)
        super().reset(seed=seed)
        if task is None:
            task = self._draw_task(category)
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
        return self._obs(), {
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
        """Stable choices for the revealed force. Shape (n_pairs,) bool.

        All True once the episode is over (no force to resist).
        """
        if self._task is None:
            raise EnvConfigError("call reset() before action_masks()")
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
        pair = (int(self.pair_slots[j, 0]), int(self.pair_slots[j, 1]))
        if not self._table.reachable[j]:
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
        return self._obs(), reward, terminated, False, info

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
        return {
            "force": encode_force(force),
            "grasps": grasps,
            "slots": slots,
            "progress": np.array([self._i / m, m / MAX_FORCES], dtype=np.float32),
            "board": encode_board(t.board),
        }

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
        from forceplan.envs.render import render_state

        return render_state(self.render_state())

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
