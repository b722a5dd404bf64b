"""Gymnasium environments of forceplan.

Importing :mod:`envs` registers ``forceplan/BaxterForceSequence-v0`` (the
``gymnasium.envs`` entry point of the package calls :func:`register_envs` too).
The environment module itself is imported lazily by ``gymnasium.make``.
"""

from __future__ import annotations

import gymnasium

ENV_ID = "forceplan/BaxterForceSequence-v0"


def register_envs() -> None:
    """Register forceplan's environments with Gymnasium (idempotent)."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(id=ENV_ID, entry_point="envs.force_sequence:BaxterForceSequenceEnv")


register_envs()

__all__ = ["ENV_ID", "register_envs"]
