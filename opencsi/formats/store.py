"""One HDF5 file per radio map: the CSI of every snapshot, the metrics, positions and provenance.

Schema ``opencsi.radiomap/1`` (plain HDF5 datasets, readable from MATLAB, h5py, HDFView; see
``docs/formats.md``). N snapshots, L locations, S subcarriers (400 for recordings, 39 for the
preprocessed release), 4 ports:

``/amplitude``            float32 ``[N, 4, S]`` linear amplitude, exactly the recorded float32.
``/phase``                float32 ``[N, 4, S]`` phase, rad. (Amplitude and phase rather than complex: the
                          recorder writes these two float32, so storing them is lossless; ``csi =
                          amplitude .* exp(1i * phase)``.)
``/repaired``             uint8 ``[N, 4, S]``: 1 where the value was missing or NaN/inf and was interpolated.
``/tti``                  int32 ``[N]`` TTI as recorded (0..10239); -1 where unknown (the release).
``/tti_unwrapped``        int64 ``[N]`` TTI counted on across wraps within the location's recording.
``/location_id``          int64 ``[N]``; ``/snapshot_id`` int64 ``[N]`` (0.. within its location).
``/position_m``           float64 ``[N, 2]`` stop position (x, y), metres.
``/true_position_m``      float64 ``[N, 2]``, only where a world knows it (the twin).
``/locations/id``         int64 ``[L]``; ``/locations/position_m`` float64 ``[L, 2]``;
``/locations/first``      int64 ``[L]`` first row of the location; ``/locations/count`` int64 ``[L]``.
``/locations/report``     variable-length UTF-8 strings ``[L]``: JSON of what the reader repaired and dropped.
``/else/values``          float32 ``[M, 21]`` (attribute ``fields``); ``/else/location_id`` int64 ``[M]``.
``/info/values``          float32 ``[K, 5]``  (attribute ``fields``); ``/info/location_id`` int64 ``[K]``.
root attributes           ``schema``, ``complete`` (1 once finished), ``n_subcarriers``, ``n_ports``,
                          ``stage`` (``"raw"`` or ``"preprocessed"``), ``provenance`` (JSON: config, seed,
                          code version, source files and their SHA-256).

The snapshot datasets are chunked along the snapshot axis (64 snapshots a chunk, so one location of about
1000 snapshots is a contiguous run of ~16 chunks), gzip level 1 with shuffle (every HDF5 tool has gzip).
Writes stream location by location into ``.<name>.partial`` and become ``<name>`` only after the last
one, with ``complete=1``: an interrupted conversion leaves no file that looks complete.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core.lifecycle import Closeable
from opencsi.errors import FormatError
from opencsi.formats._io import PartialH5Writer, check_finite, dumps, partial_path
from opencsi.formats.h5chunks import read_rows
from opencsi.formats.srsfiles import ELSE_FIELDS, ELSE_RECORD_FLOATS, INFO_FIELDS, INFO_RECORD_FLOATS, N_PORTS

log = logging.getLogger(__name__)

SCHEMA = "opencsi.radiomap/1"
CHUNK_SNAPSHOTS = 64
_SNAPSHOT_1D = ("tti", "tti_unwrapped", "location_id", "snapshot_id")


@dataclasses.dataclass
class Snapshots:
    """A row range of a store.

    Attributes:
        amplitude: float32 ``[n, 4, S]``; phase: float32 ``[n, 4, S]`` rad; repaired: bool ``[n, 4, S]``.
        tti: int32 ``[n]``; tti_unwrapped: int64 ``[n]``; location_id, snapshot_id: int64 ``[n]``.
        position_m: float64 ``[n, 2]``; true_position_m: float64 ``[n, 2]`` or ``None``.
    """

    amplitude: np.ndarray
    phase: np.ndarray
    repaired: np.ndarray
    tti: np.ndarray
    tti_unwrapped: np.ndarray
    location_id: np.ndarray
    snapshot_id: np.ndarray
    position_m: np.ndarray
    true_position_m: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.amplitude.shape[0])

    def csi(self) -> np.ndarray:
        """complex64 ``[n, 4, S]``."""
        return (self.amplitude * np.exp(1j * self.phase)).astype(np.complex64)


class StoreWriter(PartialH5Writer):
    """Stream locations into a new store; the file appears at ``path`` only on a successful :meth:`close`.

    Args:
        path: the target ``map.h5``.
        n_subcarriers: S.
        provenance: JSON-ready dict (config, seed, code version, sources and hashes); may be updated
            with :meth:`set_provenance` before closing.
        with_true_position: whether every location will carry a true position.
        stage: ``"raw"`` (recorded CSI) or ``"preprocessed"`` (e.g. the 39-point release).
        compression: ``"gzip"`` (default, level 1, readable everywhere), ``"lzf"`` (faster, h5py only) or
            ``None``.
        buffer_bytes: rows are queued and written in slabs of about this size (memory bound of the
            writer; 64 MiB by default).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        n_subcarriers: int,
        provenance: dict[str, Any],
        with_true_position: bool = False,
        stage: str = "raw",
        compression: str | None = "gzip",
        buffer_bytes: int = 64 << 20,
    ) -> None:
        if stage not in ("raw", "preprocessed"):
            raise ValueError(f"stage must be 'raw' or 'preprocessed', got {stage!r}")
        if compression not in ("gzip", "lzf", None):
            raise ValueError(f"compression must be 'gzip', 'lzf' or None, got {compression!r}")
        self.n_sc = int(n_subcarriers)
        self._with_true = with_true_position
        self._n = 0
        self._buffer_bytes = int(buffer_bytes)
        self._loc_rows: list[tuple[int, float, float, int, int, str]] = []
        self._seen: set[int] = set()
        f = self._open_partial(path)
        f.attrs.update(schema=SCHEMA, n_subcarriers=self.n_sc, n_ports=N_PORTS, stage=stage)
        f.attrs["provenance"] = dumps(provenance)
        kw = _compression_options(compression)
        self._ds = {}
        self._create_snapshot_datasets(f, kw)
        for grp, nf, fields in (
            ("else", ELSE_RECORD_FLOATS, ELSE_FIELDS),
            ("info", INFO_RECORD_FLOATS, INFO_FIELDS),
        ):
            g = f.create_group(grp)
            v = g.create_dataset(
                "values", shape=(0, nf), maxshape=(None, nf), dtype="<f4", chunks=(4096, nf), **kw
            )
            v.attrs["fields"] = ",".join(fields)
            g.create_dataset("location_id", shape=(0,), maxshape=(None,), dtype="<i8", chunks=(4096,), **kw)

    def _create_snapshot_datasets(self, f: Any, kw: dict[str, Any]) -> None:
        """Create the per-snapshot datasets (CSI, ids, TTIs, positions), empty and growable, with units."""
        big = (CHUNK_SNAPSHOTS, N_PORTS, max(self.n_sc, 1))
        for name, dt in (("amplitude", "<f4"), ("phase", "<f4"), ("repaired", "u1")):
            self._ds[name] = f.create_dataset(
                name,
                shape=(0, N_PORTS, self.n_sc),
                maxshape=(None, N_PORTS, self.n_sc),
                dtype=dt,
                chunks=big,
                **kw,
            )
        small = (CHUNK_SNAPSHOTS * 64,)
        for name, dt in (
            ("tti", "<i4"),
            ("tti_unwrapped", "<i8"),
            ("location_id", "<i8"),
            ("snapshot_id", "<i8"),
        ):
            self._ds[name] = f.create_dataset(
                name, shape=(0,), maxshape=(None,), dtype=dt, chunks=small, **kw
            )
        pos_names = ["position_m"] + (["true_position_m"] if self._with_true else [])
        for name in pos_names:
            self._ds[name] = f.create_dataset(
                name, shape=(0, 2), maxshape=(None, 2), dtype="<f8", chunks=(CHUNK_SNAPSHOTS * 64, 2), **kw
            )
            self._ds[name].attrs["units"] = "m"
        self._ds["amplitude"].attrs["axes"] = "snapshot, port, subcarrier"
        self._ds["amplitude"].attrs["units"] = "linear"
        self._ds["phase"].attrs["units"] = "rad"

    def __len__(self) -> int:
        return self._n

    def set_provenance(self, provenance: dict[str, Any]) -> None:
        """Replace the provenance attribute."""
        self._f.attrs["provenance"] = dumps(provenance)

    def add_location(
        self,
        loc_id: int,
        position_m: tuple[float, float],
        amplitude: np.ndarray,
        phase: np.ndarray,
        *,
        repaired: np.ndarray | None = None,
        tti: np.ndarray | None = None,
        tti_unwrapped: np.ndarray | None = None,
        snapshot_id: np.ndarray | None = None,
        else_values: np.ndarray | None = None,
        info_values: np.ndarray | None = None,
        true_position_m: tuple[float, float] | None = None,
        report: dict[str, Any] | None = None,
    ) -> None:
        """Append one location's snapshots (``amplitude``/``phase`` float32 ``[n, 4, S]``) and metrics.

        ``tti`` defaults to -1 (unknown), ``snapshot_id`` to ``0..n-1``, ``repaired`` to all False.
        """
        loc_id = int(loc_id)
        if loc_id in self._seen:
            raise ValueError(f"location {loc_id} was already added")
        amp = np.asarray(amplitude, dtype=np.float32)
        ph = np.asarray(phase, dtype=np.float32)
        if amp.ndim != 3 or amp.shape[1:] != (N_PORTS, self.n_sc) or ph.shape != amp.shape:
            raise ValueError(
                f"amplitude and phase must be [n, {N_PORTS}, {self.n_sc}], got {amp.shape} and {ph.shape}"
            )
        if (true_position_m is None) == self._with_true:
            raise ValueError(
                "true_position_m must be given for every location iff the writer has with_true_position"
            )
        n = amp.shape[0]
        rep = np.zeros(amp.shape, np.uint8) if repaired is None else np.asarray(repaired).astype(np.uint8)
        t = np.full(n, -1, np.int32) if tti is None else np.asarray(tti, np.int32)
        tu = t.astype(np.int64) if tti_unwrapped is None else np.asarray(tti_unwrapped, np.int64)
        sid = np.arange(n, dtype=np.int64) if snapshot_id is None else np.asarray(snapshot_id, np.int64)
        for name, a in (("repaired", rep), ("tti", t), ("tti_unwrapped", tu), ("snapshot_id", sid)):
            if a.shape[0] != n:
                raise ValueError(f"{name} must have {n} rows, got {a.shape[0]}")
        if n:
            rows = {"amplitude": amp, "phase": ph, "repaired": rep, "tti": t, "tti_unwrapped": tu}
            self._append_snapshots(loc_id, rows, sid, position_m, true_position_m)
        self._append_metrics(loc_id, else_values, info_values)
        x, y = (float(c) for c in position_m)
        self._loc_rows.append((loc_id, x, y, self._n, n, dumps(report or {})))
        self._seen.add(loc_id)
        self._n += n

    def _append_snapshots(
        self,
        loc_id: int,
        rows: dict[str, np.ndarray],
        sid: np.ndarray,
        position_m: tuple[float, float],
        true_position_m: tuple[float, float] | None,
    ) -> None:
        """Append one location's ``n`` snapshot rows: CSI, flags, TTIs, ids and its positions repeated."""
        n = sid.shape[0]
        for name, a in rows.items():
            self._append(self._ds[name], a)
        self._append(self._ds["snapshot_id"], sid)
        self._append(self._ds["location_id"], np.full(n, loc_id, np.int64))
        self._append(self._ds["position_m"], np.tile(np.asarray(position_m, np.float64), (n, 1)))
        if self._with_true:
            self._append(
                self._ds["true_position_m"], np.tile(np.asarray(true_position_m, np.float64), (n, 1))
            )

    def _append_metrics(
        self, loc_id: int, else_values: np.ndarray | None, info_values: np.ndarray | None
    ) -> None:
        """Append one location's ``else``/``info`` metric records (either may be None)."""
        for grp, vals, nf in (
            ("else", else_values, ELSE_RECORD_FLOATS),
            ("info", info_values, INFO_RECORD_FLOATS),
        ):
            if vals is None:
                continue
            v = np.asarray(vals, np.float32).reshape(-1, nf)
            if v.shape[0]:
                self._append(self._f[grp]["values"], v)
                self._append(self._f[grp]["location_id"], np.full(v.shape[0], loc_id, np.int64))

    def close(self) -> Path:
        """Write the location table, mark complete, flush, rename onto ``path``. Returns ``path``."""
        import h5py  # heavy: loaded when a file is written, not when the package is

        if self._f is None:
            return self.path
        self._flush()
        f = self._f
        g = f.create_group("locations")
        rows = self._loc_rows
        g["id"] = np.array([r[0] for r in rows], np.int64)
        g["position_m"] = np.array([[r[1], r[2]] for r in rows], np.float64).reshape(-1, 2)
        g["first"] = np.array([r[3] for r in rows], np.int64)
        g["count"] = np.array([r[4] for r in rows], np.int64)
        g.create_dataset("report", data=[r[5] for r in rows], dtype=h5py.string_dtype("utf-8"))
        self._commit()
        log.info("wrote %d snapshots of %d locations to %s", self._n, len(rows), self.path)
        return self.path


def _compression_options(compression: str | None) -> dict[str, Any]:
    """h5py ``create_dataset`` options of a compression name (gzip level 1 or lzf, with shuffle; or none)."""
    if compression == "gzip":
        return dict(compression="gzip", compression_opts=1, shuffle=True)
    if compression == "lzf":
        return dict(compression="lzf", shuffle=True)
    return {}


@dataclasses.dataclass(frozen=True)
class LocationTable:
    """The store's ``/locations`` group: id, position_m ``[L, 2]``, first row, count, report (dicts)."""

    id: np.ndarray
    position_m: np.ndarray
    first: np.ndarray
    count: np.ndarray
    report: list[dict[str, Any]]

    def __len__(self) -> int:
        return int(self.id.shape[0])


class RadioMapStore(Closeable):
    """An open store for reading. Use :meth:`open`, as a context manager."""

    def __init__(self, path: Path, f) -> None:
        self.path = path
        self._f = f

    @classmethod
    def open(cls, path: str | os.PathLike) -> RadioMapStore:
        """Open and check a store.

        Raises:
            FormatError: missing, not HDF5, another schema, incomplete, or datasets of the wrong shape.
        """
        import h5py  # heavy: loaded when a file is opened, not when the package is

        path = Path(path)
        if not path.exists():
            partial = partial_path(path)
            hint = (
                (f" (an unfinished {partial.name} is there: the conversion was interrupted; run it again)")
                if partial.exists()
                else ""
            )
            raise FormatError(f"{path}: no such radio map store{hint}")
        try:
            f = h5py.File(path, "r")
        except OSError as exc:
            raise FormatError(
                f"{path}: not a readable HDF5 file, truncated or of another kind ({exc})"
            ) from exc
        try:
            cls._check(path, f)
        except Exception:
            f.close()
            raise
        return cls(path, f)

    @staticmethod
    def _check(path: Path, f) -> None:
        schema = f.attrs.get("schema")
        if schema != SCHEMA:
            keys = sorted(f.keys())
            hint = (
                " (this looks like the published OpenCSI data.h5: use `opencsi import-release`)"
                if {"X", "y"} <= set(keys)
                else ""
            )
            raise FormatError(
                f"{path}: not an OpenCSI radio map store (schema {schema!r}, expected "
                f"{SCHEMA!r}; top-level keys {keys}){hint}"
            )
        if int(f.attrs.get("complete", 0)) != 1:
            raise FormatError(
                f"{path}: incomplete store (complete=0): the conversion did not finish; run it again"
            )
        need = ["amplitude", "phase", "repaired", *_SNAPSHOT_1D, "position_m", "locations"]
        missing = [k for k in need if k not in f]
        if missing:
            raise FormatError(f"{path}: missing datasets {missing}")
        n, s = f["amplitude"].shape[0], int(f.attrs["n_subcarriers"])
        for k in ("amplitude", "phase", "repaired"):
            if f[k].shape != (n, N_PORTS, s):
                raise FormatError(f"{path}: /{k} has shape {f[k].shape}, expected [{n}, {N_PORTS}, {s}]")
        for k in _SNAPSHOT_1D:
            if f[k].shape != (n,):
                raise FormatError(f"{path}: /{k} has shape {f[k].shape}, expected [{n}]")
        for k in ("position_m", "true_position_m"):
            if k in f and f[k].shape != (n, 2):
                raise FormatError(f"{path}: /{k} has shape {f[k].shape}, expected [{n}, 2]")
        check_finite(path, "locations/position_m", f["locations/position_m"][:])
        cnt = f["locations/count"][:]
        if int(cnt.sum()) != n:
            raise FormatError(
                f"{path}: /locations/count sums to {int(cnt.sum())}, but there are {n} snapshots"
            )

    # ---------------------------------------------------------------------------------------------- info
    def __len__(self) -> int:
        return int(self._f["amplitude"].shape[0])

    @property
    def n_subcarriers(self) -> int:
        return int(self._f.attrs["n_subcarriers"])

    @property
    def stage(self) -> str:
        return str(self._f.attrs.get("stage", "raw"))

    @property
    def has_true_position(self) -> bool:
        return "true_position_m" in self._f

    @property
    def provenance(self) -> dict[str, Any]:
        return json.loads(self._f.attrs.get("provenance", "{}"))

    def locations(self) -> LocationTable:
        g = self._f["locations"]
        reports = [json.loads(r.decode() if isinstance(r, bytes) else r) for r in g["report"][:]]
        return LocationTable(
            id=g["id"][:],
            position_m=g["position_m"][:],
            first=g["first"][:],
            count=g["count"][:],
            report=reports,
        )

    def column(self, name: str) -> np.ndarray:
        """A whole per-snapshot 1-D or 2-D column (``location_id``, ``position_m``, ``tti``, ...)."""
        if name in ("amplitude", "phase", "repaired"):
            raise ValueError(f"read /{name} in row ranges with read() or iter_chunks()")
        a = self._f[name][:]
        if name in ("position_m", "true_position_m"):
            check_finite(self.path, name, a)
        return a

    def metrics(self, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """(values float32 ``[M, 21 or 5]``, location_id int64 ``[M]``) of ``"else"`` or ``"info"``."""
        if kind not in ("else", "info"):
            raise ValueError(f"kind must be 'else' or 'info', got {kind!r}")
        g = self._f[kind]
        return g["values"][:], g["location_id"][:]

    # --------------------------------------------------------------------------------------------- rows
    def read(self, start: int = 0, stop: int | None = None) -> Snapshots:
        """Rows ``start:stop``."""
        f = self._f
        stop = len(self) if stop is None else min(stop, len(self))
        sl = slice(start, stop)
        try:
            return self._read(f, sl)
        except OSError as exc:  # a damaged chunk (bit rot, a file cut and patched): say where
            raise FormatError(
                f"{self.path}: cannot read snapshots {start}..{stop - 1} ({exc}); the file is "
                "damaged: convert or import it again"
            ) from exc

    def _read(self, f, sl: slice) -> Snapshots:
        def rows(name: str) -> np.ndarray:
            return read_rows(f[name], sl.start, sl.stop)

        out = Snapshots(
            amplitude=rows("amplitude"),
            phase=rows("phase"),
            repaired=rows("repaired").astype(bool),
            tti=rows("tti"),
            tti_unwrapped=rows("tti_unwrapped"),
            location_id=rows("location_id"),
            snapshot_id=rows("snapshot_id"),
            position_m=rows("position_m"),
            true_position_m=rows("true_position_m") if self.has_true_position else None,
        )
        # positions are checked at the door; the CSI may hold NaN (subcarriers a record did not fill),
        # which the preprocessing repairs or drops
        check_finite(self.path, "position_m", out.position_m, sl.start)
        if out.true_position_m is not None:
            check_finite(self.path, "true_position_m", out.true_position_m, sl.start)
        return out

    def location(self, loc_id: int) -> Snapshots:
        """All snapshots of one location."""
        t = self.locations()
        i = np.flatnonzero(t.id == loc_id)
        if i.shape[0] == 0:
            raise KeyError(f"{self.path}: no location {loc_id}")
        a = int(t.first[i[0]])
        return self.read(a, a + int(t.count[i[0]]))

    def iter_chunks(self, chunk_rows: int = 65536) -> Iterator[Snapshots]:
        """All rows in order, ``chunk_rows`` at a time (memory bounded by two chunks).

        The next chunk is read in a background thread while the caller works on this one (reading is
        decompression, which releases the GIL: see :mod:`opencsi.formats.h5chunks`).
        """
        if chunk_rows <= 0:
            raise ValueError(f"chunk_rows must be positive, got {chunk_rows}")
        n = len(self)
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="store-prefetch") as ahead:
            nxt = ahead.submit(self.read, 0, chunk_rows) if n else None
            for a in range(0, n, chunk_rows):
                cur = nxt.result()
                b = a + chunk_rows
                nxt = ahead.submit(self.read, b, b + chunk_rows) if b < n else None
                yield cur

    def _close(self) -> None:
        self._f.close()
