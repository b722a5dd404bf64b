"""Registering forceplan's environments with Gymnasium (called by ``import forceplan``)."""

from __future__ import annotations

#: The online grasp-selection environment.
ENV_ID = "forceplan/BaxterForceSequence-v0"


def register_envs() -> None:
    """Register forceplan's environments with Gymnasium (idempotent).

    The environment module itself is imported only by ``gymnasium.make``.
    """
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID, entry_point="forceplan.envs.force_sequence:BaxterForceSequenceEnv"
        )


__all__ = ["ENV_ID", "register_envs"]
