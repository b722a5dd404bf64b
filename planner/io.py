"""Atomic file writing (nothing partial is ever left behind) and the disk cache's files."""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and ``os.replace``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: str | Path, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON."""
    write_atomic(path, json.dumps(obj, indent=2) + "\n")


def cache_root() -> Path:
    """The forceplan cache folder: ``$FORCEPLAN_CACHE``, default ``~/.cache/forceplan``."""
    root = os.environ.get("FORCEPLAN_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "forceplan"


def disk_cache_path(kind: str, key: bytes) -> Path | None:
    """Where a disk-cached table of ``kind`` with content key ``key`` lives:
    ``cache_root()/kind/<sha256(key)[:24]>.npz``; None when ``FORCEPLAN_NO_DISK_CACHE`` is set."""
    if os.environ.get("FORCEPLAN_NO_DISK_CACHE"):
        return None
    return cache_root() / kind / f"{hashlib.sha256(key).hexdigest()[:24]}.npz"


def save_npz(path: Path, arrays: dict[str, np.ndarray]) -> bool:
    """Write ``arrays`` to ``path`` atomically; False (and nothing written) when it cannot be
    written (a read-only home is not an error)."""
    try:
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        write_atomic(path, buf.getvalue())
    except OSError:
        return False
    return True


def load_npz(path: Path | None) -> dict[str, np.ndarray] | None:
    """The arrays of ``path``, or None when it is missing or unreadable."""
    if path is None or not path.exists():
        return None
    try:
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    except (OSError, KeyError, ValueError, EOFError):
        return None
