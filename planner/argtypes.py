"""Command-line argument types and output-path checks shared by every ``forceplan`` command.

The types reject a bad flag in argparse itself (one usage line, exit 2), before any
work starts; the path checks run before planning, so an output that cannot be
written, or that would replace one of the command's inputs, is refused at once
instead of after minutes of planning.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from forceplan.planner.errors import ForceplanError

#: Seeds are handed to ``numpy.random.default_rng``, which takes non-negative integers.
SEED_MAX = 2**63 - 1


def _parse_int(text: str) -> int:
    try:
        return int(text, 10)
    except (TypeError, ValueError):
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None


def int_range(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An argparse type: an integer in ``[lo, hi]`` (``hi`` None: no upper bound)."""

    def parse(text: str) -> int:
        v = _parse_int(text)
        if v < lo or (hi is not None and v > hi):
            rng = f"at least {lo}" if hi is None else f"between {lo} and {hi}"
            raise argparse.ArgumentTypeError(f"must be {rng}, got {v}")
        return v

    parse.__name__ = "integer"
    return parse


def float_range(lo: float, hi: float | None = None, lo_open: bool = True) -> Callable[[str], float]:
    """An argparse type: a finite number above ``lo`` (or at least it, ``lo_open=False``),
    at most ``hi``."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(f"expected a number, got {text[:40]!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {text[:40]!r}")
        if (v <= lo if lo_open else v < lo) or (hi is not None and v > hi):
            low = f"above {lo:g}" if lo_open else f"at least {lo:g}"
            raise argparse.ArgumentTypeError(
                f"must be {low}" + ("" if hi is None else f" and at most {hi:g}") + f", got {v:g}"
            )
        return v

    parse.__name__ = "number"
    return parse


#: ``--seed``: 0 .. 2**63 - 1.
seed = int_range(0, SEED_MAX)
#: ``--tasks``, ``--jobs``, ``--samples``, ``--pairs``: at least one.
positive_int = int_range(1)
#: ``--time-limit``, ``--horizon``: a positive number of seconds.
positive_float = float_range(0.0)


def _same_file(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _first_existing(p: Path) -> Path:
    p = Path(os.path.abspath(p))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path, flag: str) -> None:
    """Create and remove a temporary file in the nearest existing folder of ``folder``."""
    base = _first_existing(folder)
    if not base.is_dir():
        raise ForceplanError(f"{flag} {folder}: {base} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=base, prefix=".forceplan-probe.")
    except OSError as e:
        raise ForceplanError(f"{flag} {folder}: cannot write in {base} ({e.strerror})") from None
    os.close(fd)
    os.unlink(tmp)


def check_output_file(
    path: str | Path, inputs: Iterable[str | Path | None] = (), flag: str = "--out"
) -> Path:
    """Refuse, before any work, an output file that cannot be written or is one of the inputs.

    Args:
        path: The file the command will write (atomically).
        inputs: The files the command reads; ``path`` must be none of them (compared as
            resolved paths, through links, and by inode).
        flag: The option's name, for the message.

    Returns:
        ``path`` as a Path.

    Raises:
        ForceplanError: naming the option and why.
    """
    p = Path(path)
    if p.is_dir():
        raise ForceplanError(f"{flag} {p}: is a folder, expected a file name")
    for i in inputs:
        if i is not None and _same_file(p, Path(i)):
            raise ForceplanError(f"{flag} {p}: is the input file {i}; refusing to overwrite it")
    _probe_writable(p.parent, flag)
    return p


def check_output_dir(path: str | Path, flag: str = "--out") -> Path:
    """Refuse, before any work, an output folder that is a file or cannot be created/written.

    Raises:
        ForceplanError: naming the option and why.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ForceplanError(f"{flag} {p}: exists and is not a folder")
    _probe_writable(p, flag)
    return p


def picture_path(plan_path: str | Path) -> Path:
    """Where ``forceplan plan`` draws a plan's picture: beside it as ``.png``, never on it
    (``P.png`` gets ``P.plan.png``)."""
    p = Path(plan_path)
    if p.suffix.lower() == ".png":
        return p.with_name(p.stem + ".plan.png")
    return p.with_suffix(".png")


__all__ = [
    "SEED_MAX",
    "check_output_dir",
    "check_output_file",
    "float_range",
    "int_range",
    "picture_path",
    "positive_float",
    "positive_int",
    "seed",
]
