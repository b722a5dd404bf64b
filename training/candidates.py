"""Training of the online candidate selector on ``forceplan/BaxterForceSequence-v3``.

Two stages, either of which may be left out:

1. **Behaviour cloning** (``forceplan train --pretrain DIR``): cross-entropy of the
   selector's masked logits against the expert actions of a Minari dataset of ``-v3``
   episodes (``forceplan dataset --env forceplan/BaxterForceSequence-v3``).
2. **MaskablePPO** on the environment's train split, ``ppo.n_envs`` environments in
   ``SubprocVecEnv`` worker processes (one per core).

The selector starts uniform over the candidates (:mod:`forceplan.policies.candidate_selector`):
no hand-set prior. Its checkpoint records its environment (``forceplan_env_id``) so that
``forceplan evaluate`` plays it on the same version.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
import yaml

from forceplan.envs.registration import ENV_ID
from forceplan.planner.config import configs_dir
from forceplan.training.config import (
    MaskablePPOConfig,
    TrainingConfigError,
    _section,
    with_overrides,
)
from forceplan.training.train import TrainResult, atomic_save, atomic_write_text

log = logging.getLogger(__name__)

#: The shipped configuration of the candidate selector.
CANDIDATES_CONFIG = configs_dir() / "training_candidates.yaml"


@dataclass(frozen=True)
class SelectorEnvConfig:
    """The environment the selector plays (``gymnasium.make`` id and keyword arguments)."""

    id: str = ENV_ID
    categories: tuple[str, ...] = (
        "random-drilling",
        "tick-drilling",
        "drilling-cutting",
        "circle-cutting",
    )
    mass: str = "light"

    def kwargs(self) -> dict[str, Any]:
        return {"categories": list(self.categories), "mass": self.mass}


@dataclass(frozen=True)
class CloneConfig:
    """Behaviour cloning from an expert dataset.

    Attributes:
        epochs: Passes over the dataset's steps.
        batch_size: Steps per minibatch.
        learning_rate: Adam step size.
    """

    epochs: int = 20
    batch_size: int = 256
    learning_rate: float = 1e-3


@dataclass(frozen=True)
class SelectorPPOConfig(MaskablePPOConfig):
    """MaskablePPO stage of the selector (SB3's defaults for n_steps and n_epochs) and the
    scorer's width."""

    total_timesteps: int = 50_000
    n_envs: int = 2
    n_steps: int = 1024
    n_epochs: int = 10
    hidden: int = 64


@dataclass(frozen=True)
class SelectorConfig:
    """Everything a candidate-selector training run depends on."""

    seed: int = 0
    env: SelectorEnvConfig = SelectorEnvConfig()
    clone: CloneConfig = CloneConfig()
    ppo: SelectorPPOConfig = SelectorPPOConfig()

    def with_overrides(self, seed: int | None = None, steps: int | None = None) -> SelectorConfig:
        """A copy with the command line's ``--seed`` / ``--steps`` applied."""
        return with_overrides(self, seed, steps)


def is_selector_config(path: str | Path) -> bool:
    """Whether a training YAML is a candidate-selector one (top-level ``selector: candidates``)."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError):
        return False
    return isinstance(raw, dict) and raw.get("selector") == "candidates"


def load_selector_config(path: str | Path | None = None) -> SelectorConfig:
    """Parse a candidate-selector YAML (default configs/training_candidates.yaml).

    Raises:
        TrainingConfigError: unreadable file, unknown key or bad value, naming the key.
    """
    p = str(path or CANDIDATES_CONFIG)
    try:
        raw = yaml.safe_load(Path(p).read_text())
    except OSError as e:
        raise TrainingConfigError(f"{p}: cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise TrainingConfigError(f"{p}: not valid YAML: {e}") from None
    if not isinstance(raw, dict) or raw.get("selector") != "candidates":
        raise TrainingConfigError(f"{p}: key 'selector': expected 'candidates'")
    bad = set(raw) - {"selector", "seed", "env", "clone", "ppo"}
    if bad:
        raise TrainingConfigError(f"{p}: key '{sorted(bad)[0]}': unknown")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise TrainingConfigError(f"{p}: key 'seed': expected an integer >= 0, got {seed!r}")
    env = _section(p, "env", SelectorEnvConfig, raw.get("env"))
    from forceplan.planner.taskgen import CATEGORIES

    if env.id != ENV_ID:
        raise TrainingConfigError(f"{p}: key 'env.id': the selector plays {ENV_ID}, got {env.id!r}")
    for c in env.categories:
        if c not in CATEGORIES:
            raise TrainingConfigError(f"{p}: key 'env.categories': unknown category {c!r}")
    ppo = _section(p, "ppo", SelectorPPOConfig, raw.get("ppo"))
    if min(ppo.n_steps, ppo.batch_size, ppo.n_envs, ppo.hidden) < 1:
        raise TrainingConfigError(
            f"{p}: key 'ppo': n_steps, batch_size, n_envs and hidden must be >= 1"
        )
    if not 0.0 < ppo.gamma <= 1.0:  # finiteness: checked by _section
        raise TrainingConfigError(f"{p}: key 'ppo.gamma': must be in (0, 1]")
    clone = _section(p, "clone", CloneConfig, raw.get("clone"))
    if clone.batch_size < 1:
        raise TrainingConfigError(f"{p}: key 'clone.batch_size': must be >= 1")
    return SelectorConfig(seed, env, clone, ppo)


def _make_env(cfg: SelectorConfig) -> Any:
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor

    import forceplan.envs  # noqa: F401  (registers the ids)

    return Monitor(gym.make(cfg.env.id, **cfg.env.kwargs()))


def make_model(cfg: SelectorConfig, vec: Any) -> Any:
    """A fresh MaskablePPO candidate selector on a vectorised environment."""
    from sb3_contrib import MaskablePPO

    from forceplan.policies.candidate_selector import CandidatePolicy

    p = cfg.ppo
    return MaskablePPO(
        CandidatePolicy,
        vec,
        **p.sb3_kwargs(),
        policy_kwargs={"features_extractor_kwargs": {"hidden": p.hidden}},
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )


def load_expert_steps(dataset_dir: str | Path) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The observations and actions of every step of a ``-v3`` Minari dataset folder.

    Returns:
        (observations: key -> (N, ...) arrays, actions (N,) int).

    Raises:
        TrainingConfigError: the folder holds no dataset, or one of another environment.
    """
    import minari

    from forceplan.envs.dataset import datasets_path

    root = Path(dataset_dir)
    found = sorted(p.parent.parent for p in root.glob("**/data/metadata.json"))
    if not found:
        raise TrainingConfigError(f"--pretrain {root}: no Minari dataset in this folder")
    dataset_id = found[0].relative_to(root).as_posix()
    with datasets_path(root):
        d = minari.load_dataset(dataset_id)
    obs: dict[str, list[np.ndarray]] = {}
    acts: list[np.ndarray] = []
    for ep in d.iterate_episodes():
        if not isinstance(ep.observations, dict) or "candidates" not in ep.observations:
            raise TrainingConfigError(
                f"--pretrain {root}: dataset {dataset_id} is not of the ranked-candidates "
                "environment (write one with forceplan dataset --env "
                "forceplan/BaxterForceSequence-v3)"
            )
        n = len(ep.actions)
        for k, v in ep.observations.items():
            obs.setdefault(k, []).append(np.asarray(v)[:n])
        acts.append(np.asarray(ep.actions, dtype=np.int64))
    return {k: np.concatenate(v) for k, v in obs.items()}, np.concatenate(acts)


def behaviour_clone(
    model: Any, obs: dict[str, np.ndarray], actions: np.ndarray, cfg: SelectorConfig
) -> float:
    """Fit the selector's masked logits to expert actions (cross-entropy). Returns the last loss."""
    pol = model.policy
    scorer = pol.features_extractor
    g = th.Generator().manual_seed(cfg.seed)
    t = {k: th.as_tensor(v, dtype=th.float32) for k, v in obs.items()}
    a = th.as_tensor(actions)
    opt = th.optim.Adam(scorer.parameters(), lr=cfg.clone.learning_rate)
    n, last = len(a), float("nan")
    for epoch in range(cfg.clone.epochs):
        perm = th.randperm(n, generator=g)
        tot = 0.0
        for s in range(0, n, cfg.clone.batch_size):
            idx = perm[s : s + cfg.clone.batch_size]
            batch = {k: v[idx] for k, v in t.items()}
            logits = scorer.logits(batch)
            valid = batch["candidates"][..., 0] > 0.5
            logits = logits.masked_fill(~valid, -1e9)
            loss = th.nn.functional.cross_entropy(logits, a[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += loss.item() * len(idx)
        last = tot / max(n, 1)
        log.info("behaviour cloning epoch %d: loss %.4f", epoch, last)
    return last


def train_selector(
    cfg: SelectorConfig, out: str | Path, pretrain: str | Path | None = None
) -> TrainResult:
    """Train the candidate selector; writes ``out/selector.zip`` and ``out/train_meta.json``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    th.manual_seed(cfg.seed)  # SB3 seeds torch itself too; this covers the cloning stage
    fns = [lambda: _make_env(cfg) for _ in range(cfg.ppo.n_envs)]
    vec = SubprocVecEnv(fns) if cfg.ppo.n_envs > 1 else DummyVecEnv(fns)
    vec.seed(cfg.seed)
    clone_loss, n_clone = float("nan"), 0
    try:
        model = make_model(cfg, vec)
        if pretrain is not None:
            obs, actions = load_expert_steps(pretrain)
            n_clone = len(actions)
            clone_loss = behaviour_clone(model, obs, actions, cfg)
        if cfg.ppo.total_timesteps:
            model.learn(cfg.ppo.total_timesteps)
    finally:
        vec.close()
    model.forceplan_env_id = cfg.env.id
    model.forceplan_env_kwargs = cfg.env.kwargs()
    path = out / "selector.zip"
    atomic_save(model, path)
    seconds = time.perf_counter() - t0
    meta = {
        "config": dataclasses.asdict(cfg),
        "pretrain": None if pretrain is None else str(pretrain),
        "clone_steps": n_clone,
        "clone_loss": clone_loss,
        "timesteps": int(model.num_timesteps),
        "seconds": seconds,
    }
    atomic_write_text(out / "train_meta.json", json.dumps(meta, indent=1))
    return TrainResult(path, seconds, clone_loss, int(model.num_timesteps))


def load_selector(path: str | Path) -> Any:
    """Load a candidate-selector checkpoint on the CPU.

    Raises:
        ProposerError: missing or not a candidate-selector checkpoint.
    """
    from forceplan.policies.candidate_selector import CandidatePolicy, CandidateScorer
    from forceplan.policies.proposer import load_checkpoint

    return load_checkpoint(
        path, CandidatePolicy, CandidateScorer, "selector", "train one: forceplan train"
    )


__all__ = [
    "CANDIDATES_CONFIG",
    "SelectorConfig",
    "behaviour_clone",
    "is_selector_config",
    "load_expert_steps",
    "load_selector",
    "load_selector_config",
    "make_model",
    "train_selector",
]
