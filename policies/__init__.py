"""Learned parts of forceplan (torch). They only propose; the planner's Eq. 1 check decides.

See :mod:`forceplan.policies.proposer`.
"""

from __future__ import annotations

__all__ = ["proposer"]
