"""Training and evaluation of the learned grasp proposer (stable-baselines3 / sb3-contrib)."""

from __future__ import annotations
