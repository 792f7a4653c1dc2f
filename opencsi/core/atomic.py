"""Crash-safe files: the one way the project writes a result, board, store, export or metrics file.

A file is built under its partial name (``.<name>.partial`` beside the target, the name
:func:`partial_path` gives and the CLI's error messages translate back), flushed and fsynced, checked
readable (a ``check`` callable reads the finished temporary file back: JSON parses, an HDF5 file opens
and says it is complete, a text file has every byte), and only then renamed onto the target
(``os.replace``, atomic on POSIX) and the folder's entry fsynced. So a reader, a resume or a user sees the
old file or the new one, never a torn one: a SIGKILL at any point leaves at most a stray ``.partial``
(overwritten by the next write), and a full disk fails the write with the target untouched.

Three doors onto the same commit:

* :func:`atomic_write_text`, :func:`atomic_write_bytes`, :func:`atomic_write_json`: a whole file in memory;
* :func:`atomic_open`: a file object to stream into (CSV writers);
* :func:`atomic_path`: a temporary path for a library that opens the file itself (h5py, pandas,
  matplotlib's ``savefig``).

:func:`read_json` reads one back with every failure (missing, empty, torn, not an object) as one
:class:`UnreadableFile`, and :func:`set_aside` moves such a file out of the way under a name that says so.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

from opencsi.errors import OpenCSIError

log = logging.getLogger(__name__)

__all__ = [
    "UnreadableFile",
    "atomic_open",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "commit",
    "fsync_dir",
    "fsync_path",
    "json_default",
    "partial_path",
    "read_json",
    "set_aside",
]

#: a check of a finished temporary file: raises (any exception) when it is not complete and readable
Check = Callable[[Path], None]


class UnreadableFile(OpenCSIError, ValueError):
    """A file that is missing, empty, torn or not of its schema (the message names the path and why)."""


def partial_path(path: str | os.PathLike) -> Path:
    """The hidden name a crash-safe writer builds ``path`` under (``.<name>.partial`` beside it)."""
    path = Path(path)
    return path.with_name(f".{path.name}.partial")


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file's data to disk (an error of the disk, ``ENOSPC`` or ``EIO``, is raised here)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: str | os.PathLike) -> None:
    """Flush a directory entry (after a rename) where the platform allows it."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def commit(tmp: str | os.PathLike, path: str | os.PathLike, check: Check | None = None) -> Path:
    """Make the finished temporary file ``tmp`` the file ``path``: fsync it, run ``check`` on it, rename it
    onto ``path`` and fsync the folder. A failure deletes ``tmp`` and leaves ``path`` as it was.

    Raises:
        OSError: the disk refused (``ENOSPC``, ``EIO``); UnreadableFile: ``check`` found the file
        incomplete (a write the disk cut short without saying so).
    """
    tmp, path = Path(tmp), Path(path)
    try:
        fsync_path(tmp)
        if check is not None:
            try:
                check(tmp)
            except OSError:
                raise
            except Exception as exc:
                raise UnreadableFile(
                    f"{path}: the file just written does not read back ({type(exc).__name__}: "
                    f"{str(exc).splitlines()[0] if str(exc) else ''}; {_free(path.parent)}); the previous "
                    "file, if any, is kept"
                ) from None
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)
    return path


def _free(folder: Path) -> str:
    """How much room the folder's file system has left, in words (a check that fails on a full disk)."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return "free space unknown"
    free = st.f_bavail * st.f_frsize
    return f"{free // 1024} KiB free on its disk: full?" if free < (1 << 20) else f"{free >> 20} MiB free"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, check: Check | None = None) -> Iterator[Path]:
    """A temporary path to write ``path`` under; committed (:func:`commit`) when the block ends, deleted
    when it raises. For writers that open the file themselves::

        with atomic_path(out / "fig.png") as tmp:
            fig.savefig(tmp, format="png")
    """
    path = Path(path)
    tmp = partial_path(path)
    tmp.unlink(missing_ok=True)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    commit(tmp, path, check)


@contextlib.contextmanager
def atomic_open(
    path: str | os.PathLike, mode: str = "w", check: Check | None = None, **kw: Any
) -> Iterator[IO[Any]]:
    """``open(path, mode)`` onto the temporary name, committed when the block ends (text modes default
    to UTF-8)."""
    if "b" not in mode:
        kw.setdefault("encoding", "utf-8")
    with atomic_path(path, check) as tmp:
        with open(tmp, mode, **kw) as fh:
            yield fh
            fh.flush()


def _check_size(n_bytes: int) -> Check:
    def check(tmp: Path) -> None:
        size = tmp.stat().st_size
        if size != n_bytes:
            raise UnreadableFile(f"{size} of {n_bytes} bytes on disk")

    return check


def atomic_write_bytes(path: str | os.PathLike, data: bytes, check: Check | None = None) -> Path:
    """Write ``data`` to ``path`` crash-safely; the file on disk is checked to hold every byte, and
    ``check`` (when given) to read back. Returns ``path``."""
    size = _check_size(len(data))

    def both(tmp: Path) -> None:
        size(tmp)
        if check is not None:
            check(tmp)

    with atomic_open(path, "wb", both) as fh:
        fh.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, check: Check | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``path`` so that a reader sees the old or the new file, never a torn one.
    The file gets the mode any file the process creates gets (``0666`` less the umask)."""
    return atomic_write_bytes(path, text.encode("utf-8"), check)


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays and paths."""
    if isinstance(o, Path):
        return str(o)
    import numpy as np  # only when a value needs it: numpy is not imported by `import opencsi`

    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _check_json(tmp: Path) -> None:
    json.loads(tmp.read_text(encoding="utf-8"))


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> Path:
    """:func:`atomic_write_text` of ``obj`` as JSON (numpy values accepted), checked to parse back."""
    text = json.dumps(obj, default=json_default, indent=indent) + "\n"
    return atomic_write_text(path, text, check=_check_json)


def read_json(path: str | os.PathLike, what: str = "file") -> Any:
    """The JSON value in ``path``, or :class:`UnreadableFile` naming the path and why (missing, empty,
    not UTF-8, torn JSON, a value that is not an object)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UnreadableFile(f"{path}: no such {what}") from None
    except UnicodeDecodeError as exc:
        raise UnreadableFile(f"{path}: not UTF-8 text (byte {exc.start})") from None
    if not text.strip():
        raise UnreadableFile(f"{path}: empty")
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UnreadableFile(
            f"{path}: torn or not JSON (line {exc.lineno} column {exc.colno}: {exc.msg})"
        ) from None
    if not isinstance(value, dict):
        raise UnreadableFile(f"{path}: a JSON {type(value).__name__}, not an object")
    return value


def set_aside(path: str | os.PathLike, suffix: str = "unreadable") -> Path:
    """Rename a damaged file out of the way, to ``<name>.<suffix>`` (``.<suffix>-2`` ... when that is
    taken), and return the new path; the data stays for a person to look at."""
    path = Path(path)
    target = path.with_name(f"{path.name}.{suffix}")
    n = 2
    while target.exists():
        target = path.with_name(f"{path.name}.{suffix}-{n}")
        n += 1
    os.replace(path, target)
    fsync_dir(path.parent)
    return target
