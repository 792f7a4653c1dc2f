"""Small file helpers shared by the formats: JSON of numpy values, hashes, finite checks, and the
crash-safe HDF5 writer's lifecycle (the commit itself is :mod:`opencsi.core.atomic`'s, the one
mechanism every result, store and export file is written with)."""

from __future__ import annotations

import functools
import hashlib
import json
import logging
import os
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core.atomic import atomic_write_json as _atomic_json
from opencsi.core.atomic import (
    atomic_write_text,
    commit,
    fsync_dir,
    fsync_path,
    json_default,
    partial_path,
)
from opencsi.errors import FormatError
from opencsi.formats.h5chunks import append_rows

log = logging.getLogger(__name__)

__all__ = [
    "PartialH5Writer",
    "atomic_write_json",
    "atomic_write_text",
    "check_finite",
    "check_h5_complete",
    "commit",
    "dumps",
    "first_nonfinite_row",
    "fsync_dir",
    "fsync_path",
    "json_default",
    "partial_path",
    "sha256_file",
]


def dumps(obj: Any, **kw: Any) -> str:
    """``json.dumps`` that accepts numpy values."""
    return json.dumps(obj, default=json_default, **kw)


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """:func:`opencsi.core.atomic.atomic_write_json`, indented by one (the radio map's manifests)."""
    _atomic_json(path, obj, indent=1)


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


def check_h5_complete(path: Path) -> None:
    """Raise unless ``path`` opens as HDF5 and says ``complete=1`` (a commit's read-back check)."""
    import h5py

    with h5py.File(path, "r") as f:
        if int(f.attrs.get("complete", 0)) != 1:
            raise ValueError("not marked complete")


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
        return commit(self._tmp, self.path, check_h5_complete)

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
