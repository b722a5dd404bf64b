"""The outer loop's record of layer 1's minimum over its own samples."""

from __future__ import annotations

import numpy as np

from forceplan.planner.regrasp.outer import MotionSequencePlanner
from forceplan.planner.sequence.min_regrasp import compress, lazy_search
from forceplan.planner.sequence.problem import Layer1Problem, count_moves
from forceplan.planner.taskgen import generate_tasks


def test_layer1_minimum_is_min_regrasp_on_the_same_samples() -> None:
    """The bound the moves with motion are compared with: layer 1's lazy exact search
    (another code path, stability decided lazily) over the same pairs gives the same
    minimum, and a sequence with it exists among those pairs."""
    task = generate_tasks("random-drilling", 1, 0, mass="light")[0]
    mp = MotionSequencePlanner(task, seed=3, samples=300)
    mp.rng = np.random.default_rng(mp.seed)
    mp.problem = Layer1Problem(task)
    mp._sample_configurations()
    got = mp._layer1_minimum()
    _, _, path = lazy_search(mp.problem, mp.pairs)
    assert path is not None
    assert got == count_moves(compress(path.nodes, mp.pairs)) == round(path.cost)
    assert got > 0  # random drilling at 300 samples needs regrasps: the check has teeth
