"""The common interface of the implementations of Eq. 1.

Eq. 1 asks whether the grippers holding the board can balance an external wrench:
whether gripper wrenches f_i exist, each in its gripper's wrench box, whose joint
torques stay within the arms' effort limits, with W f = -w.

* A *configuration* is the grips holding the board: a sequence of one or two
  :class:`forceplan.planner.stability.lp.Grip` (object_T_gripper in the object frame
  [m], the gripper Jacobian in the gripper frame (LOCAL), shape (6, 7), and the joint
  effort limits, shape (7,) [N·m]). The object pose does not enter: every wrench is
  given in the object frame.
* A *wrench* is [Fx, Fy, Fz, Mx, My, Mz] [N, N·m] acting on the board, in the object
  frame about the object origin, the board's weight included (what the grippers must
  balance); ``wrenches`` has shape (m, 6).
* The *verdicts* have shape (n_configs, m), bool: True where configuration i is stable
  against wrench j.

:class:`StabilityCheck` is the exact interface; :class:`ConservativeCheck` is that of
the bounds, which :meth:`~ConservativeCheck.decide` part of the cases with certainty
(:class:`Decisions`) and leave the rest to an exact check.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from forceplan.planner.model.wrench import WrenchBox
    from forceplan.planner.stability.lp import Grip

#: The grips holding the board (one or two), in the order the implementation stacks them.
Configuration = Sequence["Grip"]


@dataclass(frozen=True)
class Decisions:
    """The certain verdicts of a bound; where neither is set the case is undecided.

    Attributes:
        stable: Certainly stable. Shape (n_configs, m) bool.
        unstable: Certainly unstable. Shape (n_configs, m) bool.
    """

    stable: np.ndarray
    unstable: np.ndarray

    @property
    def decided(self) -> np.ndarray:
        """Shape (n_configs, m) bool."""
        return self.stable | self.unstable


def grasp_key(config: Configuration) -> bytes:
    """A key of a configuration's grasps alone (what the grasp-only factorisations depend on)."""
    return b"".join(np.asarray(g.grasp.homogeneous, dtype=float).tobytes() for g in config)


def configuration_key(config: Configuration) -> bytes:
    """A key of a configuration: its grasps, Jacobians and effort limits."""
    parts = [grasp_key(config)]
    for g in config:
        parts.append(np.asarray(g.jacobian, dtype=float).tobytes())
        parts.append(np.asarray(g.effort, dtype=float).tobytes())
    return b"".join(parts)


def as_wrenches(wrenches: np.ndarray) -> np.ndarray:
    """``wrenches`` as a float array of shape (m, 6) (one wrench (6,) becomes (1, 6)).

    Raises:
        ValueError: Any other shape.
    """
    w = np.atleast_2d(np.asarray(wrenches, dtype=float))
    if w.ndim != 2 or w.shape[1] != 6:
        raise ValueError(f"wrenches must have shape (m, 6), not {np.shape(wrenches)}")
    return w


class StabilityCheck(ABC):
    """Eq. 1 for many configurations against many wrenches (see the module docstring).

    Attributes:
        box: The grasp wrench box of every gripper.
        grip_counts: The numbers of grips per configuration the implementation handles.
    """

    box: WrenchBox
    grip_counts: frozenset[int] = frozenset({1, 2})

    @abstractmethod
    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        """Verdicts of every configuration against every wrench.

        Args:
            configs: n configurations, each of ``len`` in :attr:`grip_counts`.
            wrenches: Shape (m, 6) [N, N·m], object frame about its origin, weight included.

        Returns:
            Shape (n, m) bool, True where stable.
        """

    def decide(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> Decisions:
        """The certain verdicts: for an exact check, every verdict of :meth:`check`."""
        v = self.check(configs, wrenches)
        return Decisions(v, ~v)

    def supports(self, config: Configuration) -> bool:
        """Whether the implementation handles this configuration's number of grips."""
        return len(config) in self.grip_counts

    def _prepare(
        self, configs: Sequence[Configuration], wrenches: np.ndarray
    ) -> tuple[list[tuple[Grip, ...]], np.ndarray]:
        """Configurations as tuples and wrenches as (m, 6), both validated.

        Raises:
            ValueError: A configuration with an unsupported number of grips, or wrenches
                of another shape than (m, 6).
        """
        out = [tuple(c) for c in configs]
        for c in out:
            if not self.supports(c):
                raise ValueError(
                    f"{type(self).__name__} handles {sorted(self.grip_counts)} grips, not {len(c)}"
                )
        return out, as_wrenches(wrenches)


class ConservativeCheck(StabilityCheck):
    """A bound: certain verdicts for part of the cases, an exact check for the rest.

    :meth:`decide` never contradicts Eq. 1; :meth:`check` completes its decisions with
    ``exact`` (by default :class:`forceplan.planner.stability.lp.HighsCheck`), one
    configuration at a time, on the undecided wrenches only.

    Args:
        box: Grasp wrench box.
        exact: The exact check of what the bound leaves undecided.
    """

    def __init__(self, box: WrenchBox, exact: StabilityCheck | None = None) -> None:
        self.box = box
        self._exact = exact

    @property
    def exact(self) -> StabilityCheck:
        """The exact check of the undecided cases."""
        if self._exact is None:
            from forceplan.planner.stability.lp import HighsCheck

            self._exact = HighsCheck(self.box)
        return self._exact

    @abstractmethod
    def decide(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> Decisions:
        """The certain verdicts (shape (n, m) each); the rest is undecided."""

    def check(self, configs: Sequence[Configuration], wrenches: np.ndarray) -> np.ndarray:
        cs, w = self._prepare(configs, wrenches)
        d = self.decide(cs, w)
        out = d.stable.copy()
        open_ = ~d.decided
        for i in np.flatnonzero(open_.any(axis=1)):
            cols = np.flatnonzero(open_[i])
            out[i, cols] = self.exact.check([cs[i]], w[cols])[0]
        return out


__all__ = [
    "Configuration",
    "ConservativeCheck",
    "Decisions",
    "StabilityCheck",
    "as_wrenches",
    "configuration_key",
    "grasp_key",
]
