"""The features file: the preprocessing's output and the localization models' input (``features.h5``).

Schema (HDF5, readable by any HDF5 tool; documented in ``docs/formats.md``):

``/features``        float32 ``[N, 2, 39, 4]``: channel 0 = amplitude (linear, as recorded), channel 1 =
                     phase (rad, sanitised); 39 subcarrier points; 4 antenna ports.
``/position_m``      float64 ``[N, 2]``: (x, y) of the stop where the snapshot was recorded, metres.
``/location_id``     int64 ``[N]``: the radio map's location (fingerprint) id.
``/snapshot_id``     int64 ``[N]``: the snapshot's index within its location.
``/true_position_m`` float64 ``[N, 2]``, optional: the true antenna position where a world knows it (twin).
root attributes      ``provenance`` (JSON string: config, seed, code_version, source file and hash, per-step
                     drop report), ``schema`` = ``"opencsi.features/1"``, ``complete`` = 1 once the last row
                     is written.

Writes are crash-safe: rows stream into ``.<name>.partial`` beside the target and the file is renamed onto
the target only after ``complete`` is set and the data are flushed, so an interrupted run leaves no file
that looks complete. Reads can go in row chunks (:func:`iter_features`) with memory bounded by the chunk.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core.lifecycle import Closeable
from opencsi.errors import FormatError
from opencsi.formats._io import PartialH5Writer, check_finite, dumps, partial_path
from opencsi.formats.h5chunks import read_rows, read_rows_checked
from opencsi.parts.locations import Locations

log = logging.getLogger(__name__)

SCHEMA = "opencsi.features/1"
N_CHANNELS = 2
N_POINTS = 39
N_PORTS = 4
FEATURE_SHAPE = (N_CHANNELS, N_POINTS, N_PORTS)
#: rows per HDF5 chunk: 1024 x 2 x 39 x 4 float32 = 1.2 MiB, a good size for gzip and for row reads
CHUNK_ROWS = 1024
DEFAULT_READ_CHUNK_ROWS = 65536

_REQUIRED = ("features", "position_m", "location_id", "snapshot_id")


@dataclass(frozen=True)
class Features:
    """Features of N snapshots, as stored in ``features.h5``.

    Attributes:
        features: float32 ``[N, 2, 39, 4]`` (amplitude, phase) x 39 points x 4 ports.
        position_m: float64 ``[N, 2]`` stop position (x, y), metres.
        location_id: int64 ``[N]`` location (fingerprint) id.
        snapshot_id: int64 ``[N]`` snapshot index within its location.
        provenance: the decoded provenance JSON.
        true_position_m: float64 ``[N, 2]`` true position where known, else ``None``.
        source: path the set was read from (``""`` when built in memory).
        sha256: hex digest of the file's bytes (``""`` when built in memory or not hashed).

    The one container of a features file's rows: the reader's output and the localization's input
    (:class:`opencsi.localization.data.FeatureSet` is this class).
    """

    features: np.ndarray
    position_m: np.ndarray
    location_id: np.ndarray
    snapshot_id: np.ndarray
    provenance: dict[str, Any] = field(default_factory=dict)
    true_position_m: np.ndarray | None = None
    source: str = ""
    sha256: str = ""

    def __len__(self) -> int:
        return int(self.features.shape[0])

    def locations(self):
        """The distinct locations (sorted by id) with their positions, lines and snapshot rows
        (:class:`opencsi.parts.locations.Locations`)."""
        return Locations.from_rows(self.location_id, self.position_m)


def _check_arrays(
    features: np.ndarray,
    position_m: np.ndarray,
    location_id: np.ndarray,
    snapshot_id: np.ndarray,
    true_position_m: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    f = np.asarray(features, dtype=np.float32)
    if f.ndim != 4 or f.shape[1:] != FEATURE_SHAPE:
        raise ValueError(f"features must be [N, {N_CHANNELS}, {N_POINTS}, {N_PORTS}], got shape {f.shape}")
    n = f.shape[0]
    p = np.asarray(position_m, dtype=np.float64)
    if p.shape != (n, 2):
        raise ValueError(f"position_m must be [{n}, 2], got shape {p.shape}")
    loc = np.asarray(location_id)
    snap = np.asarray(snapshot_id)
    for name, a in (("location_id", loc), ("snapshot_id", snap)):
        if a.shape != (n,):
            raise ValueError(f"{name} must be [{n}], got shape {a.shape}")
        if a.size and not np.issubdtype(a.dtype, np.integer):
            if not np.all(np.equal(np.mod(a, 1), 0)):
                raise ValueError(f"{name} must hold integers")
    t = None
    if true_position_m is not None:
        t = np.asarray(true_position_m, dtype=np.float64)
        if t.shape != (n, 2):
            raise ValueError(f"true_position_m must be [{n}, 2], got shape {t.shape}")
    return f, p, loc.astype(np.int64), snap.astype(np.int64), t


class FeaturesWriter(PartialH5Writer):
    """Stream rows into a features file; the file appears at ``path`` only on a successful :meth:`close`.

    Use as a context manager; an exception inside the ``with`` block removes the partial file::

        with FeaturesWriter(path, provenance=prov, with_true_position=False) as w:
            for batch in batches:
                w.append(feat, pos, loc, snap)
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        provenance: dict[str, Any],
        with_true_position: bool = False,
        compression: str | None = "gzip",
        compression_opts: int | None = 1,
        buffer_chunks: int = 2,
    ) -> None:
        # rows are queued and written a whole chunk at a time (compressed in parallel); memory stays
        # bounded by ``buffer_chunks`` feature chunks, whatever the size of the map
        self._buffer_bytes = int(buffer_chunks) * CHUNK_ROWS * int(np.prod(FEATURE_SHAPE)) * 4
        self._with_true = with_true_position
        self._n = 0
        self._provenance = dict(provenance)
        self._open_partial(path)
        self._f.attrs["schema"] = SCHEMA
        self._f.attrs["provenance"] = dumps(self._provenance)
        kw = dict(
            compression=compression,
            compression_opts=compression_opts if compression else None,
            shuffle=compression is not None,
        )
        self._ds = {
            "features": self._f.create_dataset(
                "features",
                shape=(0, *FEATURE_SHAPE),
                maxshape=(None, *FEATURE_SHAPE),
                dtype="<f4",
                chunks=(CHUNK_ROWS, *FEATURE_SHAPE),
                **kw,
            ),
            "position_m": self._f.create_dataset(
                "position_m", shape=(0, 2), maxshape=(None, 2), dtype="<f8", chunks=(CHUNK_ROWS * 8, 2), **kw
            ),
            "location_id": self._f.create_dataset(
                "location_id", shape=(0,), maxshape=(None,), dtype="<i8", chunks=(CHUNK_ROWS * 8,), **kw
            ),
            "snapshot_id": self._f.create_dataset(
                "snapshot_id", shape=(0,), maxshape=(None,), dtype="<i8", chunks=(CHUNK_ROWS * 8,), **kw
            ),
        }
        if with_true_position:
            self._ds["true_position_m"] = self._f.create_dataset(
                "true_position_m",
                shape=(0, 2),
                maxshape=(None, 2),
                dtype="<f8",
                chunks=(CHUNK_ROWS * 8, 2),
                **kw,
            )
        self._ds["features"].attrs["axes"] = (
            "snapshot, channel (0 amplitude linear, 1 phase rad), point, port"
        )
        self._ds["position_m"].attrs["units"] = "m"

    def __len__(self) -> int:
        return self._n

    def set_provenance(self, provenance: dict[str, Any]) -> None:
        """Replace the provenance (for example to add the final drop report before closing)."""
        self._provenance = dict(provenance)
        self._f.attrs["provenance"] = dumps(self._provenance)

    def append(
        self,
        features: np.ndarray,
        position_m: np.ndarray,
        location_id: np.ndarray,
        snapshot_id: np.ndarray,
        true_position_m: np.ndarray | None = None,
    ) -> None:
        """Append a batch of rows (shapes as in :class:`Features`)."""
        if (true_position_m is not None) != self._with_true:
            raise ValueError(
                "true_position_m must be given for every batch iff the writer was opened with_true_position"
            )
        f, p, loc, snap, t = _check_arrays(features, position_m, location_id, snapshot_id, true_position_m)
        n = f.shape[0]
        if n == 0:
            return
        for name, a in (
            ("features", f),
            ("position_m", p),
            ("location_id", loc),
            ("snapshot_id", snap),
            ("true_position_m", t),
        ):
            if a is None:
                continue
            self._append(self._ds[name], a)
        self._n += n

    def close(self) -> Path:
        """Mark the file complete, flush, and rename it onto ``path``. Returns ``path``."""
        if self._f is None:
            return self.path
        self._flush()
        self._commit()
        log.info("wrote %d feature rows to %s", self._n, self.path)
        return self.path


def write_features(
    path: str | os.PathLike,
    features: np.ndarray,
    position_m: np.ndarray,
    location_id: np.ndarray,
    snapshot_id: np.ndarray,
    *,
    provenance: dict[str, Any],
    true_position_m: np.ndarray | None = None,
) -> Path:
    """Write a whole features file at once (crash-safe: temp name, then rename). Returns ``path``.

    Args:
        path: target file (``features.h5``).
        features: float32 ``[N, 2, 39, 4]``.
        position_m: float64 ``[N, 2]``, metres.
        location_id: int ``[N]``.
        snapshot_id: int ``[N]``.
        provenance: JSON-serialisable dict (config, seed, code_version, source and hash, drop report).
        true_position_m: float64 ``[N, 2]`` or ``None``.
    """
    with FeaturesWriter(path, provenance=provenance, with_true_position=true_position_m is not None) as w:
        w.append(features, position_m, location_id, snapshot_id, true_position_m)
    return Path(path)


#: the largest |coordinate| a stored position may have: 1 km. A room is metres across (the paper's area is
#: under 4 m); a larger value is a unit error or damage, and its squares overflow
MAX_POSITION_M = 1000.0
#: what each dataset must hold: numpy dtype kinds (float; signed or unsigned integer)
_KINDS = {
    "features": "f",
    "position_m": "f",
    "true_position_m": "f",
    "location_id": "iu",
    "snapshot_id": "iu",
}


def check_positions(path: str | os.PathLike, dataset: str, a: np.ndarray, first_row: int = 0) -> None:
    """Raise :class:`FormatError` naming the file, dataset and row of a (finite) position beyond
    :data:`MAX_POSITION_M`."""
    big = ~(np.abs(a) <= MAX_POSITION_M).all(axis=1) if a.size else np.zeros(0, bool)
    if big.any():
        r = int(np.argmax(big))
        raise FormatError(
            f"{path}: /{dataset} row {first_row + r} is {a[r].tolist()} m, beyond +-{MAX_POSITION_M:g} m "
            f"({int(big.sum())} such rows): a unit error or a damaged file"
        )


class FeaturesFile(Closeable):
    """An open features file for row-range reads. ``len()`` is the row count; use as a context manager."""

    def __init__(self, path: str | os.PathLike) -> None:
        import h5py  # heavy: loaded when a file is opened, not when the package is

        self.path = Path(path)
        if not self.path.exists():
            partial = partial_path(self.path)
            hint = (
                f" (an unfinished {partial.name} is there: the run that wrote it was interrupted)"
                if partial.exists()
                else ""
            )
            raise FormatError(f"{self.path}: no such features file{hint}")
        try:
            self._f = h5py.File(self.path, "r")
        except OSError as exc:
            raise FormatError(
                f"{self.path}: not a readable HDF5 file,"
                f" truncated or of another kind ({exc}); expected a features.h5"
            ) from exc
        try:
            self._check()
        except Exception:
            self._f.close()
            raise

    def _check(self) -> None:
        f = self._f
        missing = [k for k in _REQUIRED if k not in f]
        if missing:
            raise FormatError(
                f"{self.path}: not a features file, missing datasets {missing} (has {sorted(f.keys())})"
            )
        if int(f.attrs.get("complete", 1)) != 1:
            raise FormatError(
                f"{self.path}: incomplete features file (attribute complete=0): "
                "the run that wrote it did not finish; run it again"
            )
        schema = f.attrs.get("schema", SCHEMA)
        schema = schema.decode() if isinstance(schema, bytes) else str(schema)
        if schema != SCHEMA:
            raise FormatError(
                f"{self.path}: schema {schema!r}; this version of opencsi reads {SCHEMA!r} (a newer version "
                "wrote it, or it is another kind of file)"
            )
        for k, kinds in _KINDS.items():
            if k in f and f[k].dtype.kind not in kinds:
                want = "floating point" if kinds == "f" else "integer"
                raise FormatError(f"{self.path}: /{k} is stored as {f[k].dtype}, expected {want} values")
        n = f["features"].shape[0]
        if f["features"].shape[1:] != FEATURE_SHAPE:
            raise FormatError(
                f"{self.path}: /features has shape {f['features'].shape}, "
                f"expected [N, {N_CHANNELS}, {N_POINTS}, {N_PORTS}]"
            )
        for k, shape in (
            ("position_m", (n, 2)),
            ("location_id", (n,)),
            ("snapshot_id", (n,)),
            ("true_position_m", (n, 2)),
        ):
            if k in f and f[k].shape != shape:
                raise FormatError(f"{self.path}: /{k} has shape {f[k].shape}, expected {list(shape)}")
        self.n = n
        raw = f.attrs.get("provenance", "{}")
        if isinstance(raw, bytes):
            raw = raw.decode()
        try:
            self.provenance = json.loads(raw)
        except json.JSONDecodeError as exc:
            raise FormatError(f"{self.path}: root attribute 'provenance' is not JSON ({exc})") from exc
        self.has_true_position = "true_position_m" in f

    def __len__(self) -> int:
        return self.n

    def read(self, start: int = 0, stop: int | None = None) -> Features:
        """Rows ``start:stop`` as a :class:`Features`."""
        stop = self.n if stop is None else min(stop, self.n)
        try:
            return self._read(start, stop)
        except OSError as exc:
            raise FormatError(
                f"{self.path}: cannot read rows {start}..{stop - 1} ({exc}); the file is "
                "damaged: run the preprocessing again"
            ) from exc

    def _read(self, start: int, stop: int) -> Features:
        f = self._f
        doubt: dict[str, bool] = {}

        def rows(name: str) -> np.ndarray:
            a, doubt[name] = read_rows_checked(f[name], start, stop)
            return a

        out = Features(
            features=rows("features"),
            position_m=rows("position_m"),
            location_id=rows("location_id"),
            snapshot_id=rows("snapshot_id"),
            provenance=self.provenance,
            true_position_m=rows("true_position_m") if self.has_true_position else None,
        )
        # numbers are checked at the door: a NaN here would surface as a method "that did not learn"
        check_finite(self.path, "features", out.features, start, exact=doubt["features"])
        check_finite(self.path, "position_m", out.position_m, start, exact=doubt["position_m"])
        check_positions(self.path, "position_m", out.position_m, start)
        if out.true_position_m is not None:
            check_finite(
                self.path, "true_position_m", out.true_position_m, start, exact=doubt["true_position_m"]
            )
            check_positions(self.path, "true_position_m", out.true_position_m, start)
        return out

    def read_column(self, name: str) -> np.ndarray:
        """One whole small dataset (``position_m``, ``location_id``, ``snapshot_id``, ``true_position_m``)."""
        if name == "features":
            raise ValueError("read /features in row chunks with read() or iter_features()")
        a = read_rows(self._f[name], 0, self.n)
        check_finite(self.path, name, a)
        return a

    def _close(self) -> None:
        self._f.close()


def read_features(path: str | os.PathLike) -> Features:
    """Read a whole features file. For files larger than memory use :func:`iter_features`.

    Raises:
        FormatError: the file is missing, not HDF5, lacks a dataset, has wrong shapes, or is incomplete.
    """
    with FeaturesFile(path) as ff:
        return ff.read()


def iter_features(path: str | os.PathLike, chunk_rows: int = DEFAULT_READ_CHUNK_ROWS) -> Iterator[Features]:
    """Yield the file's rows in order, ``chunk_rows`` at a time (memory bounded by the chunk)."""
    if chunk_rows <= 0:
        raise ValueError(f"chunk_rows must be positive, got {chunk_rows}")
    with FeaturesFile(path) as ff:
        for start in range(0, ff.n, chunk_rows):
            yield ff.read(start, start + chunk_rows)
