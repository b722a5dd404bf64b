"""Reading untrusted task and plan files without surprises.

Every check runs before the content can cost much: the file must be a regular
file (a FIFO or a device is refused without opening it for a blocking read)
no larger than a byte limit, UTF-8 text without NUL bytes, and nested no
deeper than a depth limit (measured by a scan before JSON is parsed, and while
YAML is composed, so that neither parser recurses deeply). YAML anchors and
aliases (the "billion laughs" expansion), tags outside YAML's standard ones
and duplicate mapping keys are refused; so are duplicate JSON object keys and
JSON's non-standard ``NaN`` / ``Infinity`` constants. Every refusal is a
:class:`forceplan.planner.errors.TaskFileError` naming the file and, where there is one,
the field as a dotted path (``forces[3].point``); no message echoes more than
about 100 characters of the file.
"""

from __future__ import annotations

import json
import os
import re
import reprlib
import stat
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.events import AliasEvent, MappingEndEvent
from yaml.nodes import MappingNode, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import Resolver
from yaml.scanner import Scanner

try:
    from yaml._yaml import CParser
except ImportError:  # pragma: no cover - PyYAML without libyaml
    CParser = None

from forceplan.planner.errors import TaskFileError

#: Field name of errors about the file as a whole.
FILE_FIELD = "<file>"

_REPR = reprlib.Repr()
_REPR.maxlevel = 2
_REPR.maxstring = 60
_REPR.maxother = 60
_REPR.maxlong = 40
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 4


def short(value: Any, limit: int = 80) -> str:
    """A repr of ``value`` of at most about ``limit`` characters, cheap for huge values
    (``null``, ``true`` and ``false`` as the file wrote them)."""
    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    r = _REPR.repr(value)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _clip(e: BaseException | str, limit: int = 100) -> str:
    """The first clause of an exception's message, at most ``limit`` characters."""
    m = str(e).split(";")[0].strip() or type(e).__name__
    return m if len(m) <= limit else m[: limit - 3] + "..."


def join_field(base: str, key: Any) -> str:
    """The dotted path of ``key`` (a mapping key, or an int list index) under ``base``."""
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{base}[{key}]"
    k = key if isinstance(key, str) else short(key, 40)
    if len(k) > 40:
        k = k[:37] + "..."
    return f"{base}.{k}" if base else k


def cap_field(field: str, limit: int = 200) -> str:
    """A field path of at most ``limit`` characters (its end, where the problem is)."""
    return field if len(field) <= limit else "..." + field[-(limit - 3) :]


def _mib(n: int) -> str:
    return f"{n / 2**20:.3g} MiB" if n >= 2**20 else f"{n} bytes"


def read_bytes(path: str | Path, max_bytes: int) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``.

    Raises:
        TaskFileError: missing, a directory, not a regular file, unreadable or too large.
    """
    p = str(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise TaskFileError(p, FILE_FIELD, "cannot read: no such file") from None
    except OSError as e:
        raise TaskFileError(p, FILE_FIELD, f"cannot read: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise TaskFileError(p, FILE_FIELD, "cannot read: is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise TaskFileError(
            p, FILE_FIELD, "cannot read: not a regular file (a FIFO, socket or device)"
        )
    if st.st_size > max_bytes:
        raise TaskFileError(
            p, FILE_FIELD, f"file is {_mib(st.st_size)}, over the limit of {_mib(max_bytes)}"
        )
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(p, flags)
    except OSError as e:
        raise TaskFileError(p, FILE_FIELD, f"cannot read: {e.strerror or e}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):  # replaced since the stat above
            raise TaskFileError(p, FILE_FIELD, "cannot read: not a regular file")
        chunks: list[bytes] = []
        total = 0
        while total <= max_bytes:
            b = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not b:
                break
            chunks.append(b)
            total += len(b)
    except OSError as e:
        raise TaskFileError(p, FILE_FIELD, f"cannot read: {e.strerror or e}") from None
    finally:
        os.close(fd)
    if total > max_bytes:
        raise TaskFileError(p, FILE_FIELD, f"file is over the limit of {_mib(max_bytes)}")
    return b"".join(chunks)


def decode_text(data: bytes, path: str) -> str:
    """``data`` as UTF-8 text (a leading byte-order mark is dropped).

    Raises:
        TaskFileError: a NUL byte or bytes that are not UTF-8.
    """
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    nul = data.find(b"\0")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise TaskFileError(path, FILE_FIELD, f"not a text file: NUL byte on line {line}")
    try:
        return data.decode("utf-8", errors="strict")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise TaskFileError(
            path,
            FILE_FIELD,
            f"not UTF-8 text: byte 0x{data[e.start]:02x} on line {line} (offset {e.start})",
        ) from None


def read_text(path: str | Path, max_bytes: int) -> str:
    """:func:`read_bytes` then :func:`decode_text`."""
    return decode_text(read_bytes(path, max_bytes), str(path))


def _default_depth() -> int:
    from forceplan.planner.config import load_defaults

    return load_defaults().limits.nesting_depth


def _too_deep(path: str, max_depth: int) -> TaskFileError:
    return TaskFileError(
        path, FILE_FIELD, f"nested deeper than {max_depth} levels; not a plausible file"
    )


# --------------------------------------------------------------------------- JSON

# a string, or an unterminated one running to the end: every match attempt succeeds, so the
# scan stays linear even for text made of escaped quotes
_JSON_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*(?:"|\\?\Z)', re.DOTALL)


def json_depth(text: str) -> int:
    """Largest bracket nesting depth of JSON text, not counting brackets inside strings.

    Linear time and no recursion; exact for valid JSON (an unterminated string can only
    make it larger).
    """
    bare = _JSON_STRING.sub("", text).encode("utf-8", errors="replace")
    b = np.frombuffer(bare, dtype=np.uint8)
    idx = np.flatnonzero((b == 91) | (b == 123) | (b == 93) | (b == 125))
    if idx.size == 0:
        return 0
    sel = b[idx]
    step = np.where((sel == 91) | (sel == 123), 1, -1).astype(np.int32)
    return int(np.cumsum(step).max(initial=0))


class _DupDict(dict):
    """A JSON object that had a duplicate key (found again after parsing, for its path)."""

    dup_key: str = ""


class _Constant(float):
    """A ``NaN`` / ``Infinity`` / ``-Infinity`` literal (found again after parsing)."""

    literal: str = ""


def _find(obj: Any, want: type) -> tuple[str, Any] | None:
    """Field path and the first instance of ``want`` in ``obj``, in document order."""
    stack: list[tuple[str, Any]] = [("", obj)]
    while stack:
        f, o = stack.pop()
        if isinstance(o, want):
            return f, o
        if isinstance(o, dict):
            stack.extend((join_field(f, k), v) for k, v in reversed(list(o.items())))
        elif isinstance(o, list):
            stack.extend((join_field(f, i), v) for i, v in reversed(list(enumerate(o))))
    return None


def loads_json(text: str, path: str = "<json>", max_depth: int | None = None) -> Any:
    """Parse JSON text with the checks of this module.

    Raises:
        TaskFileError: too deep, invalid JSON, a duplicate key, NaN/Infinity.
    """
    depth = _default_depth() if max_depth is None else max_depth
    if text.count("[") + text.count("{") > depth and json_depth(text) > depth:
        raise _too_deep(path, depth)
    flags = {"dup": False, "const": False}

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        d: dict[str, Any] = {}
        for k, v in items:
            if k in d:
                flags["dup"] = True
                dd = _DupDict(items)
                dd.dup_key = k
                return dd
            d[k] = v
        return d

    def constant(name: str) -> float:
        flags["const"] = True
        c = _Constant(float(name))
        c.literal = name
        return c

    try:
        data = json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except json.JSONDecodeError as e:
        raise TaskFileError(
            path, FILE_FIELD, f"not valid JSON: {e.msg} (line {e.lineno}, column {e.colno})"
        ) from None
    except RecursionError:
        raise _too_deep(path, depth) from None
    except ValueError as e:  # an integer literal of thousands of digits
        raise TaskFileError(path, FILE_FIELD, f"not valid JSON: {_clip(e)}") from None
    if flags["dup"]:
        found = _find(data, _DupDict)
        if found is not None:
            f, dd = found
            raise TaskFileError(path, cap_field(join_field(f, dd.dup_key)), "duplicate key")
        raise TaskFileError(path, FILE_FIELD, "duplicate key")
    if flags["const"]:
        found = _find(data, _Constant)
        if found is not None:
            f, c = found
            raise TaskFileError(
                path, cap_field(f) or "<root>", f"not a number: {c.literal} (not allowed in JSON)"
            )
        raise TaskFileError(path, FILE_FIELD, "NaN and Infinity are not allowed in JSON")
    return data


def load_json(path: str | Path, max_bytes: int, max_depth: int | None = None) -> Any:
    """Read and parse a JSON file with every check of this module."""
    p = str(path)
    return loads_json(read_text(p, max_bytes), p, max_depth)


# --------------------------------------------------------------------------- YAML


class _Refused(Exception):
    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason


class _Resolver(Resolver):
    """YAML 1.1's resolver, plus floats written without a dot or exponent sign (``1e9``,
    ``-1.5e3``), which YAML 1.1 reads as strings and YAML 1.2 as numbers."""


_Resolver.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


class _StrictComposer(Composer):
    """A composer that refuses anchors, aliases, non-standard tags and duplicate keys, and
    stops at ``max_depth`` levels of nesting (no deep recursion); errors name the field."""

    max_depth: int
    _path: list[str]

    def _field(self) -> str:
        out = ""
        for seg in self._path:
            out = out + seg if seg.startswith("[") else (f"{out}.{seg}" if out else seg)
        return cap_field(out) or "<root>"

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: D102
        seg: str | None = None
        if isinstance(parent, SequenceNode):
            seg = f"[{index}]"
        elif isinstance(parent, MappingNode) and index is not None:
            seg = join_field("", index.value if isinstance(index, ScalarNode) else "?")
        if seg is not None:
            self._path.append(seg)
        try:
            if len(self._path) > self.max_depth:
                raise _Refused(
                    FILE_FIELD, f"nested deeper than {self.max_depth} levels; not a plausible file"
                )
            event = self.peek_event()
            line = event.start_mark.line + 1 if event.start_mark else 0
            if isinstance(event, AliasEvent):
                raise _Refused(self._field(), f"YAML alias on line {line}: aliases are not allowed")
            if getattr(event, "anchor", None) is not None:
                raise _Refused(
                    self._field(), f"YAML anchor on line {line}: anchors are not allowed"
                )
            tag = getattr(event, "tag", None)
            if tag is not None and tag != "!" and tag not in SafeConstructor.yaml_constructors:
                raise _Refused(
                    self._field(), f"YAML tag {short(tag, 60)} on line {line} is not allowed"
                )
            return Composer.compose_node(self, parent, index)
        finally:
            if seg is not None:
                self._path.pop()

    def compose_mapping_node(self, anchor: Any) -> MappingNode:  # noqa: D102
        start = self.get_event()
        tag = start.tag
        if tag is None or tag == "!":
            tag = self.resolve(MappingNode, None, start.implicit)
        node = MappingNode(tag, [], start.start_mark, None, flow_style=start.flow_style)
        seen: set[str] = set()
        while not self.check_event(MappingEndEvent):
            key = self.compose_node(node, None)
            if isinstance(key, ScalarNode):
                if key.value in seen:
                    line = key.start_mark.line + 1 if key.start_mark else 0
                    here = self._field()
                    raise _Refused(
                        cap_field(join_field("" if here == "<root>" else here, key.value)),
                        f"duplicate key (line {line})",
                    )
                seen.add(key.value)
            value = self.compose_node(node, key)
            node.value.append((key, value))
        node.end_mark = self.get_event().end_mark
        return node


class StrictLoader(Reader, Scanner, Parser, _StrictComposer, SafeConstructor, _Resolver):
    """:class:`yaml.SafeLoader` with the checks of :class:`_StrictComposer` (pure Python)."""

    def __init__(self, stream: str) -> None:
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        Composer.__init__(self)
        SafeConstructor.__init__(self)
        _Resolver.__init__(self)
        self._path = []
        self.max_depth = _default_depth()


if CParser is not None:

    class FastStrictLoader(_StrictComposer, CParser, SafeConstructor, _Resolver):  # type: ignore[misc,valid-type]
        """:class:`StrictLoader` on libyaml's event parser (about 4x faster); the
        composer, and so every check, is the same Python code."""

        def __init__(self, stream: str) -> None:
            CParser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            _Resolver.__init__(self)
            self._path = []
            self.max_depth = _default_depth()

    LOADERS: tuple[type, ...] = (FastStrictLoader, StrictLoader)
else:  # pragma: no cover
    LOADERS = (StrictLoader,)


def loads_yaml(
    text: str, path: str = "<yaml>", max_depth: int | None = None, loader: type | None = None
) -> Any:
    """Parse one YAML document with the strict loader (libyaml's parser where installed).

    Raises:
        TaskFileError: invalid YAML, too deep, an anchor, alias, unknown tag or duplicate key.
    """
    depth = _default_depth() if max_depth is None else max_depth
    ld: Any = None
    try:
        ld = (loader or LOADERS[0])(text)
        ld.max_depth = depth
        return ld.get_single_data()
    except _Refused as e:
        raise TaskFileError(path, e.field, e.reason) from None
    except yaml.reader.ReaderError as e:
        line = text.count("\n", 0, max(0, e.position)) + 1
        raise TaskFileError(
            path, FILE_FIELD, f"not valid YAML: character #x{e.character:04x} on line {line}"
        ) from None
    except yaml.MarkedYAMLError as e:
        if "nesting depth" in str(e.problem):  # libyaml's own limit (1000 levels)
            raise _too_deep(path, depth) from None
        mark = e.problem_mark or e.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        what = _clip(e.problem or e.context or "malformed")
        raise TaskFileError(path, FILE_FIELD, f"not valid YAML: {what}{where}") from None
    except yaml.YAMLError as e:
        raise TaskFileError(path, FILE_FIELD, f"not valid YAML: {_clip(e)}") from None
    except RecursionError:
        raise _too_deep(path, depth) from None
    except (ValueError, TypeError, OverflowError) as e:  # e.g. a 10,000-digit integer
        raise TaskFileError(path, FILE_FIELD, f"not valid YAML: {_clip(e)}") from None
    finally:
        if ld is not None:
            ld.dispose()


def load_yaml(path: str | Path, max_bytes: int, max_depth: int | None = None) -> Any:
    """Read and parse a YAML file with every check of this module."""
    p = str(path)
    return loads_yaml(read_text(p, max_bytes), p, max_depth)


def load_data(path: str | Path, max_bytes: int, max_depth: int | None = None) -> Any:
    """A ``.json`` file as JSON, anything else as YAML (a superset of JSON)."""
    p = str(path)
    if p.endswith(".json"):
        return load_json(p, max_bytes, max_depth)
    return load_yaml(p, max_bytes, max_depth)
