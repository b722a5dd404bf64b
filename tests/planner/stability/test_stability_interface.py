"""The common interface of Eq. 1 (:mod:`forceplan.planner.stability.base`): shapes,
validation and how a bound hands its undecided cases to the exact check."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
import pytest

from forceplan.planner.model.grasps import grasp_rotation
from forceplan.planner.model.wrench import WrenchBox
from forceplan.planner.stability.base import (
    Configuration,
    ConservativeCheck,
    Decisions,
    StabilityCheck,
    as_wrenches,
    configuration_key,
    grasp_key,
)
from forceplan.planner.stability.lp import Grip, HighsCheck, LinprogCheck
from forceplan.planner.stability.table import TableCheck
from forceplan.planner.stability.zonotope import ZonotopeCheck

#: The paper's grasp wrench box (configs/defaults.yaml), stated here so the hand cases are
#: fixed whatever the configs say.
BOX = WrenchBox((13.0, 40.0, 13.0, 0.3, 0.05, 0.1), 100.0)


def _grip(x: float, inward: float, effort: float = 1e6) -> Grip:
    J = np.zeros((6, 7))
    J[:, :6] = np.eye(6)
    R = grasp_rotation(np.array([inward, 0.0, 0.0]), 1, 0.0)
    return Grip(pin.SE3(R, np.array([x, 0.0, 0.0])), J, np.full(7, effort))


PAIR = [_grip(-0.3, 1.0), _grip(0.3, -1.0)]
#: Forces along x at the origin: the facing pair holds |F| <= 13 + 100 N.
WRENCHES = np.array([[f, 0, 0, 0, 0, 0] for f in (0.0, 50.0, 110.0, 116.0, -1e4)])
HELD = np.array([True, True, True, False, False])


class _Counting(StabilityCheck):
    """An exact check that records what it is asked."""

    def __init__(self) -> None:
        self.box = BOX
        self.asked: list[int] = []
        self._inner = LinprogCheck(BOX)

    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        self.asked.append(len(as_wrenches(wrenches)))
        return self._inner.check(configs, wrenches)


class _Undecided(ConservativeCheck):
    """A bound that decides nothing but the zero wrench (stable)."""

    def decide(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> Decisions:
        cs, w = self._prepare(configs, wrenches)
        zero = np.broadcast_to(~np.any(w, axis=1), (len(cs), len(w)))
        return Decisions(zero.copy(), np.zeros((len(cs), len(w)), dtype=bool))


@pytest.mark.parametrize(
    "make", [LinprogCheck, HighsCheck, TableCheck, ZonotopeCheck], ids=lambda m: m.__name__
)
def test_shapes_and_verdicts(make) -> None:
    chk = make(BOX)
    got = chk.check([PAIR, PAIR[::-1]], WRENCHES)
    assert got.shape == (2, len(WRENCHES)) and got.dtype == bool
    np.testing.assert_array_equal(got, np.stack([HELD, HELD]))
    # one wrench (6,) is one column; no configuration is no row
    assert chk.check([PAIR], WRENCHES[1]).shape == (1, 1)
    assert chk.check([], WRENCHES).shape == (0, len(WRENCHES))
    d = chk.decide([PAIR], WRENCHES)
    assert not (d.stable & d.unstable).any()
    assert np.all(d.stable <= HELD) and np.all(d.unstable <= ~HELD)


def test_validation() -> None:
    with pytest.raises(ValueError, match=r"\(m, 6\)"):
        as_wrenches(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="grips"):
        TableCheck(BOX).check([PAIR[:1]], WRENCHES)
    with pytest.raises(ValueError, match="grips"):
        HighsCheck(BOX).check([PAIR + PAIR[:1]], WRENCHES)


def test_bound_sends_only_undecided_cases_to_the_exact_check() -> None:
    exact = _Counting()
    bound = _Undecided(BOX, exact)
    np.testing.assert_array_equal(bound.check([PAIR, PAIR], WRENCHES), np.stack([HELD, HELD]))
    assert exact.asked == [len(WRENCHES) - 1] * 2  # the zero wrench was decided
    assert isinstance(_Undecided(BOX).exact, HighsCheck)


def test_keys() -> None:
    weak = [_grip(-0.3, 1.0, effort=1.0), PAIR[1]]
    assert grasp_key(weak) == grasp_key(PAIR)
    assert configuration_key(weak) != configuration_key(PAIR)
    assert grasp_key(PAIR) != grasp_key(PAIR[::-1])
