"""Gymnasium environments of forceplan, and the MuJoCo scene (:mod:`forceplan.envs.scene`).

``import forceplan`` registers ``forceplan/BaxterForceSequence-v3`` (and ``-v2``, ``-v1``,
``-v0``) with Gymnasium as soon as Gymnasium is imported
(:mod:`forceplan.envs.registration`); the environment module itself is imported lazily by
``gymnasium.make``.
"""

from __future__ import annotations

from forceplan.envs.registration import ENV_ID, ENV_ID_V0, ENV_ID_V1, ENV_ID_V2, register_envs

__all__ = ["ENV_ID", "ENV_ID_V0", "ENV_ID_V1", "ENV_ID_V2", "register_envs"]
