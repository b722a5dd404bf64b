"""Fit the regrasp-success prior of :mod:`forceplan.planner.regrasp.success_model` from the
outcomes of past regrasps.

``collect`` plans ``bench timing``'s tasks with motion, each in a fresh process, with the
hand-set costs, and keeps every regrasp the planner tried (start and target arm states,
planned or failed, seconds, checks). ``fit`` turns the one-gripper regrasps into examples
(holder, mover at q_s, mover at q_t) and fits the logistic model by L2-regularised maximum
likelihood (L-BFGS), reporting its area under the ROC curve on tasks held out by 5-fold
cross-validation beside the hand-set costs'.

    python -m forceplan.training.regrasp_success collect --seeds 440 441 --out DIR
    python -m forceplan.training.regrasp_success fit DIR --out MODEL.json
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.planner.argtypes import (
    check_output_dir,
    check_output_file,
    float_range,
    int_range,
)
from forceplan.planner.errors import ForceplanError
from forceplan.planner.model.robot import ARMS
from forceplan.planner.regrasp.success_model import FEATURES, ROLES, RegraspSuccessModel

log = logging.getLogger(__name__)

#: Categories whose heavy-board tasks the shipped model was fitted on.
CATEGORIES = ("random-drilling", "drilling-cutting", "tick-drilling")


def _collect_one(w: tuple) -> dict:
    """Plan one task with motion (hand-set costs) and return its regrasps' outcomes."""
    from forceplan.planner.regrasp.outer import MotionSequencePlanner
    from forceplan.planner.regrasp.types import RegraspOptions
    from forceplan.planner.taskgen import generate_tasks

    category, i, seed, mass, time_limit = w
    task = generate_tasks(category, i + 1, seed, mass=mass)[i]
    p = MotionSequencePlanner(
        task, "min-regrasp", seed, time_limit, options=RegraspOptions.defaults(success_weight=0.0)
    )
    t0 = time.perf_counter()
    err = None
    try:
        p.plan()
    except ForceplanError as e:
        err = f"{type(e).__name__}: {e}"[:300]
    regrasps = getattr(p, "regrasps", None)
    return {
        "task": task.name,
        "category": category,
        "seed": seed,
        "mass_kg": task.board.mass,
        "pose": list(task.pose),
        "seconds": time.perf_counter() - t0,
        "error": err,
        "outcomes": [] if regrasps is None else regrasps.outcomes,
    }


def collect(
    seeds: list[int],
    out_dir: Path,
    tasks: int = 20,
    categories: tuple[str, ...] = CATEGORIES,
    mass: str | float = "heavy",
    jobs: int = 2,
    time_limit: float = 120.0,
) -> list[dict]:
    """Plan ``tasks`` tasks per category and seed; append records to ``out_dir/outcomes.jsonl``.

    Resumable: tasks already in the file are not planned again.
    """
    from forceplan.planner.dispatch import DispatchOptions, run_tasks

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    work = [(c, i, s, mass, time_limit) for s in seeds for c in categories for i in range(tasks)]
    keys = [f"{c}/{s}/{i}" for c, i, s, _, _ in work]
    meta = {"command": "regrasp_success collect", "mass": mass, "time_limit": time_limit}
    opts = DispatchOptions(jobs=jobs, progress=False, resume=True)
    return run_tasks(
        work, _collect_one, keys, opts, out_dir / "outcomes.jsonl", meta, fresh_process=True
    )


@dataclass(frozen=True)
class Examples:
    """One-gripper regrasps as model inputs.

    Attributes:
        holder, leave, enter: Arm-state features of the holder and of the moving gripper at
            q_s and q_t. Shape (n, F) each.
        holder_right: Whether the right gripper holds. Shape (n,).
        ok: Whether the regrasp planned (and verified). Shape (n,).
        task: The task of each example (for grouped cross-validation). Shape (n,).
    """

    holder: np.ndarray
    leave: np.ndarray
    enter: np.ndarray
    holder_right: np.ndarray
    ok: np.ndarray
    task: np.ndarray

    def design(self) -> np.ndarray:
        """(n, 3F + 1): the three roles' features and the right-holder flag."""
        return np.concatenate(
            [self.holder, self.leave, self.enter, self.holder_right[:, None]], axis=1
        )


def pose_features(task_name: str, category: str, seed: int, mass: float) -> dict[str, np.ndarray]:
    """The arm-state features at a task's pose for its board of ``mass`` [kg], as the planner
    computes them."""
    from forceplan.planner.regrasp.outer import MotionSequencePlanner
    from forceplan.planner.regrasp.pose_tables import (
        corridor_ok_at_pose,
        holdable_at_pose,
        success_features_at_pose,
        swing_ok_at_pose,
    )
    from forceplan.planner.sequence.problem import Layer1Problem
    from forceplan.planner.taskgen import generate_tasks

    i = int(task_name.rsplit("-", 1)[1])
    task = generate_tasks(category, i + 1, seed, mass=mass)[i]
    p = MotionSequencePlanner(task, "min-regrasp", seed)
    p.deadline = time.perf_counter() + 1e9
    p.rng = np.random.default_rng(seed)
    p.problem = Layer1Problem(task)
    p.pairs = np.zeros((0, 2), dtype=int)
    p._S = np.zeros((0, 1), dtype=bool)  # no samples: only the planner and pose are needed
    p._start()
    h = holdable_at_pose(p.problem, p.X)
    sw = swing_ok_at_pose(p.problem, p.rp, p.X, h)
    cor = corridor_ok_at_pose(p.problem, p.rp, p.X)
    return success_features_at_pose(p.problem, p.rp, p.X, h, sw, cor)


def examples(records: list[dict]) -> Examples:
    """The one-gripper regrasps of ``records`` (the approach from q_0 and two-gripper
    regrasps left out), with the features of each pose computed once."""
    cache: dict[tuple, dict[str, np.ndarray]] = {}
    rows: list[tuple] = []
    for r in records:
        key = (tuple(r["pose"]), r["mass_kg"])
        if key not in cache:
            cache[key] = pose_features(r["task"], r["category"], r["seed"], r["mass_kg"])
        F = cache[key]
        for i, o in enumerate(r["outcomes"]):
            s, t = o["start"], o["target"]
            if s is None:
                continue
            for a, arm in enumerate(ARMS):
                top = max(s[a], t[a])
                if top >= len(F[arm]):
                    raise ForceplanError(
                        f"task {r['task']}: outcomes[{i}]: {arm} arm state {top} beyond the "
                        f"{len(F[arm])} reachable at its pose"
                    )
            moved = [k for k in (0, 1) if s[k] != t[k]]
            if len(moved) != 1:
                continue
            j = moved[0]
            h = 1 - j
            rows.append(
                (
                    F[ARMS[h]][s[h]],
                    F[ARMS[j]][s[j]],
                    F[ARMS[j]][t[j]],
                    float(h == 1),
                    float(o["ok"]),
                    r["task"],
                )
            )
    if not rows:
        raise ForceplanError("no one-gripper regrasp in the records")
    cols = list(zip(*rows, strict=True))
    return Examples(
        np.array(cols[0]),
        np.array(cols[1]),
        np.array(cols[2]),
        np.array(cols[3]),
        np.array(cols[4]),
        np.array(cols[5]),
    )


def auc(score: np.ndarray, label: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` for binary ``label`` (ties count half)."""
    from scipy.stats import rankdata

    r = rankdata(score)
    n1 = float(label.sum())
    n0 = len(label) - n1
    if n1 == 0 or n0 == 0:
        return float("nan")
    return float((r[label == 1].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def _fit_logistic(A: np.ndarray, y: np.ndarray, lam: float) -> np.ndarray:
    """L2-regularised logistic regression (no penalty on the intercept, column 0)."""
    from scipy.optimize import minimize

    def f(w: np.ndarray) -> tuple[float, np.ndarray]:
        z = A @ w
        loss = np.logaddexp(0.0, z) - y * z
        g = A.T @ (1.0 / (1.0 + np.exp(-z)) - y)
        reg = np.r_[0.0, w[1:]]
        return float(loss.sum() + 0.5 * lam * reg @ reg), g + lam * reg

    return minimize(f, np.zeros(A.shape[1]), jac=True, method="L-BFGS-B").x


def fit(ex: Examples, lam: float = 10.0, description: str = "") -> RegraspSuccessModel:
    """The model of ``ex`` (features standardised over the three roles' rows together)."""
    nf = len(FEATURES)
    allf = np.concatenate([ex.holder, ex.leave, ex.enter])
    mean = allf.mean(axis=0)
    scale = allf.std(axis=0)
    scale = np.where(scale > 1e-9, scale, 1.0)
    Z = [(f - mean) / scale for f in (ex.holder, ex.leave, ex.enter)]
    A = np.concatenate([np.ones((len(ex.ok), 1)), *Z, ex.holder_right[:, None]], axis=1)
    w = _fit_logistic(A, ex.ok, lam)
    return RegraspSuccessModel(
        mean,
        scale,
        {r: w[1 + k * nf : 1 + (k + 1) * nf] for k, r in enumerate(ROLES)},
        float(w[-1]),
        float(w[0]),
        description,
    )


def hand_set_score(ex: Examples, release_penalty: float = 1.01) -> np.ndarray:
    """Minus the hand-set costs of each example (holder's release cost, blocked corridors)."""
    i_h, i_s, i_c = FEATURES.index("holdable"), FEATURES.index("swing"), FEATURES.index("corridor")
    hold = np.where(ex.holder[:, i_h] > 0, 0.0, np.where(ex.holder[:, i_s] > 0, 0.5, 1.0))
    blocked = (1 - ex.leave[:, i_c]) + (1 - ex.enter[:, i_c])
    return -release_penalty * (hold + blocked)


def cross_validated_auc(ex: Examples, lam: float, folds: int = 5, seed: int = 0) -> float:
    """AUC of the model's log-odds on tasks held out, ``folds``-fold, grouped by task."""
    tasks = np.array(sorted(set(ex.task.tolist())))
    np.random.default_rng(seed).shuffle(tasks)
    fold_of = {t: k % folds for k, t in enumerate(tasks)}
    fo = np.array([fold_of[t] for t in ex.task])
    pred = np.zeros(len(ex.ok))
    for k in range(folds):
        tr = fo != k
        sub = Examples(
            *(a[tr] for a in (ex.holder, ex.leave, ex.enter, ex.holder_right, ex.ok, ex.task))
        )
        m = fit(sub, lam)
        for i in np.flatnonzero(~tr):
            pred[i] = m.logit(ex.holder[i], ex.leave[i], ex.enter[i], bool(ex.holder_right[i]))
    return auc(pred, ex.ok)


def _arm_states(v: Any, where: str, none_ok: bool = False) -> None:
    """Refuse ``v`` unless it is a (left, right) pair of arm-state indices (or None)."""
    if v is None and none_ok:
        return
    if not (
        isinstance(v, list)
        and len(v) == 2
        and all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 10**6 for x in v)
    ):
        raise ForceplanError(f"{where}: a [left, right] pair of arm-state indices, got {v!r}")


def _check_record(v: dict, where: str) -> None:
    """Refuse a task record whose fields :func:`examples` reads are missing or malformed
    (the message names the file, line and field)."""
    from forceplan.planner.taskgen import CATEGORIES as ALL_CATEGORIES

    for key in ("task", "category", "seed", "mass_kg", "pose"):
        if key not in v:
            raise ForceplanError(f"{where}: missing field {key!r}")
    if v["category"] not in ALL_CATEGORIES:
        raise ForceplanError(f"{where}: field 'category': one of {ALL_CATEGORIES}")
    seed = v["seed"]
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
        raise ForceplanError(f"{where}: field 'seed': an integer >= 0, got {seed!r}")
    # the task is regenerated from its name: CATEGORY-SEED-INDEX, as bench timing names it
    name = v["task"]
    prefix = f"{v['category']}-{seed}-"
    if not (
        isinstance(name, str)
        and name.startswith(prefix)
        and name[len(prefix) :].isdigit()
        and len(name) - len(prefix) <= 6
    ):
        raise ForceplanError(f"{where}: field 'task': {prefix}INDEX expected, got {name!r}")
    m = v["mass_kg"]
    if not (isinstance(m, (int, float)) and not isinstance(m, bool) and 0 < m < 1e3):
        raise ForceplanError(f"{where}: field 'mass_kg': a mass in (0, 1000) kg, got {m!r}")
    pose = v["pose"]
    if not (
        isinstance(pose, list)
        and len(pose) == 7
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in pose)
        and np.all(np.isfinite(pose))
    ):
        raise ForceplanError(f"{where}: field 'pose': 7 finite numbers (x y z qx qy qz qw)")
    for k, o in enumerate(v["outcomes"]):
        at = f"{where}: outcomes[{k}]"
        if not isinstance(o, dict):
            raise ForceplanError(f"{at}: an object expected")
        for key in ("start", "target", "ok"):
            if key not in o:
                raise ForceplanError(f"{at}: missing field {key!r}")
        _arm_states(o["start"], f"{at}.start", none_ok=True)
        _arm_states(o["target"], f"{at}.target")
        if not isinstance(o["ok"], bool):
            raise ForceplanError(f"{at}.ok: true or false, got {o['ok']!r}")


def read_records(path: Path) -> list[dict]:
    """The task records of an ``outcomes.jsonl`` written by :func:`collect` (its meta line
    and failed workers skipped), or of a file with one task record per line.

    Raises:
        ForceplanError: the file cannot be read, a line is not JSON, a task record's field
            is missing or malformed (named with its line), or no record has outcomes.
    """
    from forceplan.planner import safeload
    from forceplan.planner.config import load_defaults

    lim = load_defaults().limits
    out = []
    text = safeload.read_text(path, lim.plan_file_bytes)  # size, UTF-8, as for plan files
    for n, line in enumerate(text.splitlines(), 1):
        d = safeload.loads_json(line, f"{path}: line {n}", lim.nesting_depth)
        v = d.get("result") if isinstance(d, dict) and d.get("ok") else d
        if isinstance(v, dict) and isinstance(v.get("outcomes"), list):
            _check_record(v, f"{path}: line {n}")
            out.append(v)
    if not out:
        raise ForceplanError(f"{path}: no task record with outcomes")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m forceplan.training.regrasp_success")
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect", help="plan tasks and keep their regrasps' outcomes")
    c.add_argument("--seeds", type=int_range(0, 2**63 - 1), nargs="+", required=True)
    c.add_argument("--tasks", type=int_range(1, 10**6), default=20)
    c.add_argument("--jobs", type=int_range(1, 1024), default=2)
    from forceplan.planner.taskgen import CATEGORIES as ALL_CATEGORIES

    c.add_argument("--categories", nargs="+", default=list(CATEGORIES), choices=ALL_CATEGORIES)
    c.add_argument("--mass", default="heavy", help="board: light, heavy or a mass in kg")
    c.add_argument("--time-limit", type=float_range(0.0), default=120.0, help="per task [s]")
    c.add_argument("--out", type=Path, required=True)
    f = sub.add_parser("fit", help="fit the model to collected outcomes")
    f.add_argument("data", type=Path, nargs="+", help="folders or outcomes.jsonl files")
    f.add_argument(
        "--lam", type=float_range(0.0, lo_open=False), default=10.0, help="L2 weight (default 10)"
    )
    f.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    try:
        if a.cmd == "collect":
            try:
                mass: str | float = float(a.mass)
            except ValueError:
                mass = a.mass
            if mass not in ("light", "heavy") and not (
                isinstance(mass, float) and np.isfinite(mass) and mass > 0
            ):
                raise ForceplanError(
                    f"--mass: light, heavy or a positive mass in kg, got {a.mass!r}"
                )
            check_output_dir(a.out)
            collect(a.seeds, a.out, a.tasks, tuple(a.categories), mass, a.jobs, a.time_limit)
            return 0
        files = [d / "outcomes.jsonl" if d.is_dir() else d for d in a.data]
        check_output_file(a.out, files)
        recs = []
        for f_ in files:
            recs += read_records(f_)
        ex = examples(recs)
        cv = cross_validated_auc(ex, a.lam)
        hand = auc(hand_set_score(ex), ex.ok)
        seeds = sorted({r["seed"] for r in recs})
        m = fit(
            ex,
            a.lam,
            f"{len(ex.ok)} one-gripper regrasps of {len(recs)} heavy-board tasks, seeds "
            f"{seeds}; cross-validated AUC {cv:.3f} (hand-set costs {hand:.3f})",
        )
        m.save(a.out)
        print(m.description)
        return 0
    except ForceplanError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
