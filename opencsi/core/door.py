"""The door: what an input must be before it is read.

Every file a command reads from a user (a config, a room, a localizer table, a ``ce.txt``, an HDF5 map) is
first looked at without being opened: it must be a regular file (a FIFO would block the read for ever, a
device such as ``/dev/zero`` never ends), and of a size the reader can hold (:func:`check_input`). A
text file is read as UTF-8 with a byte-order mark named as such (:func:`read_text`), a TOML file parsed
with its nesting bounded (:func:`loads_toml`). Every refusal is one :class:`InputError` line naming the
path and what is wrong.
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from opencsi.errors import ConfigError

__all__ = [
    "MAX_TEXT_BYTES",
    "MAX_TOML_DEPTH",
    "InputError",
    "check_input",
    "loads_toml",
    "memory_bytes",
    "read_text",
]

#: the largest text input (a config, a room, a table, a locations.json): 64 MiB, far above any real one
#: (the largest file under assets/ is a few kB)
MAX_TEXT_BYTES = 64 << 20
#: the deepest nesting of arrays and inline tables a TOML input may have (a config nests two levels)
MAX_TOML_DEPTH = 32

_BOM = b"\xef\xbb\xbf"
_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a folder"),
)


class InputError(ConfigError):
    """An input that is not a regular file of a sane size, or whose text is not what it must be."""


def memory_bytes() -> int:
    """This machine's physical memory in bytes (0 when the platform does not say)."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 0


def _size(n: int) -> str:
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift:
            return f"{n / (1 << shift):.1f} {unit}"
    return f"{n} B"


def check_input(path: str | os.PathLike, what: str = "file", max_bytes: int | None = None) -> os.stat_result:
    """Raise :class:`InputError` unless ``path`` is a regular file (links followed) of at most
    ``max_bytes``; returns its ``stat``. ``what`` names it in the message (``"config"``, ``"ce.txt"``)."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InputError(f"{p}: no such {what}") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read the {what}: {exc.strerror}") from None
    for test, kind in _KINDS:
        if test(st.st_mode):
            raise InputError(f"{p}: is {kind}, not a regular file; give the {what} as a file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise InputError(
            f"{p}: {_size(st.st_size)}, more than the {_size(max_bytes)} a {what} can be here; is it the "
            "right file?"
        )
    return st


def read_text(path: str | os.PathLike, what: str = "file", max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of a checked input (:func:`check_input`); a byte-order mark or bytes that are not
    UTF-8 are one :class:`InputError` naming the offset."""
    p = Path(path)
    check_input(p, what, max_bytes)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p}: cannot read the {what}: {exc.strerror}") from None
    if data.startswith(_BOM):
        raise InputError(
            f"{p}: starts with a UTF-8 byte-order mark (bytes EF BB BF at offset 0); save the {what} as "
            "UTF-8 without BOM"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{p}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); a {what} is UTF-8"
        ) from None


def _depth(text: str) -> int:
    """The deepest nesting of ``[``/``{`` in TOML text outside strings and comments (a bound, not a
    parse: table headers count one or two)."""
    depth = deepest = 0
    quote = ""
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return deepest


def loads_toml(text: str, source: str | os.PathLike) -> dict[str, Any]:
    """``tomllib.loads`` with the nesting bounded by :data:`MAX_TOML_DEPTH` (a deeper document would
    exhaust the parser's recursion) and every error one :class:`InputError` line naming ``source``."""
    deep = _depth(text) if text.count("[") + text.count("{") > MAX_TOML_DEPTH else 0
    if deep > MAX_TOML_DEPTH:
        raise InputError(
            f"{source}: arrays or inline tables nested {deep} deep, more than the {MAX_TOML_DEPTH} a TOML "
            "input may nest"
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{source}: nested too deeply to parse") from None
