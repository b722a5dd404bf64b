"""How much of the gap from greedy to min-regrasp any online selector can close.

Random drill holes are independent draws, so while they come an online agent can do no
better than the Bayes-optimal policy over their distribution. This script computes that
policy exactly (value iteration over ``--drills`` sampled holes with the environment's
exact verdicts; the state is the held pair and the number of holes left) and plays it on
the test split:

- random-drilling: the ten holes;
- drilling-cutting: the four holes, valued by the expected fewest moves of the cut that
  follows (over ``--cuts`` sampled cuts), then the cut with its forces known in advance.

It is given more than an online agent has (the task's category, and the cut's forces
from its start), so its expected share of the gap bounds what an online selector can
close with the environment's pairs, in expectation over tasks (on a finite sample of
tasks another selector can land above it by chance: about 5 points of the gap is one
standard error over 100 tasks). The hindsight ranking of ``-v3`` (candidate 0)
plays the same tasks beside it.

    python benchmarks/online_ceiling.py --tasks 100 [--first 0]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import forceplan  # noqa: F401
from forceplan.envs import ENV_ID
from forceplan.envs.baselines import cost_to_go
from forceplan.envs.force_sequence import TEST_SEED_START
from forceplan.envs.hindsight import SlotGroups, moves_to_come, transition
from forceplan.planner.task import Task
from forceplan.planner.taskgen import _drill, _uniform_point, generate_task


def verdicts(env, forces, pose, board) -> np.ndarray:
    """Every pair against many forces, through the public API (tasks of <= 64 forces)."""
    out = []
    for k in range(0, len(forces), 64):
        env.reset(options={"task": Task(board, pose, tuple(forces[k : k + 64]), None, "probe")})
        out.append(env.stability_matrix())
    return np.concatenate(out, axis=1)


def drill_values(A: np.ndarray, M: np.ndarray, terminal: np.ndarray, n: int) -> list[np.ndarray]:
    """U[r](c): expected moves to come holding pair c with r iid holes still to come."""
    A = A[:, A.any(axis=0)]
    U = [terminal]
    for _ in range(n):
        prev, acc = U[-1], np.zeros(len(terminal))
        for f in range(A.shape[1]):
            s = np.flatnonzero(A[:, f])
            acc += np.where(A[:, f], prev, (M[:, s] + prev[s][None, :]).min(axis=1))
        U.append(acc / A.shape[1])
    return U


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=100, help="test tasks per category")
    ap.add_argument("--first", type=int, default=0, help="index of the first test task")
    ap.add_argument("--drills", type=int, default=1000, help="sampled holes")
    ap.add_argument("--cuts", type=int, default=300, help="sampled cuts")
    ap.add_argument("--seed", type=int, default=0, help="seeds the sampled holes and cuts")
    a = ap.parse_args()
    env = gym.make(ENV_ID).unwrapped
    rng = np.random.default_rng(a.seed)
    slots = env.pair_slots
    M = (slots[:, None, 0] != slots[None, :, 0]).astype(float) + (
        slots[:, None, 1] != slots[None, :, 1]
    )
    env.reset(options={"split": "test", "category": "random-drilling", "task_index": 0})
    board, pose, o = env.task.board, env.task.pose, env.defaults.tasks
    reach = env._table.reachable
    holes = [
        _drill(board, _uniform_point(board, rng, o.edge_margin), rng, o) for _ in range(a.drills)
    ]
    A = verdicts(env, holes, pose, board)
    cuts = []
    for _ in range(a.cuts):
        t = generate_task("drilling-cutting", np.random.default_rng(rng.integers(TEST_SEED_START)))
        cuts.append(verdicts(env, [f for f in t.forces if f.kind == "cut"], pose, board))
    G = SlotGroups.of(slots)
    cut_value = transition(moves_to_come(np.stack(cuts), G, reach), G).mean(axis=0)
    plans = {
        "random-drilling": (o.random_drills, drill_values(A, M, np.zeros(len(slots)), 9)),
        "drilling-cutting": (o.dc_drills, drill_values(A, M, cut_value, o.dc_drills - 1)),
    }
    for cat, (n_holes, U) in plans.items():
        rows = []
        for k in range(a.first, a.first + a.tasks):
            env.reset(options={"split": "test", "category": cat, "task_index": k})
            S, b = env.stability_matrix() & reach[:, None], env.baselines()
            cur, moves = -1, 0
            for i in range(n_holes):
                if (cur >= 0 and S[cur, i]) or not S[:, i].any():
                    continue
                cand = np.flatnonzero(S[:, i])
                q = (0 if cur < 0 else M[cur, cand]) + U[n_holes - 1 - i][cand]
                j = int(cand[np.argmin(q)])
                moves, cur = moves + (0 if cur < 0 else int(M[cur, j])), j
            rest = S[:, n_holes:][:, S[:, n_holes:].any(axis=0)]
            if rest.shape[1]:  # the cut, its forces known in advance
                V = cost_to_go(rest, slots)[:, 0]
                moves += int((M[cur] + V).min())
            obs, _ = env.reset(options={"split": "test", "category": cat, "task_index": k})
            done = False
            while not done:
                obs, _, done, _, info = env.step(0)
            hind = info["gripper_moves"] + 2 * info["avoidable_failures"]
            rows.append((moves, hind, b.greedy, b.min_regrasp))
        r = np.array(rows, float).mean(axis=0)
        gap = r[2] - r[3]
        print(
            f"{cat}: Bayes-optimal online {r[0]:.2f} moves ({100 * (r[2] - r[0]) / gap:.0f}% "
            f"of the gap), v3 hindsight {r[1]:.2f} ({100 * (r[2] - r[1]) / gap:.0f}%), "
            f"greedy {r[2]:.2f}, min-regrasp {r[3]:.2f} (test tasks {a.first}-{a.first + a.tasks - 1})"
        )


if __name__ == "__main__":
    main()
