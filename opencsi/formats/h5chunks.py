"""Fast row-range reads and appends of our gzip-compressed HDF5 datasets: chunks (de)compressed in parallel.

h5py compresses and decompresses chunk after chunk in the calling thread with zlib, and for the radio-map
stores that is the whole cost of reading and writing them (a paper-size map is 7.4 GB of gzip: h5py reads
about 21k snapshots/s, over a minute). The stores and features files we write are chunked along the row
axis only, with the shuffle and deflate filters (or deflate alone, or none), so a chunk can be moved raw
(``H5Dread_chunk`` / ``H5Dwrite_chunk``, which cost nothing) and its filters run here, with libdeflate
(about twice zlib's speed, GIL released) and numpy, in a thread pool. Reads give the same array byte for
byte; writes give a standard zlib stream that every HDF5 reader inflates (tests/unit/test_h5chunks.py).

Anything else (another filter, chunks that split the inner axes, a chunk stored with a filter skipped, a
chunk never written, a write that does not start on a chunk boundary) goes through h5py's own code, so
this is only ever a faster path, never another format. A chunk that will not inflate raises ``OSError``
naming its first row, as h5py's reader would.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import deflate
import numpy as np

#: HDF5 filter ids (H5Zpublic.h)
_DEFLATE, _SHUFFLE = 1, 2

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _executor() -> ThreadPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1), thread_name_prefix="h5chunks")
        return _pool


def _forget_pool_in_child() -> None:
    """A forked child has the pool object but none of its threads: it must make its own."""
    global _pool, _pool_lock
    _pool, _pool_lock = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_pool_in_child)


def _plan(ds) -> tuple[bool, bool, int] | None:
    """(deflate, shuffle, deflate level) when the fast path can move ``ds``'s chunks, else None."""
    chunks = ds.chunks
    if chunks is None or tuple(chunks[1:]) != tuple(ds.shape[1:]) or ds.dtype.hasobject:
        return None
    plist = ds.id.get_create_plist()
    filters = [plist.get_filter(i) for i in range(plist.get_nfilters())]
    ids = [f[0] for f in filters]
    if ids == [_SHUFFLE, _DEFLATE]:
        return True, True, int(filters[1][2][0]) if filters[1][2] else 6
    if ids == [_DEFLATE]:
        return True, False, int(filters[0][2][0]) if filters[0][2] else 6
    if ids == []:
        return False, False, 0
    return None


def _row_layout(ds) -> tuple[int, int, tuple[int, ...]]:
    """(rows per chunk, bytes per chunk, zero offsets of the inner axes)."""
    ch = int(ds.chunks[0])
    row_bytes = int(np.prod(ds.shape[1:], dtype=np.int64)) * ds.dtype.itemsize
    return ch, ch * row_bytes, (0,) * (len(ds.shape) - 1)


# ---------------------------------------------------------------------------------------------- read
def _decode(
    raw: bytes,
    deflate_on: bool,
    shuffle_on: bool,
    nbytes: int,
    itemsize: int,
    out: np.ndarray,
    first_row: int,
    finite: bool = False,
) -> bool:
    """Inflate and unshuffle one chunk into ``out`` (a C-contiguous view of the chunk's first rows).

    With ``finite`` (a float dataset), returns whether every value is surely finite, else True. With the
    shuffle filter the test reads only the plane of the elements' most significant bytes (sign and the
    top 7 exponent bits of an IEEE float32 or float64, little-endian): a value is NaN or inf only when
    those 7 bits are all ones, so a plane without ``0x7f`` or ``0xff`` proves the chunk finite in a
    quarter (an eighth) of a pass; otherwise, and without the shuffle, a sum decides (NaN or inf when an
    element is; finite values that overflow it send the caller to the exact check too)."""
    plane = _decode_into(raw, deflate_on, shuffle_on, nbytes, itemsize, out, first_row)
    if not finite:
        return True
    if plane is not None and out.dtype.byteorder in "<=" and np.little_endian:
        return not bool(np.count_nonzero((plane | 0x80) == 0xFF))
    return bool(np.isfinite(np.add.reduce(out, axis=None)))


def _decode_into(
    raw: bytes,
    deflate_on: bool,
    shuffle_on: bool,
    nbytes: int,
    itemsize: int,
    out: np.ndarray,
    first_row: int,
) -> np.ndarray | None:
    """The filters of one chunk into ``out``; returns the most significant bytes' plane of the elements
    in ``out`` where the shuffle filter gave it, else None."""
    if deflate_on:
        try:
            raw = deflate.zlib_decompress(raw, nbytes)
        except deflate.DeflateError as exc:
            raise OSError(f"chunk at row {first_row}: cannot inflate ({exc})") from exc
    src = np.frombuffer(raw, np.uint8)
    if src.shape[0] != nbytes:
        raise OSError(f"chunk at row {first_row}: {src.shape[0]} bytes after the filters, expected {nbytes}")
    dst = out.view(np.uint8).reshape(-1)
    if shuffle_on and itemsize > 1:
        # the shuffle filter stores byte j of every element together: plane j; the output's elements are
        # the chunk's first ones, so each plane's head goes to byte column j
        elements = dst.shape[0] // itemsize
        planes = src.reshape(itemsize, nbytes // itemsize)
        cols = dst.reshape(elements, itemsize)
        for j in range(itemsize):
            cols[:, j] = planes[j, :elements]
        return planes[itemsize - 1, :elements]
    dst[:] = src[: dst.shape[0]]
    return None


def read_rows(ds, start: int, stop: int) -> np.ndarray:
    """``ds[start:stop]`` of an h5py dataset, inflating its chunks in parallel where it can."""
    return read_rows_checked(ds, start, stop, finite=False)[0]


def read_rows_checked(ds, start: int, stop: int, *, finite: bool = True) -> tuple[np.ndarray, bool]:
    """``(ds[start:stop], maybe_nonfinite)``: with ``finite`` (a float dataset), ``maybe_nonfinite`` is
    False when every row is surely finite, from a sum of each chunk taken in the decoding threads
    while the chunk is in cache (a few per cent of a read cheaper than a pass afterwards); True asks the
    caller for the exact check (:func:`opencsi.formats._io.first_nonfinite_row`)."""
    finite = finite and ds.dtype.kind == "f"
    n = ds.shape[0]
    start, stop = max(0, int(start)), min(n, int(stop))
    plan = _plan(ds) if stop > start else None
    if plan is None:
        a = ds[start:stop]
        return a, finite and a.size > 0 and not np.isfinite(np.add.reduce(a, axis=None))
    deflate_on, shuffle_on, _ = plan
    ch, chunk_bytes, zeros = _row_layout(ds)
    out = np.empty((stop - start, *ds.shape[1:]), dtype=ds.dtype)
    jobs, partial = [], []
    for c0 in range((start // ch) * ch, stop, ch):
        try:
            mask, raw = ds.id.read_direct_chunk((c0, *zeros))
        except (KeyError, RuntimeError, ValueError):  # a chunk never written: the fill value, from h5py
            return ds[start:stop], finite
        if mask != 0:  # a filter was skipped for this chunk: let HDF5 sort it out
            return ds[start:stop], finite
        lo, hi = max(c0, start), min(c0 + ch, stop)
        if lo == c0:  # the chunk's head lies in the output: decode straight into it (its tail may not)
            jobs.append((raw, out[lo - start : hi - start], c0))
        else:  # the first chunk starts before ``start``: decode it whole, then copy the rows wanted
            tmp = np.empty((ch, *ds.shape[1:]), dtype=ds.dtype)
            jobs.append((raw, tmp, c0))
            partial.append((tmp, lo - c0, hi - c0, lo - start))
    pool = _executor()
    futures = [
        pool.submit(_decode, raw, deflate_on, shuffle_on, chunk_bytes, ds.dtype.itemsize, target, c0, finite)
        for raw, target, c0 in jobs
    ]
    ok = all([f.result() for f in futures])
    for tmp, a, b, o in partial:
        out[o : o + (b - a)] = tmp[a:b]
    return out, not ok


# --------------------------------------------------------------------------------------------- write
def _encode(rows: np.ndarray, ch: int, deflate_on: bool, shuffle_on: bool, level: int) -> bytes | bytearray:
    """One chunk's stored bytes from up to ``ch`` rows (a short last chunk is padded with zeros, as HDF5
    stores every chunk whole)."""
    if rows.shape[0] < ch:
        full = np.zeros((ch, *rows.shape[1:]), dtype=rows.dtype)
        full[: rows.shape[0]] = rows
        rows = full
    b = np.ascontiguousarray(rows).view(np.uint8).reshape(-1)
    itemsize = rows.dtype.itemsize
    if shuffle_on and itemsize > 1:
        b = np.ascontiguousarray(b.reshape(-1, itemsize).T).reshape(-1)
    return deflate.zlib_compress(b, max(1, level)) if deflate_on else b.tobytes()


def append_rows(ds, a: np.ndarray) -> None:
    """``ds`` grown by the rows ``a`` (``ds.resize`` then ``ds[n0:] = a``), compressing whole chunks in
    parallel when the dataset's current end lies on a chunk boundary; otherwise h5py writes them."""
    n0 = ds.shape[0]
    a = np.asarray(a, dtype=ds.dtype)
    ds.resize(n0 + a.shape[0], axis=0)
    plan = _plan(ds)
    ch = int(ds.chunks[0]) if ds.chunks is not None else 0
    if plan is None or n0 % ch != 0 or a.shape[0] == 0:
        ds[n0:] = a
        return
    deflate_on, shuffle_on, level = plan
    _, _, zeros = _row_layout(ds)
    pool = _executor()
    starts = range(0, a.shape[0], ch)
    futures = [pool.submit(_encode, a[i : i + ch], ch, deflate_on, shuffle_on, level) for i in starts]
    for i, f in zip(starts, futures, strict=True):
        ds.id.write_direct_chunk((n0 + i, *zeros), f.result(), 0)
