"""Small file helpers shared by the formats: atomic JSON writes, fsync, JSON of numpy values, hashes."""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.errors import FormatError
from opencsi.formats.h5chunks import append_rows

log = logging.getLogger(__name__)


def json_default(o: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays and paths."""
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps(obj: Any, **kw: Any) -> str:
    """``json.dumps`` that accepts numpy values."""
    return json.dumps(obj, default=json_default, **kw)


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file's data to disk."""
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


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` so that a reader sees the old or the new file, never a torn one.

    Temp file in the same directory, fsync, ``os.replace``, fsync of the directory. The file gets the
    mode any file the process creates gets (``0666`` less the umask), not ``mkstemp``'s private ``0600``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def _umask() -> int:
    """The process's umask: from ``/proc/self/status`` where Linux gives it (no side effect), else by
    setting and restoring it (a file another thread creates in between would get mode 0666)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """:func:`atomic_write_text` of ``obj`` as indented JSON."""
    atomic_write_text(path, dumps(obj, indent=1, sort_keys=False) + "\n")


def sha256_file(path: str | os.PathLike, block_bytes: int = 1 << 22) -> str:
    """Hex SHA-256 of a file, read in 4 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while True:
            b = fh.read(block_bytes)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


def first_nonfinite_row(a: np.ndarray) -> int | None:
    """The first row of ``a`` holding a NaN or an infinity, or None (a float array of any shape; rows
    along axis 0). One pass over the data: a sum, which is NaN or infinite whenever an element is (or
    when finite values overflow, then the exact per-row check decides); the rows are searched only
    then."""
    if a.size == 0 or a.dtype.kind != "f":
        return None
    if np.isfinite(np.add.reduce(a, axis=None, dtype=np.float64)):
        return None
    bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    return int(np.argmax(bad)) if bad.any() else None


def check_finite(
    path: str | os.PathLike, dataset: str, a: np.ndarray, first_row: int = 0, *, exact: bool = True
) -> None:
    """Raise :class:`~opencsi.errors.FormatError` naming the file, the dataset and the first row when
    ``a`` (rows ``first_row...`` of ``dataset``) holds NaN or infinity. ``exact=False``: the reader has
    already found every row finite (:func:`opencsi.formats.h5chunks.read_rows_checked`), nothing to do."""
    if not exact:
        return
    r = first_nonfinite_row(a)
    if r is not None:
        flat = a.reshape(a.shape[0], -1)
        n_bad = int((~np.isfinite(flat).all(axis=1)).sum())
        raise FormatError(
            f"{path}: /{dataset} holds NaN or inf at row {first_row + r} ({n_bad} of {a.shape[0]} rows "
            f"read from row {first_row}; first values {flat[r][~np.isfinite(flat[r])][:3].tolist()}): the "
            "file is damaged or was written by a broken step; write it again"
        )


def partial_path(path: Path) -> Path:
    """The hidden name a crash-safe writer builds ``path`` under (``.<name>.partial`` beside it)."""
    return path.with_name(f".{path.name}.partial")


class PartialH5Writer:
    """Lifecycle shared by the crash-safe HDF5 writers: build under :func:`partial_path`, mark
    ``complete=1``, flush, fsync and rename onto the target on :meth:`_commit`; :meth:`abort` (and an
    exception inside a ``with`` block) deletes the partial file, so nothing that looks complete is left.
    Subclasses call :meth:`_open_partial` first and end their ``close()`` with :meth:`_commit`.
    """

    path: Path
    _tmp: Path
    _f: Any = None
    #: rows queued by :meth:`_append` are written once this many bytes are pending (few, large writes:
    #: a write that covers part of a compressed chunk makes HDF5 read, inflate and deflate it again)
    _buffer_bytes: int = 64 << 20
    _pending: dict[str, tuple[Any, list[np.ndarray]]] | None = None
    _pending_bytes: int = 0

    def _append(self, ds, a: np.ndarray) -> None:
        """Queue rows for dataset ``ds``; they are written in large slabs by :meth:`_flush`."""
        if self._pending is None:
            self._pending = {}
        self._pending.setdefault(ds.name, (ds, []))[1].append(a)
        self._pending_bytes += a.nbytes
        if self._pending_bytes >= self._buffer_bytes:
            self._flush(final=False)

    def _flush(self, final: bool = True) -> None:
        """Write the queued rows: all of them when ``final`` (subclasses call it before writing their
        tables and committing), else the whole chunks only, the rest staying queued, so that every write
        starts on a chunk boundary and its chunks are compressed in parallel
        (:func:`opencsi.formats.h5chunks.append_rows`)."""
        self._pending_bytes = 0
        for ds, q in (self._pending or {}).values():
            if not q:
                continue
            a = np.concatenate(q) if len(q) > 1 else q[0]
            q.clear()
            n = a.shape[0]
            if not final and ds.chunks is not None:
                ch = int(ds.chunks[0])
                n = max(0, (ds.shape[0] + n) // ch * ch - ds.shape[0])
                if n < a.shape[0]:
                    q.append(a[n:])
                    self._pending_bytes += a[n:].nbytes
            if n:
                append_rows(ds, a[:n])

    def _open_partial(self, path: str | os.PathLike):
        """Open a new HDF5 file at ``path``'s partial name (the ``.partial`` beside it) for writing."""
        import h5py  # heavy: loaded when a file is opened, not when the package is

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = partial_path(self.path)
        self._f = h5py.File(self._tmp, "w")
        self._f.attrs["complete"] = 0
        return self._f

    def _commit(self) -> Path:
        f, self._f = self._f, None
        f.attrs["complete"] = 1
        f.flush()
        f.close()
        fsync_path(self._tmp)
        os.replace(self._tmp, self.path)
        return self.path

    def close(self) -> Path:  # pragma: no cover - subclasses write their tables, then _commit()
        return self._commit() if self._f is not None else self.path

    def abort(self) -> None:
        """Close and delete the partial file; nothing appears at ``path``. A close that fails (the disk
        is full: HDF5 cannot flush its metadata) is ignored, since the file is deleted anyway; the
        file's objects are closed at the library level so that none is left for the interpreter to
        flush again at exit."""
        f, self._f = self._f, None
        if f is not None:
            _close_h5_hard(f)
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            tmp.unlink(missing_ok=True)

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """A subclass's ``close()`` aborts when it fails (a full disk while the last rows, the tables or
        the metadata are written): the partial file is deleted and the error goes on."""
        super().__init_subclass__(**kwargs)
        if "close" in vars(cls):
            cls.close = _aborting(vars(cls)["close"])

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _aborting(close):
    @functools.wraps(close)
    def wrapper(self, *args, **kwargs):
        try:
            return close(self, *args, **kwargs)
        except BaseException:
            self.abort()
            raise

    return wrapper


def _close_h5_hard(f: Any) -> None:
    """Close an h5py file, ignoring errors (the file is being deleted).

    The segmentation fault of a conversion on a full disk came from a file left open: ``close()`` failed
    with ``ENOSPC`` outside the writer's ``try``, nothing aborted, and h5py closed the file again while the
    interpreter tore down, after parts of the HDF5 library were gone (``rc 139``). Closing it here, once,
    leaves nothing for that teardown even when the close itself fails."""
    try:
        f.close()
    except Exception:
        log.debug("closing a partial file that is deleted anyway failed", exc_info=True)
