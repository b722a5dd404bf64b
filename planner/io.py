"""Atomic file writing (nothing partial is ever left behind) and the disk cache's files.

Disk-cache entries are never trusted blindly. :func:`save_npz` writes a format version
into every entry; :func:`load_npz` reads an entry back only when it is a readable ``.npz``
of that version with the expected keys, dtypes and shapes and passes the caller's own
content check. Anything else (a truncated or garbled file, random bytes, pickled objects,
an entry of another version, values that fail the check) is deleted with one warning and
reported as missing, so the caller recomputes and rewrites it.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import tempfile
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

#: Key of the format version stored in every disk-cache entry (an int64 scalar).
VERSION_KEY = "__version__"

#: Expected arrays of a cache entry: key -> (accepted numpy dtype kinds, e.g. ``"b"`` bool,
#: ``"iu"`` integers, ``"f"`` floats; shape, each dimension an int or a name that must
#: have the same length in every array and in ``dims``).
Schema = Mapping[str, tuple[str, tuple[int | str, ...]]]

_UMASK_LOCK = threading.Lock()


class CacheEntryError(ValueError):
    """A disk-cache entry's content is not what its reader expects (the message says why)."""


def current_umask() -> int:
    """The process umask, read without changing it where the system allows (Linux
    ``/proc/self/status``); elsewhere set and restored under a lock, with the restrictive
    0o077 in between so that a file another thread creates meanwhile is private, never
    world-writable."""
    try:
        with open("/proc/self/status", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o077)
        os.umask(mask)
    return mask


def write_atomic(path: str | Path, data: bytes | str) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same folder and ``os.replace``.

    A reader sees the old file or the new one, never a part; two writers of one path both
    leave a whole file (the last one's). The file gets mode ``0o666 & ~umask`` like any
    file the user creates (the temporary file is created 0o600).
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            try:
                os.fchmod(f.fileno(), 0o666 & ~current_umask())
            except OSError:  # a file system without modes: keep mkstemp's
                pass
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


def save_npz(path: Path, arrays: dict[str, np.ndarray], version: int | None = None) -> bool:
    """Write ``arrays`` to ``path`` atomically, with format ``version`` under
    :data:`VERSION_KEY` when given; False (and nothing written) when it cannot be
    written (a read-only home is not an error)."""
    try:
        buf = io.BytesIO()
        if version is not None:
            arrays = {**arrays, VERSION_KEY: np.int64(version)}
        np.savez(buf, **arrays)
        write_atomic(path, buf.getvalue())
    except OSError:
        return False
    return True


def discard(path: Path, why: str, stat: os.stat_result | None = None) -> None:
    """Delete a damaged cache file and log one warning naming it and why.

    With ``stat`` (of the file as it was read) the file is deleted only while it is still
    that file, so that a whole entry another process has just written in its place stays.
    Errors deleting are ignored (the next writer replaces it).
    """
    try:
        if stat is None or _same_file(os.stat(path), stat):
            os.unlink(path)
    except OSError:
        pass
    log.warning("discarded cache file %s (%s); recomputing it", path, why)


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino, a.st_size, a.st_mtime_ns) == (
        b.st_dev,
        b.st_ino,
        b.st_size,
        b.st_mtime_ns,
    )


def check_schema(arrays: Mapping[str, np.ndarray], schema: Schema, dims: Mapping[str, int]) -> None:
    """Raise :class:`CacheEntryError` unless ``arrays`` has exactly the keys of ``schema``,
    each of an accepted dtype kind and of the expected shape (named dimensions equal to
    ``dims`` where given there, and to each other)."""
    missing = sorted(set(schema) - set(arrays))
    extra = sorted(set(arrays) - set(schema))
    if missing or extra:
        raise CacheEntryError(f"keys missing {missing}, unexpected {extra}")
    seen = dict(dims)
    for key, (kinds, shape) in schema.items():
        a = arrays[key]
        if a.dtype.kind not in kinds:
            raise CacheEntryError(f"{key}: dtype {a.dtype}, expected kind {kinds!r}")
        if a.ndim != len(shape):
            raise CacheEntryError(f"{key}: shape {a.shape}, expected {len(shape)} dimensions")
        for n, want in zip(a.shape, shape, strict=True):
            if isinstance(want, str):
                want = seen.setdefault(want, n)
            if n != want:
                raise CacheEntryError(f"{key}: shape {a.shape}, expected {shape} with {seen}")


def load_npz(
    path: Path | None,
    version: int | None = None,
    schema: Schema | None = None,
    dims: Mapping[str, int] | None = None,
    check: Callable[[dict[str, np.ndarray]], None] | None = None,
) -> dict[str, np.ndarray] | None:
    """The arrays of the cache entry ``path``, or None when it is missing or not usable.

    An entry is usable when it reads back whole (no pickled objects), carries format
    ``version`` (when given), matches ``schema`` (:func:`check_schema`, when given) and
    ``check`` (called with the arrays, the version key removed) raises nothing; any other
    entry is deleted with one warning (:func:`discard`) so that the caller recomputes it.

    Args:
        path: The entry; None (no disk cache) gives None.
        version: The format version the reader expects.
        schema: Expected keys, dtype kinds and shapes (without :data:`VERSION_KEY`).
        dims: Lengths of named dimensions of ``schema``.
        check: The reader's content check: raises (:class:`CacheEntryError` with the
            reason) when the values are wrong.
    """
    if path is None:
        return None
    try:
        with open(path, "rb") as f:
            st = os.fstat(f.fileno())
            data = f.read()
    except FileNotFoundError:
        return None
    except OSError as e:
        discard(path, f"unreadable: {e}")
        return None
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}  # reads and CRC-checks every member
        if version is not None:
            v = arrays.pop(VERSION_KEY, None)
            if v is None:
                raise CacheEntryError(f"no format version, expected {version}")
            if v.shape != () or v.dtype.kind not in "iu" or int(v) != version:
                raise CacheEntryError(f"format version {v!r}, expected {version}")
        if schema is not None:
            check_schema(arrays, schema, dims or {})
        if check is not None:
            check(arrays)
    except Exception as e:  # every way a damaged file fails: zip, zlib, header, pickle, values
        discard(path, f"{type(e).__name__}: {e}", st)
        return None
    return arrays
