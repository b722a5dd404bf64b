"""Training hyper-parameters: configs/training.yaml parsed into frozen dataclasses."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forceplan.planner.config import configs_dir
from forceplan.planner.errors import ForceplanError

DEFAULT_CONFIG = configs_dir() / "training.yaml"


class TrainingConfigError(ForceplanError):
    """A training configuration file is malformed (the message names the file and the key)."""


@dataclass(frozen=True)
class EnvConfig:
    """Environment keyword arguments (see ``forceplan.envs.force_sequence.BaxterForceSequenceEnv``)."""

    categories: tuple[str, ...] = (
        "random-drilling",
        "tick-drilling",
        "drilling-cutting",
        "circle-cutting",
    )
    mass: str | float | None = "light"
    n_pairs: int = 256
    pair_seed: int = 0
    unstable_penalty: float = 5.0

    def kwargs(self) -> dict[str, Any]:
        return {
            "categories": list(self.categories),
            "mass": self.mass,
            "n_pairs": self.n_pairs,
            "pair_seed": self.pair_seed,
            "unstable_penalty": self.unstable_penalty,
        }


@dataclass(frozen=True)
class PretrainConfig:
    """Supervised stage: the stability head on exact verdicts.

    Attributes:
        tasks: Training tasks (labels: every slot pair against every force).
        epochs: Passes over the labels.
        batch_size: Forces per minibatch.
        learning_rate: Adam step size.
        pair_epochs: Passes over the labels of the pair-conditioned stability head
            (:class:`forceplan.policies.pair_stability.PairStability`); 0: no such head.
        pair_batch_size: Labels (force, slot pair) per minibatch of the pair head.
        pair_learning_rate: Adam step size of the pair head (cosine decay to 0).
        pair_hidden: Width of the pair head's hidden layers.
        pair_grip_ratio: Give the pair head the grip wrenches' box-ratio bounds
            (:func:`forceplan.policies.pair_stability.grip_ratio_features`) as input.
    """

    tasks: int = 160
    epochs: int = 60
    batch_size: int = 256
    learning_rate: float = 3e-3
    pair_epochs: int = 0
    pair_batch_size: int = 4096
    pair_learning_rate: float = 2e-3
    pair_hidden: int = 128
    pair_grip_ratio: bool = True


@dataclass(frozen=True)
class MaskablePPOConfig:
    """A MaskablePPO stage: SB3's hyperparameters under their SB3 names (SB3's defaults
    where they have one), the parallel environments and the network width."""

    total_timesteps: int = 2048
    n_envs: int = 1
    n_steps: int = 256
    batch_size: int = 64
    n_epochs: int = 4
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    hidden: int = 128

    def sb3_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of ``MaskablePPO(...)`` this stage sets."""
        return {
            k: getattr(self, k)
            for k in (
                "n_steps",
                "batch_size",
                "n_epochs",
                "learning_rate",
                "gamma",
                "gae_lambda",
                "clip_range",
                "ent_coef",
            )
        }


@dataclass(frozen=True)
class PPOConfig(MaskablePPOConfig):
    """The proposer's MaskablePPO stage: also the hand-set keep bonus of its policy."""

    keep_prior: float = 4.0


@dataclass(frozen=True)
class FutureConfig:
    """The predicted-future term of the policy (:func:`forceplan.policies.proposer.predicted_future`).

    Attributes:
        source: ``labels``: the exact verdicts of the pretraining tasks (per category; checks
            spent at training time only); ``predicted``: the stability head's predictions on
            a sample of ``tasks`` tasks per category (no checks at all).
        max_forces: Most forces per table (a seeded subsample of the labels).
        tasks: Tasks per category sampled (training seeds from ``seed``) for the force distribution.
        seed: First task seed of the sample (below 1,000,000).
        threshold: Stability logit above which a pair is predicted to resist a force.
        horizon: Rows computed by dynamic programming (later ones extrapolated).
        weight: Initial logit cost per predicted future move (0 disables the term).
        stability_gain: Initial weight of the revealed force's stability logits.
    """

    source: str = "labels"
    max_forces: int = 600
    tasks: int = 10
    seed: int = 500_000
    threshold: float = -2.0
    horizon: int = 16
    weight: float = 12.0
    stability_gain: float = 0.05


@dataclass(frozen=True)
class TrainingConfig:
    """Everything a training run depends on."""

    seed: int = 0
    env: EnvConfig = EnvConfig()
    pretrain: PretrainConfig = PretrainConfig()
    ppo: PPOConfig = PPOConfig()
    checkpoint_every: int = 1024
    future: FutureConfig = FutureConfig()

    def with_overrides(self, seed: int | None = None, steps: int | None = None) -> TrainingConfig:
        """A copy with the command line's ``--seed`` / ``--steps`` applied."""
        return with_overrides(self, seed, steps)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def with_overrides(cfg: Any, seed: int | None, steps: int | None) -> Any:
    """A copy of a training config (a frozen dataclass with ``seed`` and ``ppo``) with the
    command line's ``--seed`` / ``--steps`` (``ppo.total_timesteps``) applied."""
    c = cfg
    if seed is not None:
        c = dataclasses.replace(c, seed=int(seed))
    if steps is not None:
        if steps < 0:
            raise TrainingConfigError(f"--steps must be >= 0, got {steps}")
        c = dataclasses.replace(c, ppo=dataclasses.replace(c.ppo, total_timesteps=int(steps)))
    return c


def _section(path: str, name: str, cls: type, raw: Any) -> Any:
    if raw is None:
        return cls()
    if not isinstance(raw, dict):
        raise TrainingConfigError(f"{path}: key '{name}': expected a mapping")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    bad = set(raw) - set(fields)
    if bad:
        raise TrainingConfigError(f"{path}: key '{name}.{sorted(bad)[0]}': unknown")
    out: dict[str, Any] = {}
    defaults = cls()
    for k, v in raw.items():
        ref = getattr(defaults, k)
        key = f"{name}.{k}"
        if isinstance(ref, tuple):
            if not isinstance(v, list) or not v:
                raise TrainingConfigError(f"{path}: key '{key}': expected a non-empty list")
            v = tuple(v)
        elif isinstance(ref, bool):
            pass
        elif isinstance(ref, int):
            if isinstance(v, bool) or not isinstance(v, int):
                raise TrainingConfigError(f"{path}: key '{key}': expected an integer, got {v!r}")
            if v < 0:
                raise TrainingConfigError(f"{path}: key '{key}': must be >= 0, got {v}")
        elif isinstance(ref, float):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise TrainingConfigError(
                    f"{path}: key '{key}': expected a finite number, got {v!r}"
                )
            v = float(v)
        out[k] = v
    return cls(**out)


def load_config(path: str | Path | None = None) -> TrainingConfig:
    """Parse a training YAML file (default configs/training.yaml).

    Raises:
        TrainingConfigError: unreadable file, unknown key or bad value, naming the key.
    """
    import yaml  # here: the command line imports this module for its --help

    p = str(path or DEFAULT_CONFIG)
    try:
        raw = yaml.safe_load(Path(p).read_text())
    except OSError as e:
        raise TrainingConfigError(f"{p}: cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise TrainingConfigError(f"{p}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise TrainingConfigError(f"{p}: expected a mapping")
    bad = set(raw) - {"seed", "env", "pretrain", "ppo", "checkpoint_every", "future"}
    if bad:
        raise TrainingConfigError(f"{p}: key '{sorted(bad)[0]}': unknown")
    env = _section(p, "env", EnvConfig, raw.get("env"))
    from forceplan.planner.taskgen import CATEGORIES

    for c in env.categories:
        if c not in CATEGORIES:
            raise TrainingConfigError(f"{p}: key 'env.categories': unknown category {c!r}")
    if env.n_pairs < 1:
        raise TrainingConfigError(f"{p}: key 'env.n_pairs': must be >= 1")
    ppo = _section(p, "ppo", PPOConfig, raw.get("ppo"))
    if ppo.n_steps < 1 or ppo.batch_size < 1 or ppo.n_envs < 1:
        raise TrainingConfigError(f"{p}: key 'ppo': n_steps, batch_size and n_envs must be >= 1")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TrainingConfigError(f"{p}: key 'seed': expected an integer, got {seed!r}")
    ce = raw.get("checkpoint_every", 1024)
    if isinstance(ce, bool) or not isinstance(ce, int) or ce < 1:
        raise TrainingConfigError(
            f"{p}: key 'checkpoint_every': expected a positive integer, got {ce!r}"
        )
    fut = _section(p, "future", FutureConfig, raw.get("future"))
    if fut.source not in ("labels", "predicted"):
        raise TrainingConfigError(
            f"{p}: key 'future.source': 'labels' or 'predicted', got {fut.source!r}"
        )
    if fut.horizon < 2:
        raise TrainingConfigError(f"{p}: key 'future.horizon': must be >= 2")
    return TrainingConfig(
        seed, env, _section(p, "pretrain", PretrainConfig, raw.get("pretrain")), ppo, ce, fut
    )
