"""Expert episodes of the environment as a Minari dataset (Farama's format for offline RL).

``forceplan dataset --planner min-regrasp --episodes N --out DIR`` plays N training-split
episodes of ``forceplan/BaxterForceSequence-v0`` (pair ids as actions) with an expert that sees the whole task (min-regrasp, the exact optimum over the
environment's pairs) or plays online (greedy), records them with
:class:`minari.DataCollector`, and writes the dataset with the environment's spec, so
``minari.load_dataset(id)`` (with ``MINARI_DATASETS_PATH=DIR``) and
``dataset.recover_environment()`` work.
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

from forceplan.envs.baselines import greedy_select, min_regrasp_select
from forceplan.planner.errors import ForceplanError

log = logging.getLogger(__name__)

EXPERTS = ("min-regrasp", "greedy")
#: The dataset id. The episodes are of ``-v0``, whose actions are pair ids: an expert's
#: choice is always an action there (in ``-v1`` it may fall outside the ranked candidates).
DATASET_NAME = "forceplan/BaxterForceSequence-v0/{expert}-v0"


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


@contextmanager
def _datasets_path(path: Path):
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
        raise ForceplanError(f"--out {out}: exists and is not an empty folder (nothing overwritten)")
    env_id = env_id or ENV_ID_V0
    dataset_id = DATASET_NAME.format(expert=expert)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    umask = os.umask(0)
    os.umask(umask)
    tmp.chmod(0o777 & ~umask)  # a folder the user's umask would give, not mkdtemp's 0700
    try:
        with _datasets_path(tmp), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            env = minari.DataCollector(make_v0() if env_id == ENV_ID_V0 else gym.make(env_id))
            for k in range(episodes):
                env.reset(seed=seed + k if k == 0 else None)
                for a in expert_actions(env.unwrapped, expert, seed + k):
                    _, _, term, trunc, _ = env.step(a)
                    if term or trunc:
                        break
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


__all__ = ["DATASET_NAME", "EXPERTS", "expert_actions", "write_dataset"]
