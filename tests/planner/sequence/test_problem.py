"""Layer 1's sampler: the pairs drawn are the compatible, collision-free ones, in order."""

from __future__ import annotations

import numpy as np

from forceplan.planner.sequence.problem import Layer1Problem
from forceplan.planner.taskgen import generate_tasks


def _reference(problem: Layer1Problem, n: int, rng: np.random.Generator, prop: np.ndarray):
    """The sampler one pair at a time: each pair checked by ``pair_free`` as drawn."""
    comp = problem.reach.compatible
    nr = comp.shape[1]
    seen: set[int] = set()
    out: list[tuple[int, int]] = []

    def take(cands) -> None:
        for a, b in cands:
            a, b = int(a), int(b)
            if a * nr + b in seen or len(out) >= n:
                continue
            seen.add(a * nr + b)
            if comp[a, b] and problem.reach.pair_free(a, b):
                out.append((a, b))

    take(prop)
    allp = np.argwhere(comp)
    order = rng.permutation(len(allp))
    for start in range(0, len(allp), 4 * n + 64):
        if len(out) >= n:
            break
        take(allp[order[start : start + 4 * n + 64]])
    return np.array(out, dtype=int).reshape(-1, 2)


def test_sample_pairs_is_the_pair_by_pair_sampler() -> None:
    task = generate_tasks("tick-drilling", 1, 0, mass="light")[0]
    problem = Layer1Problem(task)
    comp = problem.reach.compatible
    # proposals: repeats and incompatible pairs come first
    prop = np.vstack([np.argwhere(comp)[:5], np.argwhere(comp)[:2], np.argwhere(~comp)[:2]])

    def proposer(reach, rng, k):  # noqa: ANN001, ANN202
        return prop

    for n, pr in ((700, None), (50, proposer)):
        got = problem.sample_pairs(n, np.random.default_rng(4), pr, mix=0.5)
        want = _reference(
            problem, n, np.random.default_rng(4), prop if pr else np.zeros((0, 2), int)
        )
        assert np.array_equal(got, want)
        assert len(got) == n and len({tuple(p) for p in got}) == n
        assert problem.reach.free_matrix()[got[:, 0], got[:, 1]].all()
