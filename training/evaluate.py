"""``forceplan evaluate``: online grasp-pair selectors on held-out tasks.

Every selector plays the same task over the same slot pairs (the
environment's actions) with the same exact verdicts:

- ``learned``: the policy ranks the pairs by its (unmasked) logits and the
  first stable one in that order is taken, i.e. the masked argmax;
  ``checks_per_force`` is the rank of that pair (the checks it needs online).
- ``greedy``: keep the pair while it resists the force (1 check), else a stable
  pair with the fewest gripper moves, ties at random (every pair checked).
- ``min-regrasp``: the offline optimum over the same pairs (knows all forces;
  :func:`forceplan.planner.sequence.search.search_layers`), every pair checked for every force.
- ``random``: the paper's random planner: keep while stable, else uniformly
  random pairs until a stable one.

The tasks are the environment's test split (``reset(options={"split": "test"})``: test task
``k`` of a category comes from seed 1,000,000,000 + k, never drawn for training), tasks
0 .. ``tasks`` - 1 of every category. Tasks with a force that none of the pairs resists are
skipped (and counted).
"""

from __future__ import annotations

import functools
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from forceplan.envs.baselines import count_moves as count
from forceplan.envs.baselines import greedy_select
from forceplan.planner.dispatch import DispatchOptions, TaskFailure, run_tasks
from forceplan.planner.errors import ForceplanError
from forceplan.planner.sequence.search import search_layers
from forceplan.training.train import atomic_write_text, set_future

log = logging.getLogger(__name__)

SELECTORS = ("learned", "greedy", "min-regrasp", "random")


def random_select(S: np.ndarray, rng: np.random.Generator) -> tuple[list[int], int]:
    """The paper's random planner over S (P, m). Returns (pair per force, checks)."""
    cur, seq, checks = -1, [], 0
    for i in range(S.shape[1]):
        if cur >= 0:
            checks += 1
            if S[cur, i]:
                seq.append(cur)
                continue
        for j in rng.permutation(S.shape[0]):
            checks += 1
            if S[j, i]:
                cur = int(j)
                break
        seq.append(cur)
    return seq, checks


def policy_logits(model: Any, obs: dict[str, np.ndarray]) -> np.ndarray:
    """Unmasked action logits of a MaskablePPO proposer policy for one observation. Shape (P,)."""
    pol = model.policy
    t, _ = pol.obs_to_tensor(obs)
    with th.no_grad():
        feats = pol.extract_features(t, pol.pi_features_extractor)
        latent_pi = pol.mlp_extractor.forward_actor(feats)
        return pol.action_net(latent_pi)[0].numpy()


def learned_play(env: Any, model: Any, S: np.ndarray) -> tuple[int, int, int]:
    """Play the env's current task with the policy (verdicts already in the env). (moves, failed, checks)."""
    obs = env._obs()
    checks = 0
    done = False
    info: dict[str, Any] = {}
    while not done:
        i = env.force_index
        order = np.argsort(-policy_logits(model, obs), kind="stable")
        ok = S[order, i]
        rank = int(np.argmax(ok)) if ok.any() else len(order) - 1
        checks += rank + 1
        obs, _, done, _, info = env.step(int(order[rank]))
    return int(info["gripper_moves"]), int(info["failed_choices"]), checks


@functools.lru_cache(maxsize=2)
def _selector_env(policy: str | None, categories: tuple[str, ...] | None) -> tuple[Any, Any]:
    """(model, unwrapped -v0 environment) of a checkpoint, once per process."""
    import forceplan.envs  # noqa: F401
    from forceplan.envs.registration import make_v0
    from forceplan.policies.proposer import ProposerError, load_model

    model = load_model(policy)
    kw = dict(getattr(model, "forceplan_env_kwargs", {}))
    if categories:
        kw["categories"] = list(categories)
    env = make_v0(**kw).unwrapped
    if not np.array_equal(model.policy.features_extractor.pair_slots.numpy(), env.pair_slots):
        raise ProposerError(
            f"the checkpoint {policy or 'policies/checkpoints/proposer.zip'} was trained on other slot pairs "
            f"than this environment's (the board, the pose {list(env.defaults.pose)}, the grasp or collision "
            "model or the config changed); retrain it: forceplan train --config configs/training.yaml "
            "--out runs/proposer && cp runs/proposer/proposer.zip policies/checkpoints/"
        )
    return model, env


def _evaluate_task(item: tuple) -> dict[str, Any]:
    """One test task with the four selectors: {"records": [...]} or {"skipped": category}.

    ``item``: (policy, categories, category, test index, seed). Greedy's and random's
    tie-breaks come from a generator of (seed, test index), so a task's records do not
    depend on where or in which order it runs.
    """
    policy, categories, cat, k, seed = item
    model, env = _selector_env(policy, categories)
    slots = env.pair_slots
    # the category's force distribution is known online: its predicted-future table
    tables = getattr(model, "forceplan_future_tables", None) or {}
    future = getattr(model, "forceplan_future", None)
    if cat in tables:
        model.policy.features_extractor.set_future(np.array(tables[cat]))
    elif future is not None:
        set_future(model, future, [cat])
    rng = np.random.default_rng([seed, k])
    env.reset(seed=seed + k, options={"split": "test", "category": cat, "task_index": k})
    S = env.stability_matrix()
    m = S.shape[1]
    if not S.any(axis=0).all():
        return {"skipped": cat}
    base = {"category": cat, "task": env.task.name, "test_index": k, "forces": m}
    mv, failed, chk = learned_play(env, model, S)
    records = [
        {
            **base,
            "selector": "learned",
            "gripper_moves": mv,
            "failed_choices": failed,
            "checks_per_force": chk / m,
        },
    ]
    seq, chk = greedy_select(S, slots, rng)
    records.append(
        {
            **base,
            "selector": "greedy",
            "gripper_moves": count(seq, slots),
            "failed_choices": 0,
            "checks_per_force": chk / m,
        }
    )
    path = search_layers(S, slots, np.array([1.0, 1.0]))
    assert path is not None
    records.append(
        {
            **base,
            "selector": "min-regrasp",
            "gripper_moves": int(round(path.cost)),
            "failed_choices": 0,
            "checks_per_force": float(S.shape[0]),
        }
    )
    seq, chk = random_select(S, rng)
    records.append(
        {
            **base,
            "selector": "random",
            "gripper_moves": count(seq, slots),
            "failed_choices": 0,
            "checks_per_force": chk / m,
        }
    )
    return {"records": records}


def evaluate(
    policy: str | Path | None,
    tasks: int,
    seed: int,
    out: str | Path,
    categories: list[str] | None = None,
    dispatch: DispatchOptions | None = None,
    first: int = 0,
) -> str:
    """Run the four selectors on ``tasks`` test tasks per category (test tasks ``first`` to
    ``first + tasks - 1``); write results.

    Each task is one job of :func:`forceplan.planner.dispatch.run_tasks` (``dispatch``:
    this process by default, local processes or Ray); the records are appended to
    ``out/results.jsonl`` as tasks finish. Writes ``results.json`` (records with selector,
    category, task, test_index, gripper_moves, failed_choices, checks_per_force, forces),
    ``summary.md`` and ``selectors.png`` into ``out``. Returns the summary text.
    """
    from forceplan.training.evaluate_candidates import check_test_range

    check_test_range(first, tasks)
    pol = None if policy is None else str(policy)
    cats = tuple(categories) if categories else None
    _, env = _selector_env(pol, cats)  # checks the checkpoint before any work
    work = [
        (pol, cats, cat, k, seed) for cat in env.categories for k in range(first, first + tasks)
    ]
    keys = [f"{cat}/{k}" for _, _, cat, k, _ in work]
    meta = {
        "command": "evaluate",
        "policy": pol,
        "categories": cats,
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
    skipped: dict[str, int] = {}
    for key, r in zip(keys, res, strict=True):
        if isinstance(r, TaskFailure):
            raise ForceplanError(f"evaluate: task {key} failed: {r.reason}")
        if "skipped" in r:
            skipped[r["skipped"]] = skipped.get(r["skipped"], 0) + 1
        else:
            records.extend(r["records"])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "results.json", json.dumps(records, indent=1))
    text = summarize(records, skipped, tasks, seed)
    atomic_write_text(out / "summary.md", text)
    plot(records, out / "selectors.png")
    return text


def _ms(v: list[float]) -> str:
    return f"{np.mean(v):.2f} ± {np.std(v):.2f}" if v else "-"


def summarize(records: list[dict[str, Any]], skipped: dict[str, int], tasks: int, seed: int) -> str:
    """Markdown table: mean ± std of gripper moves, failed choices and checks per force."""
    cats = sorted({r["category"] for r in records})
    lines = [
        f"# Online selectors on held-out tasks ({tasks} per category, seed {seed})",
        "",
        "| category | selector | gripper moves | failed choices | checks / force |",
        "| --- | --- | --- | --- | --- |",
    ]
    gaps = []
    for c in cats:
        for s in SELECTORS:
            rr = [r for r in records if r["category"] == c and r["selector"] == s]
            lines.append(
                f"| {c} | {s} | {_ms([r['gripper_moves'] for r in rr])} | "
                f"{_ms([r['failed_choices'] for r in rr])} | {_ms([r['checks_per_force'] for r in rr])} |"
            )
        mean = {
            s: np.mean(
                [r["gripper_moves"] for r in records if r["category"] == c and r["selector"] == s]
            )
            for s in SELECTORS
        }
        gap = mean["greedy"] - mean["min-regrasp"]
        closed = (mean["greedy"] - mean["learned"]) / gap if gap > 0 else float("nan")
        gaps.append(
            f"- {c}: learned {mean['learned']:.2f}, greedy {mean['greedy']:.2f}, "
            f"min-regrasp {mean['min-regrasp']:.2f} moves; gap greedy -> min-regrasp closed: "
            f"{100 * closed:.0f}%"
        )
    lines += [
        "",
        "Gap closed by the learned selector (greedy - learned) / (greedy - min-regrasp):",
        "",
    ]
    lines += gaps
    if skipped:
        lines += [
            "",
            "Skipped (a force no slot pair resists): "
            + ", ".join(f"{k}: {v}" for k, v in sorted(skipped.items())),
        ]
    lines += ["", "![selectors](selectors.png)", ""]
    return "\n".join(lines)


def plot(records: list[dict[str, Any]], path: Path) -> None:
    """Bar chart of mean gripper moves per category and selector (written atomically)."""
    import os

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cats = sorted({r["category"] for r in records})
    fig = Figure(figsize=(7, 3.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(111)
    w = 0.2
    for k, s in enumerate(SELECTORS):
        vals = [
            np.mean(
                [r["gripper_moves"] for r in records if r["category"] == c and r["selector"] == s]
                or [0]
            )
            for c in cats
        ]
        ax.bar(np.arange(len(cats)) + (k - 1.5) * w, vals, w, label=s)
    ax.set_xticks(np.arange(len(cats)), cats, fontsize=8)
    ax.set_ylabel("gripper moves")
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.png")
    fig.savefig(tmp)
    os.replace(tmp, path)
