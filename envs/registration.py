"""Registering forceplan's environments with Gymnasium (called by ``import forceplan``)."""

from __future__ import annotations

from typing import Any

#: The online grasp-selection environment: candidates ranked by their expected gripper
#: moves over sampled futures (the current version).
ENV_ID = "forceplan/BaxterForceSequence-v3"
#: Candidates ranked with the revealed forces' predicted path.
ENV_ID_V2 = "forceplan/BaxterForceSequence-v2"
#: Ranked candidates without the path lookahead.
ENV_ID_V1 = "forceplan/BaxterForceSequence-v1"
#: The first version: pair ids as actions, the observation without candidates.
ENV_ID_V0 = "forceplan/BaxterForceSequence-v0"

_ENTRY_POINT = "forceplan.envs.force_sequence:BaxterForceSequenceEnv"


def make_v0(**kwargs: Any) -> Any:
    """``gymnasium.make`` of ``-v0`` (the project's own proposer plays pair ids) without
    Gymnasium's warning that a newer version exists."""
    import warnings

    import gymnasium

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*is out of date.*")
        return gymnasium.make(ENV_ID_V0, **kwargs)


def register_envs() -> None:
    """Register forceplan's environments with Gymnasium (idempotent).

    The environment module itself is imported only by ``gymnasium.make``.
    """
    import gymnasium

    if ENV_ID_V0 not in gymnasium.registry:
        gymnasium.register(id=ENV_ID_V0, entry_point=_ENTRY_POINT)
    if ENV_ID_V1 not in gymnasium.registry:
        gymnasium.register(id=ENV_ID_V1, entry_point=_ENTRY_POINT, kwargs={"candidates": 16})
    if ENV_ID_V2 not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID_V2, entry_point=_ENTRY_POINT, kwargs={"candidates": 16, "lookahead": 8}
        )
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point=_ENTRY_POINT,
            kwargs={"candidates": 16, "lookahead": 8, "hindsight": 32},
        )


__all__ = ["ENV_ID", "ENV_ID_V0", "ENV_ID_V1", "ENV_ID_V2", "make_v0", "register_envs"]
