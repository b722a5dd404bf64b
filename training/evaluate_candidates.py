"""``forceplan evaluate --selector NAME=CKPT ...``: candidate selectors on the test split of ``-v3``.

Every selector plays the same test tasks (task ``k`` of a category from seed
1,000,000,000 + k) of ``forceplan/BaxterForceSequence-v3`` with the same exact verdicts:

- each named checkpoint (:mod:`forceplan.training.candidates`), masked argmax of its logits;
- ``ranked``: always candidate 0, the environment's ranking (fewest expected gripper
  moves over sampled futures, :mod:`forceplan.envs.hindsight`), no learning;
- ``untrained``: the selector before any training (uniform over the candidates; the
  argmax takes the first of the ties, i.e. candidate 0 as well, so it is reported from
  seeded uniform draws instead);
- ``greedy`` and ``min-regrasp``: the episode's baselines (``info["baseline"]``).

Records carry ``selector``, ``category``, ``task``, ``test_index``, ``gripper_moves``,
``failed_choices`` and ``checks_per_force`` (the verdicts the episode asked for per force;
min-regrasp's is every pair; greedy's record has none).

A refused choice where a stable pair existed counts as 2 moves (as the environment's
score does). The summary gives mean moves and the share of the gap from greedy to
min-regrasp closed, per category and on average over the categories.
"""

from __future__ import annotations

import functools
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.planner.dispatch import DispatchOptions, TaskFailure, run_tasks
from forceplan.planner.errors import ForceplanError
from forceplan.training.train import atomic_write_text

log = logging.getLogger(__name__)

#: Rows every evaluation has besides the named checkpoints.
FIXED = ("ranked", "untrained", "greedy", "min-regrasp")
CATEGORIES = ("random-drilling", "tick-drilling", "drilling-cutting", "circle-cutting")


def check_test_range(first: int, tasks: int) -> None:
    """Refuse test task indices past the test split (``first + tasks`` <= 10,000).

    Raises:
        ForceplanError: naming ``--first`` and ``--tasks``.
    """
    from forceplan.envs.force_sequence import TEST_SIZE

    if first < 0 or first + tasks > TEST_SIZE:
        raise ForceplanError(
            f"--first {first} --tasks {tasks}: the test split has tasks 0-{TEST_SIZE - 1} "
            "per category"
        )


@functools.lru_cache(maxsize=8)
def _model(path: str) -> Any:
    from forceplan.training.candidates import load_selector

    return load_selector(path)


@functools.lru_cache(maxsize=1)
def _env() -> Any:
    import gymnasium as gym

    import forceplan.envs  # noqa: F401
    from forceplan.envs.registration import ENV_ID

    return gym.make(ENV_ID).unwrapped


def _play(env: Any, cat: str, k: int, pick: Any) -> tuple[int, dict[str, Any]]:
    """Play test task k of a category with ``pick(obs) -> action``. (adjusted moves, info)

    ``info`` is the last step's, with ``checks_per_force`` added (the verdicts the
    episode asked for, the masks' included, per force)."""
    obs, _ = env.reset(options={"split": "test", "category": cat, "task_index": k})
    done = False
    info: dict[str, Any] = {}
    while not done:
        obs, _, done, _, info = env.step(pick(obs))
    info["checks_per_force"] = info["total_checks"] / len(env.task.forces)
    return int(info["gripper_moves"] + 2 * info["avoidable_failures"]), info


def _record(base: dict[str, Any], name: str, moves: int, info: dict[str, Any]) -> dict[str, Any]:
    """One selector's record of a task (the fields of ``forceplan evaluate``'s records)."""
    return {
        **base,
        "selector": name,
        "gripper_moves": moves,
        "failed_choices": int(info["failed_choices"]),
        "checks_per_force": float(info["checks_per_force"]),
    }


def _evaluate_task(item: tuple) -> list[dict[str, Any]]:
    """One test task with every selector (a worker's job). ``item``: (selectors, cat, k, seed)."""
    selectors, cat, k, seed = item
    env = _env()
    records = []
    info: dict[str, Any] = {}
    for name, path in selectors:
        model = _model(path)

        def pick(obs: dict[str, np.ndarray], model: Any = model) -> int:
            a, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
            return int(a)

        moves, info = _play(env, cat, k, pick)
        base = {"category": cat, "task": env.task.name, "test_index": k}
        records.append(_record(base, name, moves, info))
    moves, info = _play(env, cat, k, lambda obs: 0)
    base = {"category": cat, "task": env.task.name, "test_index": k}
    records.append(_record(base, "ranked", moves, info))
    rng = np.random.default_rng([seed, k])
    moves, info = _play(
        env, cat, k, lambda obs: int(rng.choice(np.flatnonzero(env.action_masks())))
    )
    records.append(_record(base, "untrained", moves, info))
    # the last episode's baselines (the same task for every play)
    refused = len(env.baselines().infeasible_forces)
    for name, checks in (("greedy", None), ("min_regrasp", env.space.n_pairs)):
        rec = {
            **base,
            "selector": name.replace("_", "-"),
            "gripper_moves": int(info["baseline"][name]),
            "failed_choices": refused,
        }
        if checks is not None:
            rec["checks_per_force"] = float(checks)  # every pair against every force
        records.append(rec)
    return records


def parse_selectors(specs: list[str]) -> list[tuple[str, str]]:
    """``NAME=CKPT`` arguments as (name, path) pairs; ``NAME`` alone names the shipped
    selector (:data:`forceplan.policies.candidate_selector.SELECTOR_CHECKPOINT`).

    Raises:
        ForceplanError: a malformed spec, a reserved or repeated name, a missing file.
    """
    from forceplan.policies.candidate_selector import SELECTOR_CHECKPOINT

    out: list[tuple[str, str]] = []
    for s in specs:
        name, sep, path = s.partition("=")
        if not sep:
            path = str(SELECTOR_CHECKPOINT)
        if not name or not path:
            raise ForceplanError(
                f"--selector {s!r}: expected NAME=CHECKPOINT (or NAME for the shipped selector)"
            )
        if name in FIXED or name in {n for n, _ in out}:
            raise ForceplanError(f"--selector {s!r}: the name {name!r} is taken")
        if not Path(path).is_file():
            raise ForceplanError(f"--selector {s!r}: {path} does not exist")
        out.append((name, path))
    return out


def evaluate_selectors(
    selectors: list[tuple[str, str]],
    tasks: int,
    seed: int,
    out: str | Path,
    categories: list[str] | None = None,
    dispatch: DispatchOptions | None = None,
    first: int = 0,
) -> str:
    """Play every selector on ``tasks`` test tasks per category (test tasks ``first`` to
    ``first + tasks - 1``); write results.json, summary.md."""
    check_test_range(first, tasks)
    for _, path in selectors:
        _model(path)  # refuses a bad checkpoint before any work
    cats = list(categories or CATEGORIES)
    for c in cats:
        if c not in CATEGORIES:
            raise ForceplanError(f"--categories: {c!r} is not one of {', '.join(CATEGORIES)}")
    sel = tuple(selectors)
    work = [(sel, c, k, seed) for c in cats for k in range(first, first + tasks)]
    keys = [f"{c}/{k}" for _, c, k, _ in work]
    meta = {
        "command": "evaluate --selector",
        "selectors": sel,
        "tasks": tasks,
        "first": first,
        "seed": seed,
    }
    res = run_tasks(
        work,
        _evaluate_task,
        keys,
        dispatch or DispatchOptions(progress=False),
        results_path=Path(out) / "results.jsonl",
        meta=meta,
        desc="evaluate",
    )
    records: list[dict[str, Any]] = []
    for key, r in zip(keys, res, strict=True):
        if isinstance(r, TaskFailure):
            raise ForceplanError(f"evaluate: task {key} failed: {r.reason}")
        records.extend(r)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.json", json.dumps(records, indent=1))
    text = summarize(records, [n for n, _ in selectors], tasks, first)
    atomic_write_text(out / "summary.md", text)
    return text


def gap_closed(records: list[dict[str, Any]], selector: str, category: str) -> float:
    """(greedy - selector) / (greedy - min-regrasp) of the mean moves over a category's tasks."""

    def mean(s: str) -> float:
        return float(
            np.mean(
                [
                    r["gripper_moves"]
                    for r in records
                    if r["selector"] == s and r["category"] == category
                ]
            )
        )

    g, b = mean("greedy"), mean("min-regrasp")
    return (g - mean(selector)) / (g - b) if g > b else float("nan")


def summarize(records: list[dict[str, Any]], names: list[str], tasks: int, first: int = 0) -> str:
    """Markdown: mean moves per category and selector, and the share of the gap closed."""
    cats = [c for c in CATEGORIES if any(r["category"] == c for r in records)]
    rows = [*names, "ranked", "untrained", "greedy", "min-regrasp"]
    lines = [
        f"# Candidate selectors on the test split (tasks {first}-{first + tasks - 1} of "
        "each category)",
        "",
        "Mean gripper moves (a refused avoidable choice counts 2), and in brackets the share",
        "of the gap from greedy to min-regrasp closed.",
        "",
        "| selector | " + " | ".join(cats) + " | mean gap closed |",
        "| --- |" + " --- |" * (len(cats) + 1),
    ]
    for s in rows:
        cells, gaps = [], []
        for c in cats:
            v = [r["gripper_moves"] for r in records if r["selector"] == s and r["category"] == c]
            gap = gap_closed(records, s, c)
            gaps.append(gap)
            cells.append(f"{np.mean(v):.2f} ({100 * gap:.0f}%)")
        lines.append(f"| {s} | " + " | ".join(cells) + f" | {100 * np.nanmean(gaps):.0f}% |")
    lines.append("")
    return "\n".join(lines)


__all__ = ["check_test_range", "evaluate_selectors", "gap_closed", "parse_selectors", "summarize"]
