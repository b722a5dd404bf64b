"""Exceptions of the planner package. Each carries what is needed to debug it."""

from __future__ import annotations


class ForceplanError(Exception):
    """Base class of every error the planner reports to a user."""


class TaskFileError(ForceplanError):
    """A task or plan file is malformed.

    Attributes:
        path: The file.
        field: The offending field, as a dotted path (``forces[3].point``).
        reason: What is wrong with it.
    """

    def __init__(self, path: str, field: str, reason: str) -> None:
        self.path = str(path)
        self.field = field
        self.reason = reason
        super().__init__(f"{self.path}: field '{field}': {reason}")


class InfeasibleTaskError(ForceplanError):
    """The task cannot be planned with the samples drawn.

    Attributes:
        force_index: Index of the first force no sampled configuration resists,
            or None when the failure is not about a force (an unreachable pose).
        reason: Human-readable explanation with the numbers behind it.
    """

    def __init__(self, reason: str, force_index: int | None = None) -> None:
        self.force_index = force_index
        self.reason = reason
        super().__init__(reason)


class RegraspFailedError(ForceplanError):
    """A regrasp between two configurations of the stable sequence failed."""

    def __init__(self, reason: str, from_index: int, to_index: int) -> None:
        self.from_index = from_index
        self.to_index = to_index
        self.reason = reason
        # from_index < 0: no single regrasp is to blame (the outer loop gave up)
        super().__init__(
            reason if from_index < 0 else f"regrasp {from_index} -> {to_index}: {reason}"
        )


class PlanningTimeout(ForceplanError):
    """The planning time budget ran out."""
