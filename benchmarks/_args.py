"""Argument types shared by the benchmark scripts."""

from __future__ import annotations

import argparse


def masses(text: str) -> list[float]:
    """``--masses``: comma-separated board masses [kg], each positive (argparse type)."""
    try:
        out = [float(m) for m in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a list of numbers: {text!r}") from None
    if any(not m > 0 for m in out):
        raise argparse.ArgumentTypeError(f"every mass must be positive [kg]: {text!r}")
    return out
