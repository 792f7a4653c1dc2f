"""The published OpenCSI ``data.h5`` (figshare 10.6084/m9.figshare.19596379): read in chunks, and write.

Layout (docs/reference.md §1.2): a pandas HDFStore in table format (PyTables) with two keys.

``X``  one row per (snapshot, subcarrier point): 56,865,042 rows = 1,458,078 snapshots x 39. The table's
       fields: ``index`` (0..38 over the 39 axis), a float block of 8 (amplitude, phase per port, port by
       port: A0, P0, A1, P1, A2, P2, A3, P3) and an integer block of 2 (FINGERPRINT_ID, SNAPSHOT_ID).
``y``  one row per snapshot: (x, y) in cm. 3983 fingerprints of about 366 snapshots each, snapshot ids
       contiguous from 0 per fingerprint, the position constant per fingerprint.

Column names are not known, so the reader goes by position and dtype: the first scalar integer field is
the point index, the float columns (8) are the values, the remaining integer columns (2) are the ids. The
order of amplitude and phase within the 8 is checked on the data (amplitudes are never negative; the
sanitised phase is) and can be forced. The file is read ``chunk_snapshots`` snapshots at a time, so memory
is bounded by the chunk (the real file is 2.9 GB). Every promise of the layout is checked and each
difference is said plainly: rows not a multiple of 39, X and y counts that disagree, ids that change
within a snapshot, snapshot ids that are not 0.. per fingerprint, positions that move within a
fingerprint, and the published totals (reported, not enforced, since maps exported from the twin differ).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from opencsi._version import code_version
from opencsi.core.atomic import atomic_path
from opencsi.core.lifecycle import Closeable
from opencsi.errors import FormatError
from opencsi.formats._io import sha256_file

log = logging.getLogger(__name__)

N_POINTS = 39
N_PORTS = 4
#: published totals (docs/reference.md, "The published OpenCSI release")
PUBLISHED = {"X_rows": 56_865_042, "y_rows": 1_458_078, "fingerprints": 3983, "points": 39}
PUBLISHED_DATA_H5_BYTES = 2_933_519_753
DEFAULT_CHUNK_SNAPSHOTS = 20_000  # 20,000 x 39 rows x ~56 B = 44 MB per chunk


@dataclasses.dataclass
class ReleaseColumns:
    """Where the layout's parts sit in the X and y tables (found by position and dtype)."""

    index_field: str
    value_cols: list[tuple[str, int]]  # (field, column within the field) of the 8 floats, in order
    id_cols: list[tuple[str, int]]  # of FINGERPRINT_ID, SNAPSHOT_ID
    y_cols: list[tuple[str, int]]  # of x_cm, y_cm
    layout: str = "interleaved"  # "interleaved" A0 P0 A1 P1 ..., or "blocked" A0..A3 P0..P3


@dataclasses.dataclass
class ReleaseReport:
    """Counts found while reading, and every way the file differs from what the layout promises."""

    source: str
    n_points: int = 0
    x_rows: int = 0
    y_rows: int = 0
    n_snapshots: int = 0
    n_fingerprints: int = 0
    layout: str = ""
    problems: list[str] = dataclasses.field(default_factory=list)  # the layout's promises broken
    differences: list[str] = dataclasses.field(default_factory=list)  # vs. the published totals

    def summary(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class ReleaseChunk:
    """Snapshots read from a release file.

    Attributes:
        amplitude: float32 ``[n, 4, P]``; phase: float32 ``[n, 4, P]`` rad (P = points per snapshot).
        fingerprint_id, snapshot_id: int64 ``[n]``; position_cm: float64 ``[n, 2]``.
    """

    amplitude: np.ndarray
    phase: np.ndarray
    fingerprint_id: np.ndarray
    snapshot_id: np.ndarray
    position_cm: np.ndarray

    def __len__(self) -> int:
        return int(self.amplitude.shape[0])


def _columns(table) -> list[tuple[str, int, np.dtype]]:
    """(field, column, dtype) of every column of a PyTables table, vector fields expanded, in order."""
    out = []
    for name in table.dtype.names:
        dt = table.dtype.fields[name][0]
        base, shape = dt.base, dt.shape
        n = int(np.prod(shape)) if shape else 1
        out.extend((name, k if shape else -1, base) for k in range(n))
    return out


def _open_tables(path: Path):
    import tables

    if not path.exists():
        raise FormatError(f"{path}: no such file")
    try:
        return tables.open_file(str(path), "r")
    except (OSError, tables.HDF5ExtError, ValueError) as exc:
        raise FormatError(
            f"{path}: not a readable HDF5 file,"
            f" truncated or of another kind ({exc}); expected the OpenCSI data.h5"
        ) from exc


def _find_layout(path: Path, h5) -> tuple[Any, Any, ReleaseColumns]:
    keys = sorted(n._v_name for n in h5.root._f_iter_nodes())
    missing = [k for k in ("X", "y") if k not in keys]
    if missing:
        raise FormatError(
            f"{path}: not the OpenCSI release layout: keys {keys}, expected 'X' and 'y' "
            f"(missing {missing}); is this the published data.h5?"
        )
    tabs = []
    for k in ("X", "y"):
        node = h5.root[k]
        t = getattr(node, "table", None) if hasattr(node, "_v_children") else None
        if t is None:
            raise FormatError(
                f"{path}: /{k} is not a pandas table (format='table'; no /{k}/table); "
                "write it with DataFrame.to_hdf(..., format='table')"
            )
        tabs.append(t)
    X, y = tabs
    cx = _columns(X)
    ints = [(f, c) for f, c, d in cx if np.issubdtype(d, np.integer)]
    floats = [(f, c) for f, c, d in cx if np.issubdtype(d, np.floating)]
    if not ints or ints[0][1] != -1:
        raise FormatError(
            f"{path}: /X has no scalar integer index field first (fields {X.dtype}); "
            "expected index, 8 floats, 2 integer ids"
        )
    index_field = ints[0][0]
    ids = ints[1:]
    if len(floats) == 10 and not ids:  # a frame stored all-float: 8 values then the 2 ids
        floats, ids = floats[:8], floats[8:]
    if len(floats) != 2 * N_PORTS or len(ids) != 2:
        raise FormatError(
            f"{path}: /X has {len(floats)} float and {len(ids)} id column(s) besides the "
            f"index (fields {X.dtype}); the layout has 8 floats (amplitude, phase x 4 ports) "
            "and 2 ids (FINGERPRINT_ID, SNAPSHOT_ID)"
        )
    cy_all = _columns(y)
    if cy_all and cy_all[0][1] == -1 and np.issubdtype(cy_all[0][2], np.integer):
        cy_all = cy_all[1:]  # the first scalar integer field is the frame's index
    cy = [(f, c) for f, c, d in cy_all if np.issubdtype(d, np.number)]
    if len(cy) != 2:
        raise FormatError(
            f"{path}: /y has {len(cy)} value column(s) besides its index (fields {y.dtype}); "
            "expected 2 (x, y in cm)"
        )
    return X, y, ReleaseColumns(index_field=index_field, value_cols=floats, id_cols=ids, y_cols=cy)


def _take(rows: np.ndarray, cols: list[tuple[str, int]], dtype) -> np.ndarray:
    out = np.empty((rows.shape[0], len(cols)), dtype=dtype)
    for j, (f, c) in enumerate(cols):
        out[:, j] = rows[f] if c == -1 else rows[f][:, c]
    return out


def _split_values(v: np.ndarray, layout: str) -> tuple[np.ndarray, np.ndarray]:
    """``[rows, 8]`` -> (amplitude ``[rows, 4]``, phase ``[rows, 4]``)."""
    if layout == "interleaved":
        return v[:, 0::2], v[:, 1::2]
    return v[:, :N_PORTS], v[:, N_PORTS:]


def _detect_layout(v: np.ndarray) -> str | None:
    inter_neg = bool((v[:, 0::2] < 0).any())
    block_neg = bool((v[:, :N_PORTS] < 0).any())
    if not inter_neg:
        return "interleaved"
    if not block_neg:
        return "blocked"
    return None


class ReleaseReader(Closeable):
    """Read a release ``data.h5`` snapshot-chunk by snapshot-chunk, checking the layout as it goes.

    Args:
        path: the ``data.h5``.
        layout: ``"auto"`` (from the signs of the first chunk), ``"interleaved"`` or ``"blocked"``.
        n_points: points per snapshot; ``None`` reads it from the index column (39 for the release).
    """

    def __init__(self, path: str | os.PathLike, *, layout: str = "auto", n_points: int | None = None) -> None:
        if layout not in ("auto", "interleaved", "blocked"):
            raise ValueError(f"layout must be auto, interleaved or blocked, got {layout!r}")
        self.path = Path(path)
        self._h5 = _open_tables(self.path)
        try:
            self._X, self._y, self.cols = _find_layout(self.path, self._h5)
            self.report = ReleaseReport(
                source=str(self.path), x_rows=int(self._X.nrows), y_rows=int(self._y.nrows)
            )
            self.n_points = self._find_n_points() if n_points is None else int(n_points)
            self.report.n_points = self.n_points
            self._check_counts()
            self.cols.layout = self._choose_layout(layout)
            self.report.layout = self.cols.layout
        except Exception:
            self._h5.close()
            raise

    def _find_n_points(self) -> int:
        head = self._X.read(0, min(self._X.nrows, 4096), field=self.cols.index_field)
        if head.shape[0] == 0:
            raise FormatError(f"{self.path}: /X is empty")
        nz = np.flatnonzero(np.diff(head) <= 0)
        if head[0] != 0:
            raise FormatError(
                f"{self.path}: /X's index column starts at {head[0]}, expected 0 (points "
                "0..38 of the first snapshot)"
            )
        n = int(nz[0] + 1) if nz.shape[0] else int(head.shape[0])
        return n

    def _check_counts(self) -> None:
        r, P = self.report, self.n_points
        if r.x_rows % P:
            raise FormatError(
                f"{self.path}: /X has {r.x_rows} rows, not a multiple of {P} points per "
                f"snapshot ({r.x_rows % P} rows left over): a truncated or different file"
            )
        r.n_snapshots = r.x_rows // P
        if r.n_snapshots != r.y_rows:
            raise FormatError(
                f"{self.path}: /X holds {r.n_snapshots} snapshots ({r.x_rows} rows / {P}) "
                f"but /y has {r.y_rows} rows; they must agree one to one"
            )
        for key, got in (("points", P), ("X_rows", r.x_rows), ("y_rows", r.y_rows)):
            if got != PUBLISHED[key]:
                r.differences.append(f"{key}: {got} (published: {PUBLISHED[key]})")

    def _choose_layout(self, layout: str) -> str:
        if layout != "auto":
            return layout
        rows = self._X.read(0, min(self._X.nrows, 200 * self.n_points))
        got = _detect_layout(_take(rows, self.cols.value_cols, np.float32))
        if got is None:
            raise FormatError(
                f"{self.path}: cannot tell amplitude from phase columns (negative values in "
                "every candidate amplitude column); pass layout='interleaved' or 'blocked'"
            )
        return got

    def __len__(self) -> int:
        return self.report.n_snapshots

    def chunks(self, chunk_snapshots: int = DEFAULT_CHUNK_SNAPSHOTS) -> Iterator[ReleaseChunk]:
        """Yield all snapshots in file order, checking each chunk."""
        if chunk_snapshots <= 0:
            raise ValueError(f"chunk_snapshots must be positive, got {chunk_snapshots}")
        P, n = self.n_points, self.report.n_snapshots
        expect_index = np.arange(P)
        for a in range(0, n, chunk_snapshots):
            b = min(a + chunk_snapshots, n)
            try:
                rows = self._X.read(a * P, b * P)
                yv = self._y.read(a, b)
            except Exception as exc:  # PyTables raises HDF5ExtError and others on damaged chunks
                raise FormatError(
                    f"{self.path}: cannot read snapshots {a}..{b - 1} (/X rows {a * P}.."
                    f"{b * P - 1}): {exc}; the file is damaged"
                ) from exc
            k = b - a
            idx = rows[self.cols.index_field].reshape(k, P)
            bad = np.flatnonzero((idx != expect_index).any(axis=1))
            if bad.shape[0]:
                s = a + int(bad[0])
                raise FormatError(
                    f"{self.path}: /X rows {s * P}..{s * P + P - 1} (snapshot {s}) have point "
                    f"index {idx[bad[0]].tolist()[:8]}..., expected 0..{P - 1}"
                )
            v = _take(rows, self.cols.value_cols, np.float32).reshape(k, P, 2 * N_PORTS)
            ids = _take(rows, self.cols.id_cols, np.float64).reshape(k, P, 2)
            moving = np.flatnonzero((ids != ids[:, :1, :]).any(axis=(1, 2)))
            if moving.shape[0]:
                s = a + int(moving[0])
                raise FormatError(
                    f"{self.path}: FINGERPRINT_ID/SNAPSHOT_ID change within snapshot {s} "
                    f"(rows {s * P}..{s * P + P - 1})"
                )
            amp, ph = _split_values(v.reshape(k * P, 2 * N_PORTS), self.cols.layout)
            pos = _take(yv, self.cols.y_cols, np.float64)
            _check_values(self.path, a, P, amp.reshape(k, P * N_PORTS), ph.reshape(k, P * N_PORTS), pos)
            yield ReleaseChunk(
                amplitude=np.ascontiguousarray(amp.reshape(k, P, N_PORTS).transpose(0, 2, 1)),
                phase=np.ascontiguousarray(ph.reshape(k, P, N_PORTS).transpose(0, 2, 1)),
                fingerprint_id=ids[:, 0, 0].astype(np.int64),
                snapshot_id=ids[:, 0, 1].astype(np.int64),
                position_cm=pos,
            )

    def _close(self) -> None:
        self._h5.close()


#: the largest |coordinate| of a release position: 1 km in the file's centimetres
_MAX_POSITION_CM = 1e5
#: the largest |value| of an amplitude or (sanitised, unwrapped) phase: a float32 whose square is above
#: float32's largest (3.4e38) is infinite in every sum of powers; 1e15 keeps sums of thousands finite
_MAX_VALUE = 1e15


def _check_values(path: Path, first: int, P: int, amp: np.ndarray, ph: np.ndarray, pos: np.ndarray) -> None:
    """Raise :class:`FormatError` naming the snapshot and its ``/X`` rows for a value the layout cannot
    hold: NaN or inf, a magnitude over :data:`_MAX_VALUE`, a negative amplitude, a position that is not
    finite or beyond 1 km."""
    with np.errstate(invalid="ignore"):
        huge = ~(np.abs(amp) <= _MAX_VALUE).all(axis=1) | ~(np.abs(ph) <= _MAX_VALUE).all(axis=1)
        checks = (
            (huge, f"an amplitude or phase that is NaN, inf or beyond {_MAX_VALUE:g}"),
            ((amp < 0).any(axis=1), "a negative amplitude"),
            (~(np.abs(pos) <= _MAX_POSITION_CM).all(axis=1), "a position (y) not finite or beyond 1 km"),
        )
    for bad, what in checks:
        if bad.any():
            s = first + int(np.argmax(bad))
            raise FormatError(
                f"{path}: snapshot {s} (/X rows {s * P}..{s * P + P - 1}, /y row {s}) holds {what} "
                f"({int(bad.sum())} snapshots of this chunk); the file is damaged or not the release"
            )


def import_release(
    path: str | os.PathLike,
    out: str | os.PathLike,
    *,
    layout: str = "auto",
    chunk_snapshots: int = DEFAULT_CHUNK_SNAPSHOTS,
    compression: str | None = "gzip",
    hash_source: bool = True,
    progress: Callable[[int, int], None] | None = None,
    buffer_bytes: int = 64 << 20,
) -> ReleaseReport:
    """Import a release ``data.h5`` into a store (stage ``preprocessed``, S = 39), fingerprint by fingerprint.

    Memory: one chunk, PyTables' read buffer (about 17 MB for this row size) and the store writer's
    ``buffer_bytes``. Fingerprints must come as contiguous runs of rows (as in the published file);
    snapshot ids must run 0, 1, ... within each and the position stay constant. Returns the report
    (``differences`` lists where the file's totals differ from the published ones).

    Raises:
        FormatError: another layout, counts that disagree, or a promise of the layout broken.
    """
    from opencsi.formats.store import StoreWriter

    path = Path(path)
    with ReleaseReader(path, layout=layout) as rd:
        rep = rd.report
        prov = {
            "tool": "opencsi import-release",
            "code_version": code_version(),
            "source": str(path.resolve()),
            "source_bytes": path.stat().st_size,
            "layout": rd.cols.layout,
            "source_sha256": sha256_file(path) if hash_source else None,
        }
        writer = StoreWriter(
            out,
            n_subcarriers=rd.n_points,
            provenance=prov,
            stage="preprocessed",
            compression=compression,
            buffer_bytes=buffer_bytes,
        )
        try:
            seen: set[int] = set()
            buf: list[ReleaseChunk] = []
            cur: int | None = None
            done = 0

            def flush() -> None:
                if cur is None or not buf:
                    return
                amp = np.concatenate([c.amplitude for c in buf])
                ph = np.concatenate([c.phase for c in buf])
                sid = np.concatenate([c.snapshot_id for c in buf])
                pos = np.concatenate([c.position_cm for c in buf])
                if not np.array_equal(sid, np.arange(sid.shape[0])):
                    j = int(np.flatnonzero(sid != np.arange(sid.shape[0]))[0])
                    rep.problems.append(
                        f"fingerprint {cur}: snapshot ids are not 0..{sid.shape[0] - 1} "
                        f"(at position {j}: {int(sid[j])})"
                    )
                if not (pos == pos[0]).all():
                    rep.problems.append(
                        f"fingerprint {cur}: position changes within the fingerprint "
                        f"({pos.min(axis=0).tolist()}..{pos.max(axis=0).tolist()} cm); "
                        "the first is used"
                    )
                writer.add_location(
                    cur,
                    (pos[0, 0] / 100.0, pos[0, 1] / 100.0),
                    amp,
                    ph,
                    snapshot_id=sid,
                    report={"release": {"rows": int(sid.shape[0])}},
                )
                buf.clear()

            for ch in rd.chunks(chunk_snapshots):
                fid = ch.fingerprint_id
                cuts = np.flatnonzero(np.diff(fid)) + 1
                for lo, hi in zip(
                    np.concatenate(([0], cuts)), np.concatenate((cuts, [len(ch)])), strict=True
                ):
                    f = int(fid[lo])
                    part = ReleaseChunk(
                        ch.amplitude[lo:hi],
                        ch.phase[lo:hi],
                        fid[lo:hi],
                        ch.snapshot_id[lo:hi],
                        ch.position_cm[lo:hi],
                    )
                    if f != cur:
                        flush()
                        if f in seen:
                            raise FormatError(
                                f"{path}: fingerprint {f} appears again at snapshot {done + lo} "
                                "after other fingerprints; the layout keeps each fingerprint's "
                                "rows together"
                            )
                        seen.add(f)
                        cur = f
                    buf.append(part)
                done += len(ch)
                if progress is not None:
                    progress(done, len(rd))
            flush()
            rep.n_fingerprints = len(seen)
            if rep.n_fingerprints != PUBLISHED["fingerprints"]:
                rep.differences.append(
                    f"fingerprints: {rep.n_fingerprints} (published: {PUBLISHED['fingerprints']})"
                )
            prov["report"] = rep.summary()
            writer.set_provenance(prov)
        except BaseException:
            writer.abort()
            raise
        writer.close()
    if rep.problems:
        log.warning(
            "%s: %d problem(s) with the layout's promises, first: %s",
            path,
            len(rep.problems),
            rep.problems[0],
        )
    return rep


def write_release(
    out: str | os.PathLike,
    chunks: Iterator[ReleaseChunk],
    *,
    layout: str = "interleaved",
    renumber: bool = True,
) -> int:
    """Write snapshots in the release layout (pandas HDFStore, table format, keys X and y), streamed.

    Written under ``.<name>.partial`` and renamed at the end. Values float32, ids int64, index int64
    0..P-1, y (x, y) cm float64. With ``renumber`` (default), SNAPSHOT_ID counts 0, 1, ... within each
    fingerprint in the order written, as the layout promises (the preprocessing drops snapshots, which
    leaves gaps in the original ids). Returns the number of snapshots written.
    """

    import pandas as pd

    out = Path(out)
    names = (
        [f"{k}{p}" for p in range(N_PORTS) for k in ("amplitude_", "phase_")]
        if layout == "interleaved"
        else [f"amplitude_{p}" for p in range(N_PORTS)] + [f"phase_{p}" for p in range(N_PORTS)]
    )
    n = 0
    counter: dict[int, int] = {}
    with atomic_path(out, check=lambda tmp: _check_release(tmp, n)) as tmp:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", category=pd.errors.PerformanceWarning)
            with pd.HDFStore(tmp, mode="w") as st:
                for ch in chunks:
                    k, _, P = ch.amplitude.shape
                    a = ch.amplitude.transpose(0, 2, 1).reshape(k * P, N_PORTS)
                    p = ch.phase.transpose(0, 2, 1).reshape(k * P, N_PORTS)
                    vals = np.empty((k * P, 2 * N_PORTS), np.float32)
                    if layout == "interleaved":
                        vals[:, 0::2], vals[:, 1::2] = a, p
                    else:
                        vals[:, :N_PORTS], vals[:, N_PORTS:] = a, p
                    X = pd.DataFrame(vals, columns=names, index=np.tile(np.arange(P, dtype=np.int64), k))
                    X["FINGERPRINT_ID"] = np.repeat(ch.fingerprint_id.astype(np.int64), P)
                    sid = ch.snapshot_id.astype(np.int64)
                    if renumber:
                        sid = _renumber(ch.fingerprint_id.astype(np.int64), counter)
                    X["SNAPSHOT_ID"] = np.repeat(sid, P)
                    y = pd.DataFrame(
                        np.asarray(ch.position_cm, np.float64),
                        columns=["x", "y"],
                        index=np.arange(n, n + k, dtype=np.int64),
                    )
                    st.append("X", X, format="table", index=False)
                    st.append("y", y, format="table", index=False)
                    n += k
    return n


def _check_release(path: Path, n: int) -> None:
    """A written release file reads back: keys ``X`` and ``y`` with ``n`` rows of ``y`` (a write that a
    full disk cut short without an error fails here, before it replaces anything)."""
    import pandas as pd

    with pd.HDFStore(path, mode="r") as st:
        if n and ("/X" not in st.keys() or "/y" not in st.keys()):
            raise ValueError("keys X and y missing")
        rows = st.get_storer("y").nrows if n else 0
    if rows != n:
        raise ValueError(f"{rows} of {n} rows of y")


def _renumber(fid: np.ndarray, counter: dict[int, int]) -> np.ndarray:
    """Running 0, 1, ... per fingerprint id across chunks (``counter`` holds the next id of each)."""
    out = np.empty(fid.shape[0], np.int64)
    for f in np.unique(fid):
        sel = np.flatnonzero(fid == f)
        start = counter.get(int(f), 0)
        out[sel] = start + np.arange(sel.shape[0])
        counter[int(f)] = start + sel.shape[0]
    return out


def store_chunks(
    store_path: str | os.PathLike, chunk_snapshots: int = DEFAULT_CHUNK_SNAPSHOTS
) -> Iterator[ReleaseChunk]:
    """A store's snapshots as release chunks (positions in cm, location ids as fingerprint ids)."""
    from opencsi.formats.store import RadioMapStore

    with RadioMapStore.open(store_path) as s:
        for c in s.iter_chunks(chunk_snapshots):
            yield ReleaseChunk(c.amplitude, c.phase, c.location_id, c.snapshot_id, c.position_m * 100.0)


def features_chunks(
    features_path: str | os.PathLike, chunk_snapshots: int = DEFAULT_CHUNK_SNAPSHOTS
) -> Iterator[ReleaseChunk]:
    """A features file's rows as release chunks ([N, 2, 39, 4] -> amplitude, phase [N, 4, 39])."""
    from opencsi.formats.features import iter_features

    for f in iter_features(features_path, chunk_snapshots):
        yield ReleaseChunk(
            np.ascontiguousarray(f.features[:, 0].transpose(0, 2, 1)),
            np.ascontiguousarray(f.features[:, 1].transpose(0, 2, 1)),
            f.location_id,
            f.snapshot_id,
            f.position_m * 100.0,
        )
