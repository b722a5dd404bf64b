"""Training of the grasp proposer: supervised stability head, then MaskablePPO.

Stage 1 labels every slot pair against every force of ``pretrain.tasks``
training tasks with the environment's exact Eq. 1 check and fits
:meth:`forceplan.policies.proposer.GraspProposer.stability_logits` (binary
cross-entropy) and, with ``pretrain.pair_epochs`` > 0, the pair-conditioned head
:class:`forceplan.policies.pair_stability.PairStability` on the same verdicts
(:func:`fit_pair_head`). Stage 2 runs MaskablePPO on ``forceplan/BaxterForceSequence-v0``.
Logs: ``pretrain.csv`` and SB3's ``progress.csv`` in the output folder;
checkpoints every ``checkpoint_every`` steps under ``checkpoints/``; the final
model is ``proposer.zip`` (written atomically) with ``train_meta.json``.
Training plays the environment's train split (task seeds below 1,000,000,000); evaluation
plays its test split (:data:`forceplan.envs.force_sequence.TEST_SEED_START` on).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from forceplan.training.config import FutureConfig, TrainingConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainResult:
    """What a training run produced.

    Attributes:
        checkpoint: The final model.
        seconds: Wall-clock time of the run [s].
        pretrain_loss: Final supervised loss (nan when skipped).
        timesteps: PPO environment steps taken in total.
    """

    checkpoint: Path
    seconds: float
    pretrain_loss: float
    timesteps: int


def make_env(cfg: TrainingConfig, seed: int | None = None) -> gym.Env:
    """One environment of the configuration (``seed`` only seeds its action space)."""
    import forceplan.envs  # noqa: F401  (registers the id)
    from forceplan.envs.registration import make_v0

    env = make_v0(**cfg.env.kwargs())
    if seed is not None:
        env.action_space.seed(seed)
    return env


def make_vec_env(cfg: TrainingConfig):
    """SB3 ``DummyVecEnv`` of ``ppo.n_envs`` monitored environments, seeded from ``cfg.seed``."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    vec = DummyVecEnv([lambda: Monitor(make_env(cfg)) for _ in range(cfg.ppo.n_envs)])
    vec.seed(cfg.seed)
    return vec


def collect_labels(
    cfg: TrainingConfig, categories: list[str] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Exact verdicts of every slot pair against the forces of the training tasks.

    ``categories``, when given, receives the category of every force.

    Returns:
        (force (N, 9), board (N, 4), stable (N, P) bool, checks spent).
    """
    from forceplan.envs.force_sequence import encode_board, encode_force

    env = make_env(cfg).unwrapped
    F, B, Y = [], [], []
    checks = 0
    for k in range(cfg.pretrain.tasks):
        env.reset(seed=cfg.seed * 1000 + k)
        S = env.stability_matrix()
        checks += env._checks_total
        t = env.task
        for i, f in enumerate(t.forces):
            F.append(encode_force(f))
            B.append(encode_board(t.board))
            Y.append(S[:, i])
            if categories is not None:
                categories.append(t.category)
        if (k + 1) % 20 == 0:
            log.info("labels: %d/%d tasks, %d forces", k + 1, cfg.pretrain.tasks, len(Y))
    env.close()
    return np.array(F), np.array(B), np.array(Y), checks


def _write_epochs(path: Path, rows: list[tuple[int, float, float]]) -> None:
    """A fitting log: one (epoch, loss, accuracy) row per epoch, as CSV."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["epoch", "loss", "accuracy"])
        w.writerows(rows)


def pretrain(
    net: Any,
    F: np.ndarray,
    B: np.ndarray,
    Y: np.ndarray,
    cfg: TrainingConfig,
    log_path: Path | None = None,
) -> float:
    """Fit the stability head (BCE with logits), seeded by ``cfg.seed``. Returns the last epoch's loss."""
    g = th.Generator().manual_seed(cfg.seed)
    f, b, y = th.as_tensor(F), th.as_tensor(B), th.as_tensor(Y, dtype=th.float32)
    pos = y.mean().clamp(1e-3, 1 - 1e-3)
    opt = th.optim.Adam(net.stability.parameters(), lr=cfg.pretrain.learning_rate)
    loss_fn = th.nn.BCEWithLogitsLoss()
    n = len(y)
    rows: list[tuple[int, float, float]] = []
    last = float("nan")
    for epoch in range(cfg.pretrain.epochs):
        perm = th.randperm(n, generator=g)
        tot, cnt = 0.0, 0
        for s in range(0, n, cfg.pretrain.batch_size):
            idx = perm[s : s + cfg.pretrain.batch_size]
            loss = loss_fn(net.stability_logits(f[idx], b[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += loss.item() * len(idx)
            cnt += len(idx)
        last = tot / max(cnt, 1)
        with th.no_grad():
            acc = float(((net.stability_logits(f, b) > 0) == (y > 0.5)).float().mean())
        rows.append((epoch, last, acc))
        if epoch % 10 == 0 or epoch == cfg.pretrain.epochs - 1:
            log.info(
                "pretrain epoch %d: loss %.4f accuracy %.3f (stable rate %.3f)",
                epoch,
                last,
                acc,
                float(pos),
            )
    if log_path is not None:
        _write_epochs(log_path, rows)
    return last


def fit_pair_head(
    head: Any,
    F: np.ndarray,
    B: np.ndarray,
    Y: np.ndarray,
    pair_slots: np.ndarray,
    cfg: TrainingConfig,
    log_path: Path | None = None,
) -> float:
    """Fit the pair-conditioned stability head on the exact verdicts (BCE with logits).

    Each epoch visits every (force, slot pair) label once in minibatches of
    ``pretrain.pair_batch_size``, in an order drawn from a generator seeded by ``cfg.seed``.

    Args:
        head: A :class:`forceplan.policies.pair_stability.PairStability`.
        F, B: Encoded forces and boards of the labels. Shapes (N, 9), (N, 4).
        Y: Verdicts of every slot pair against every force. Shape (N, P) bool.
        pair_slots: (left slot, right slot) of the P pairs. Shape (P, 2) int.

    Returns:
        The last epoch's mean loss (nan when ``pretrain.pair_epochs`` is 0).
    """
    pc = cfg.pretrain
    g = th.Generator().manual_seed(cfg.seed + 1)
    f, b = th.as_tensor(F, dtype=th.float32), th.as_tensor(B, dtype=th.float32)
    y = th.as_tensor(Y, dtype=th.float32).reshape(-1)
    slots = th.as_tensor(np.asarray(pair_slots, dtype=np.int64))
    N, P = Y.shape
    opt = th.optim.Adam(head.parameters(), lr=pc.pair_learning_rate)
    sched = th.optim.lr_scheduler.CosineAnnealingLR(opt, max(pc.pair_epochs, 1))
    loss_fn = th.nn.BCEWithLogitsLoss()
    rows: list[tuple[int, float, float]] = []
    last = float("nan")
    for epoch in range(pc.pair_epochs):
        perm = th.randperm(N * P, generator=g)
        tot, hits = 0.0, 0.0
        for s in range(0, N * P, pc.pair_batch_size):
            idx = perm[s : s + pc.pair_batch_size]
            k, j = idx // P, idx % P
            z = head(f[k], b[k], slots[j, 0], slots[j, 1])
            loss = loss_fn(z, y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            tot += loss.item() * len(idx)
            hits += float(((z > 0) == (y[idx] > 0.5)).sum())
        sched.step()
        last, acc = tot / (N * P), hits / (N * P)
        rows.append((epoch, last, acc))
        log.info("pair head epoch %d: loss %.4f accuracy %.4f", epoch, last, acc)
    if log_path is not None:
        _write_epochs(log_path, rows)
    return last


def label_futures(
    Y: np.ndarray, cats: list[str], pair_slots: np.ndarray, cfg: TrainingConfig
) -> dict[str, list[list[float]]]:
    """Per category, :func:`forceplan.policies.proposer.future_moves` of the exact training verdicts.

    At most ``future.max_forces`` forces per category (seeded subsample). Stored in the
    checkpoint (``forceplan_future_tables``) as nested lists.
    """
    from forceplan.policies.proposer import future_moves

    fc = cfg.future
    if fc.weight == 0:
        return {}
    rng = np.random.default_rng(cfg.seed)
    cats_a = np.array(cats)
    out = {}
    for c in sorted(set(cats)):
        idx = np.flatnonzero(cats_a == c)
        if len(idx) > fc.max_forces:
            idx = np.sort(rng.choice(idx, fc.max_forces, replace=False))
        out[c] = future_moves(Y[idx].T, pair_slots, fc.horizon).tolist()
    return out


def set_future(model: Any, cfg: Any, categories: list[str] | tuple[str, ...]) -> None:
    """Set the policy's predicted-future table for a mix of categories (no stability checks).

    ``cfg`` is a :class:`TrainingConfig` or the ``forceplan_future`` mapping of a checkpoint.
    """
    from forceplan.policies.proposer import category_inputs, predicted_future

    fc = cfg.future if hasattr(cfg, "future") else FutureConfig(**cfg)
    mass = (
        cfg.env.mass
        if hasattr(cfg, "env")
        else getattr(model, "forceplan_env_kwargs", {}).get("mass")
    )
    net = model.policy.features_extractor
    if fc.weight == 0 or fc.tasks == 0:
        return
    F, B = category_inputs(list(categories), fc.tasks, fc.seed, mass)
    net.set_future(predicted_future(net, F, B, fc.threshold, fc.horizon))


def atomic_save(model: Any, path: Path) -> None:
    """Save an SB3 model to ``path`` through a temporary file and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.zip")
    model.save(str(tmp))
    os.replace(tmp, path)


def atomic_write_text(path: Path, text: str) -> None:
    """Write a text file through a temporary file and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def train(cfg: TrainingConfig, out: str | Path, resume: str | Path | None = None) -> TrainResult:
    """Run a training and write ``proposer.zip`` into ``out``.

    Args:
        cfg: The configuration.
        out: Output folder (created).
        resume: A checkpoint to continue from: pretraining is skipped and PPO runs
            until ``ppo.total_timesteps`` steps in total.
    """
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    from forceplan.policies.proposer import ProposerError, ProposerPolicy

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    set_random_seed(cfg.seed)
    vec = make_vec_env(cfg)
    loss = float("nan")
    if resume is not None:
        rp = Path(resume)
        if not rp.is_file():
            raise ProposerError(f"--resume checkpoint {rp} does not exist")
        model = MaskablePPO.load(
            str(rp), env=vec, device="cpu", custom_objects={"policy_class": ProposerPolicy}
        )
        log.info("resumed %s at %d steps", rp, model.num_timesteps)
    else:
        env0 = vec.envs[0].unwrapped
        p = cfg.ppo
        pair_kwargs: dict[str, Any] = {}
        if cfg.pretrain.pair_epochs > 0:
            pair_kwargs = {
                "slot_features": env0.space.slot_features.tolist(),
                "pair_hidden": cfg.pretrain.pair_hidden,
            }
            if cfg.pretrain.pair_grip_ratio:
                box = env0.space.box
                pair_kwargs["pair_wrench_box"] = [*box.lower.tolist(), *box.upper.tolist()]
        model = MaskablePPO(
            ProposerPolicy,
            vec,
            **p.sb3_kwargs(),
            seed=cfg.seed,
            device="cpu",
            verbose=0,
            policy_kwargs={
                "features_extractor_kwargs": {
                    "pair_slots": env0.pair_slots.tolist(),
                    "hidden": p.hidden,
                    "keep_prior": p.keep_prior,
                    "future_weight": cfg.future.weight,
                    "stability_gain": cfg.future.stability_gain,
                    **pair_kwargs,
                }
            },
        )
        if cfg.pretrain.tasks > 0 and cfg.pretrain.epochs > 0:
            cats: list[str] = []
            F, B, Y, checks = collect_labels(cfg, cats)
            log.info(
                "pretraining on %d forces x %d pairs (%d checks, %.1f s so far)",
                len(Y),
                Y.shape[1],
                checks,
                time.perf_counter() - t0,
            )
            loss = pretrain(model.policy.features_extractor, F, B, Y, cfg, out / "pretrain.csv")
            head = model.policy.features_extractor.pair_head
            if head is not None:
                fit_pair_head(head, F, B, Y, env0.pair_slots, cfg, out / "pair_head.csv")
                log.info("pair head fitted (%.1f s so far)", time.perf_counter() - t0)
            if cfg.future.source == "labels":
                model.forceplan_future_tables = label_futures(Y, cats, env0.pair_slots, cfg)
        if cfg.future.source == "labels" and getattr(model, "forceplan_future_tables", None):
            tabs = model.forceplan_future_tables
            model.policy.features_extractor.set_future(
                np.mean([np.array(tabs[c]) for c in cfg.env.categories if c in tabs], axis=0)
            )
        else:
            set_future(model, cfg, cfg.env.categories)
        log.info("future table set (%.1f s so far)", time.perf_counter() - t0)
    model.forceplan_env_kwargs = cfg.env.kwargs()
    model.forceplan_future = dataclasses.asdict(cfg.future)
    model.set_logger(configure(str(out), ["csv"]))

    class _Progress(BaseCallback):
        def __init__(self, every: int) -> None:
            super().__init__()
            self.every = every

        def _on_step(self) -> bool:
            if self.num_timesteps % self.every == 0:
                log.info(
                    "ppo: %d / %d steps (%.0f s)",
                    self.num_timesteps,
                    cfg.ppo.total_timesteps,
                    time.perf_counter() - t0,
                )
            return True

    remaining = cfg.ppo.total_timesteps - (model.num_timesteps if resume is not None else 0)
    if remaining > 0:
        cbs = [
            CheckpointCallback(
                max(cfg.checkpoint_every // cfg.ppo.n_envs, 1),
                str(out / "checkpoints"),
                name_prefix="proposer",
            ),
            _Progress(max(cfg.ppo.n_steps, 1)),
        ]
        model.learn(total_timesteps=remaining, callback=cbs, reset_num_timesteps=resume is None)
    final = out / "proposer.zip"
    atomic_save(model, final)
    vec.close()
    secs = time.perf_counter() - t0
    meta = {
        "config": cfg.to_dict(),
        "seconds": secs,
        "timesteps": int(model.num_timesteps),
        "pretrain_loss": loss,
        "resumed_from": str(resume) if resume else None,
        "torch_threads": th.get_num_threads(),
        "checkpoint_bytes": final.stat().st_size,
    }
    atomic_write_text(out / "train_meta.json", json.dumps(meta, indent=2, default=str))
    log.info("trained in %.1f s -> %s (%d bytes)", secs, final, final.stat().st_size)
    return TrainResult(final, secs, loss, int(model.num_timesteps))
