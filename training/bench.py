"""``forceplan bench proposer``: min-regrasp seeded by the learned proposer vs uniform sampling.

Per held-out task:

- ``uniform``: ``plan_min_regrasp`` with the configs' sample count, uniform sampling.
- ``learned``: ``plan_min_regrasp`` with ``learned_samples`` (default a fifth)
  samples, a fraction ``1 - mix`` of them proposed by
  :class:`forceplan.policies.proposer.LearnedProposer` bound to the task (default
  checkpoint: ``policies/checkpoints/proposer_offline.zip``, 1,024 slot pairs,
  else the online one). Its default mode is ``candidates`` when the checkpoint has
  a pair-conditioned stability head (the shipped offline one does): every
  candidate configuration at the pose is scored, and the configurations on the
  cheapest predicted stable sequences come first, then per-force draws at
  softmax temperature 1.0; else ``plan`` (the same over the listed slot pairs).

``proposals_to_first_stable`` is, averaged over the task's forces, how many
pairs the sampler proposes (without replacement) before the first one that
resists the force: uniform over compatible arm-state pairs, or from the
learned distribution (over every candidate configuration with a pair head, else
over the listed slot pairs), at most ``CAP + 1``. A force that no compatible pair at
the pose resists (checked exhaustively) has no first stable pair for any sampler: it is
left out of the mean and counted in ``unresistable_forces`` (the mean is None when
every force is). ``stability_checks`` counts the planner's (configuration, force)
verdicts.
"""

from __future__ import annotations

import functools
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from forceplan.planner.dispatch import DispatchOptions, TaskFailure, run_tasks
from forceplan.planner.errors import InfeasibleTaskError
from forceplan.planner.sequence import MinRegraspOptions, plan_min_regrasp
from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.taskgen import generate_tasks
from forceplan.training.train import atomic_write_text

log = logging.getLogger(__name__)

CAP = 500  # most proposals drawn for one force


def _first_stable(problem: Layer1Problem, candidates: np.ndarray, w: np.ndarray) -> int | None:
    """1 + index of the first candidate arm-state pair resisting w: CAP + 1 if none of the
    first CAP does while some compatible pair at the pose does, None if no compatible pair
    resists w at all (no sampler has a first stable pair to find)."""
    for k, pair in enumerate(candidates[:CAP]):
        if problem.table(pair[None]).check(w[None])[0, 0]:
            return k + 1
    return CAP + 1 if _resistible(problem, w) else None


def _resistible(problem: Layer1Problem, w: np.ndarray) -> bool:
    """Whether some compatible arm-state pair at the pose resists w (exhaustive, in chunks)."""
    allp = np.argwhere(problem.reach.compatible)
    for s in range(0, len(allp), 4096):
        if problem.table(allp[s : s + 4096]).check(w[None]).any():
            return True
    return False


def _mean_defined(v: list[int | None]) -> float | None:
    """Mean of the forces' counts that are defined (None: no force has one)."""
    d = [x for x in v if x is not None]
    return float(np.mean(d)) if d else None


def proposals_uniform(problem: Layer1Problem, rng: np.random.Generator) -> float | None:
    """Mean over the resistible forces of the uniform sampler's proposals to the first
    stable pair (None: no force is resistible)."""
    allp = np.argwhere(problem.reach.compatible)
    return _mean_defined(
        [
            _first_stable(problem, allp[rng.permutation(len(allp))[:CAP]], w)
            for w in problem.wrenches
        ]
    )


def proposals_learned(
    problem: Layer1Problem, proposer: Any, rng: np.random.Generator
) -> float | None:
    """Mean over the resistible forces of the learned sampler's proposals to the first
    stable pair (:meth:`forceplan.policies.proposer.LearnedProposer.state_order`)."""
    return _mean_defined(
        [
            _first_stable(problem, proposer.state_order(problem.reach, i, rng), w)
            for i, w in enumerate(problem.wrenches)
        ]
    )


@functools.lru_cache(maxsize=4)
def _proposer(policy: str | None, temperature: float, mode: str | None) -> Any:
    """The learned proposer, loaded once per worker process."""
    from forceplan.policies.proposer import LearnedProposer

    return LearnedProposer(policy, temperature=temperature, mode=mode)


def _task_records(item: tuple) -> list[dict[str, Any]]:
    """Both samplers on one task: its two records (a worker's job)."""
    from forceplan.planner.task import task_from_dict

    (
        policy,
        (temperature, mode),
        cat,
        cseed,
        k,
        (name, task_dict),
        (samples, learned_samples, mix),
    ) = item
    base = _proposer(policy, temperature, mode)
    task = task_from_dict(task_dict, name)
    problem = Layer1Problem(task)
    n = samples or problem.defaults.samples
    nl = learned_samples or max(n // 5, 1)
    common = {"category": cat, "task": task.name, "seed": cseed, "forces": len(task.forces)}
    records = []
    unresistable: int | None = None
    for sampler in ("uniform", "learned"):
        rng = np.random.default_rng([cseed, k])
        prop = base.bind(task) if sampler == "learned" else None
        opts = MinRegraspOptions(samples=n if prop is None else nl, mix=mix)
        try:
            r = plan_min_regrasp(problem, rng, opts, proposer=prop)
            res = {
                "success": True,
                "gripper_moves": r.gripper_moves,
                "stability_checks": r.stability_checks,
                "samples": r.samples,
            }
        except InfeasibleTaskError as e:
            res = {
                "success": False,
                "gripper_moves": None,
                "stability_checks": None,
                "samples": opts.samples,
                "error": str(e),
            }
        prng = np.random.default_rng([cseed, k, 1])
        pf = proposals_learned(problem, prop, prng) if prop else proposals_uniform(problem, prng)
        if unresistable is None:  # the same for both samplers
            unresistable = sum(not _resistible(problem, w) for w in problem.wrenches)
        records.append(
            {
                **common,
                "sampler": sampler,
                "planner": "min-regrasp",
                **res,
                "proposals_to_first_stable": pf,
                "unresistable_forces": unresistable,
            }
        )
    log.info("bench proposer: %s %d", cat, k + 1)
    return records


def bench_proposer(
    policy: str | Path | None,
    tasks: int,
    seed: int,
    out: str | Path,
    samples: int | None = None,
    learned_samples: int | None = None,
    mix: float = 0.2,
    categories: list[str] | None = None,
    temperature: float = 1.0,
    mode: str | None = None,
    dispatch: DispatchOptions | None = None,
) -> str:
    """Run the benchmark and write ``results.json`` and ``summary.md`` into ``out``.

    Each task is one job of :func:`forceplan.planner.dispatch.run_tasks` (``dispatch``:
    this process by default, local processes or Ray), planned from its own seeds; the
    records are appended to ``out/results.jsonl`` as tasks finish.
    """
    from forceplan.policies.proposer import OFFLINE_CHECKPOINT

    if policy is None and OFFLINE_CHECKPOINT.is_file():
        policy = OFFLINE_CHECKPOINT
    base = _proposer(str(policy) if policy is not None else None, temperature, mode)
    kw = getattr(base.model, "forceplan_env_kwargs", {})
    cats = list(categories or kw.get("categories") or ["random-drilling"])
    work = []
    for ci, cat in enumerate(cats):
        for k, task in enumerate(generate_tasks(cat, tasks, seed + ci, mass=kw.get("mass"))):
            work.append(
                (
                    str(policy) if policy is not None else None,
                    (temperature, mode),
                    cat,
                    seed + ci,
                    k,
                    (task.name, task.to_dict()),
                    (samples, learned_samples, mix),
                )
            )
    meta = {
        "command": "bench proposer",
        "policy": str(policy),
        "tasks": tasks,
        "seed": seed,
        "samples": samples,
        "learned_samples": learned_samples,
        "mix": mix,
        "categories": cats,
        "temperature": temperature,
        "mode": mode,
    }
    opts = dispatch or DispatchOptions(progress=False)
    res = run_tasks(
        work,
        _task_records,
        [f"{w[2]}/{w[4]}" for w in work],
        opts,
        results_path=Path(out) / "results.jsonl",
        meta=meta,
        desc="bench proposer",
    )
    records: list[dict[str, Any]] = []
    for w, r in zip(work, res, strict=True):
        if not isinstance(r, TaskFailure):
            records.extend(r)
            continue
        for sampler in ("uniform", "learned"):  # its worker died twice: failed, with why
            records.append(
                {
                    "category": w[2],
                    "task": w[5][0],
                    "seed": w[3],
                    "sampler": sampler,
                    "planner": "min-regrasp",
                    "success": False,
                    "gripper_moves": None,
                    "stability_checks": None,
                    "error": f"not run: {r.reason}",
                    "proposals_to_first_stable": None,
                    "unresistable_forces": None,
                }
            )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.json", json.dumps(records, indent=1))
    text = summarize(records, tasks, seed)
    atomic_write_text(out / "summary.md", text)
    return text


def summarize(records: list[dict[str, Any]], tasks: int, seed: int) -> str:
    """Markdown table per category and sampler.

    Proposals to the first stable pair are averaged over the forces some compatible pair
    resists, over every task and again over the tasks that planned only: a task that fails
    has a force that no sample resists, which costs a sampler up to the cap (``CAP + 1``)
    for that force when some pair does resist it.
    """

    def ms(v: list[float | None]) -> str:
        v = [x for x in v if x is not None]
        return f"{np.mean(v):.2f} ± {np.std(v):.2f}" if v else "-"

    lines = [
        f"# Learned vs uniform sampling for min-regrasp ({tasks} tasks per category, seed {seed})",
        "",
        "| category | sampler | success | gripper moves | stability checks "
        "| proposals to first stable | same, planned tasks |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in sorted({r["category"] for r in records}):
        for s in ("uniform", "learned"):
            rr = [r for r in records if r["category"] == c and r["sampler"] == s]
            ok = [r for r in rr if r["success"]]
            lines.append(
                f"| {c} | {s} | {len(ok)}/{len(rr)} | {ms([r['gripper_moves'] for r in ok])} | "
                f"{ms([r['stability_checks'] for r in ok])} | "
                f"{ms([r['proposals_to_first_stable'] for r in rr])} | "
                f"{ms([r['proposals_to_first_stable'] for r in ok])} |"
            )
    lines += [
        "",
        "On the tasks both samplers planned (the moves target compares these):",
        "",
        "| category | both planned | moves uniform | moves learned | learned fewer / more "
        "| planned by uniform only / learned only |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for c in sorted({r["category"] for r in records}):
        by = {
            (r["task"], r["sampler"]): r
            for r in records
            if r["category"] == c and r["sampler"] in ("uniform", "learned")
        }
        names = sorted({t for t, _ in by})
        ok = {k for k, r in by.items() if r["success"]}

        def planned(t: str, s: str, ok: set = ok) -> bool:
            return (t, s) in ok

        both = [t for t in names if planned(t, "uniform") and planned(t, "learned")]
        mu = [by[(t, "uniform")]["gripper_moves"] for t in both]
        ml = [by[(t, "learned")]["gripper_moves"] for t in both]
        fewer = sum(b < a for a, b in zip(mu, ml, strict=True))
        more = sum(b > a for a, b in zip(mu, ml, strict=True))
        only_u = sum(planned(t, "uniform") and not planned(t, "learned") for t in names)
        only_l = sum(planned(t, "learned") and not planned(t, "uniform") for t in names)
        lines.append(
            f"| {c} | {len(both)} | {ms(mu)} | {ms(ml)} | {fewer} / {more} | {only_u} / {only_l} |"
        )
    unres = [
        r["unresistable_forces"]
        for r in records
        if r["sampler"] == "uniform" and r.get("unresistable_forces") is not None
    ]
    if unres:
        lines += [
            "",
            f"Forces that no compatible pair at the pose resists (left out of the proposal "
            f"counts): {sum(unres)} in {sum(x > 0 for x in unres)} of {len(unres)} tasks.",
        ]
    u = [r for r in records if r["sampler"] == "uniform" and r["success"]]
    learned = [r for r in records if r["sampler"] == "learned" and r["success"]]
    if u and learned:
        ratio = np.mean([r["stability_checks"] for r in u]) / np.mean(
            [r["stability_checks"] for r in learned]
        )
        lines += [
            "",
            f"Checks ratio uniform / learned: {ratio:.1f}x; mean moves uniform "
            f"{np.mean([r['gripper_moves'] for r in u]):.2f}, learned "
            f"{np.mean([r['gripper_moves'] for r in learned]):.2f}.",
        ]
    return "\n".join(lines) + "\n"
