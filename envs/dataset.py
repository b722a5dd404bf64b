"""Expert episodes of the environment as a Minari dataset (Farama's format for offline RL).

``forceplan dataset --planner min-regrasp --episodes N --out DIR`` plays N training-split
episodes of ``forceplan/BaxterForceSequence-v0`` (pair ids as actions) with an expert that
sees the whole task (min-regrasp, the exact optimum over the environment's pairs) or
plays online (greedy), records them with :class:`minari.DataCollector`, and writes the
dataset with the environment's spec, so ``minari.load_dataset(id)`` (with
``MINARI_DATASETS_PATH=DIR``) and ``dataset.recover_environment()`` work.

``--env forceplan/BaxterForceSequence-v3`` (or ``-v2``, ``-v1``) records episodes of the
ranked-candidates version instead: there the min-regrasp expert takes, among the offered candidates, the
one with the fewest moves now plus the exact fewest moves to come
(:func:`forceplan.envs.baselines.cost_to_go`): min-regrasp itself wherever its pair is
among the candidates. Its greedy expert is action 0.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.envs.baselines import cost_to_go, greedy_select, min_regrasp_select
from forceplan.planner.errors import ForceplanError

log = logging.getLogger(__name__)

EXPERTS = ("min-regrasp", "greedy")
#: The dataset id: ``{env}`` is the environment's name and version (``BaxterForceSequence-v0``
#: by default, whose actions are pair ids, so an expert's choice is always an action).
DATASET_NAME = "forceplan/{env}/{expert}-v0"


def expert_actions(env: Any, expert: str, seed: int) -> list[int]:
    """The expert's action for every force of the episode just reset (the env unwrapped).

    Forces that no pair resists get any action (it is refused either way).
    """
    S = env.stability_matrix() & env.unwrapped._table.reachable[:, None]
    feasible = S.any(axis=0)
    actions = np.zeros(S.shape[1], dtype=int)
    if feasible.any():
        sub = S[:, feasible]
        if expert == "min-regrasp":
            seq = min_regrasp_select(sub, env.pair_slots)
        else:
            seq, _ = greedy_select(sub, env.pair_slots, np.random.default_rng(seed))
        actions[feasible] = seq
        # a refused force keeps the grasps: repeat the previous choice there
        for i in np.flatnonzero(~feasible):
            actions[i] = actions[i - 1] if i > 0 else actions[np.argmax(feasible)]
    return [int(a) for a in actions]


class CandidateExpert:
    """The expert of a ranked-candidates episode (``-v1`` to ``-v3``), just reset.

    ``min-regrasp``: among the offered candidates, the fewest moves now plus the exact
    fewest moves to come; ``greedy``: candidate 0.

    Args:
        env: The unwrapped environment, reset to the episode.
        expert: One of :data:`EXPERTS`.
    """

    def __init__(self, env: Any, expert: str) -> None:
        self.env = env
        self.expert = expert
        S = env.stability_matrix() & env._table.reachable[:, None]
        feasible = S.any(axis=0)
        self._col = np.cumsum(feasible) - 1  # force -> column of the feasible forces
        self._feasible = feasible
        self._V = cost_to_go(S[:, feasible], env.pair_slots) if expert == "min-regrasp" else None

    def action(self) -> int:
        """The expert's action for the revealed force."""
        env, i = self.env, self.env.force_index
        c = env.candidate_pairs
        if self._V is None or not self._feasible[i] or c[0] < 0:
            return 0
        valid = np.flatnonzero(c >= 0)
        slots = env.pair_slots[c[valid]]
        cur = env.current_pair
        now = (
            np.zeros(valid.size)
            if cur is None
            else (slots[:, 0] != cur[0]).astype(float) + (slots[:, 1] != cur[1])
        )
        total = now + self._V[c[valid], self._col[i]]
        return int(valid[np.argmin(total)])


def record_expert_episode(env: Any, expert: str, seed: int) -> int:
    """Play the expert through the episode just reset (``env`` may be wrapped). Returns steps."""
    u = env.unwrapped
    steps = 0
    if u.n_candidates:
        ce = CandidateExpert(u, expert)
        while True:
            _, _, term, trunc, _ = env.step(ce.action())
            steps += 1
            if term or trunc:
                return steps
    for a in expert_actions(u, expert, seed):
        _, _, term, trunc, _ = env.step(a)
        steps += 1
        if term or trunc:
            break
    return steps


@contextmanager
def datasets_path(path: Path):
    """Within the block, Minari reads and writes datasets under ``path``."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def write_dataset(
    expert: str, episodes: int, out: str | Path, seed: int = 0, env_id: str | None = None
) -> str:
    """Record ``episodes`` expert episodes into a new Minari datasets folder ``out``.

    The folder is written whole or not at all (built beside ``out``, then renamed); an
    existing non-empty ``out`` is refused, never overwritten.

    Returns:
        The dataset id (load it with ``MINARI_DATASETS_PATH=out``).
    """
    import gymnasium as gym
    import minari

    from forceplan.envs.registration import ENV_ID_V0, make_v0

    if expert not in EXPERTS:
        raise ForceplanError(f"--planner must be one of {', '.join(EXPERTS)}, got {expert!r}")
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ForceplanError(
            f"--out {out}: exists and is not an empty folder (nothing overwritten)"
        )
    env_id = env_id or ENV_ID_V0
    dataset_id = DATASET_NAME.format(env=env_id.split("/")[-1], expert=expert)
    out.parent.mkdir(parents=True, exist_ok=True)
    # absolute: Minari joins the paths it globs under a relative datasets folder to that
    # folder again (``--out DS`` failed with a doubled path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent.absolute()))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)  # a folder the user's umask would give, not mkdtemp's 0700
    try:
        with datasets_path(tmp), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            env = minari.DataCollector(make_v0() if env_id == ENV_ID_V0 else gym.make(env_id))
            for k in range(episodes):
                # every episode seeded: Minari's collector would draw a seed from the OS
                # for a reset without one, and the dataset would differ run to run
                env.reset(seed=seed + k)
                record_expert_episode(env, expert, seed + k)
            env.create_dataset(
                dataset_id=dataset_id,
                algorithm_name=f"forceplan {expert}",
                author="forceplan",
                author_email="forceplan@users.noreply.github.com",
                eval_env=env_id,
                code_permalink="https://github.com/forceplan/forceplan",
                description=(
                    f"{episodes} training-split episodes of {env_id} played by the {expert} "
                    f"expert over the environment's slot pairs (seed {seed})."
                ),
            )
            env.close()
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("dataset %s: %d episodes in %s", dataset_id, episodes, out)
    return dataset_id


__all__ = [
    "DATASET_NAME",
    "EXPERTS",
    "CandidateExpert",
    "expert_actions",
    "datasets_path",
    "record_expert_episode",
    "write_dataset",
]
