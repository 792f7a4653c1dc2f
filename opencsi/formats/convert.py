"""Radio map folder (srsLTE files) -> HDF5 store, one location at a time (memory bounded by one stop)."""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from opencsi._version import code_version
from opencsi.errors import FormatError
from opencsi.formats._io import sha256_file
from opencsi.formats.radiomap import RadioMapFolder
from opencsi.formats.srsfiles import MAX_REPAIR_FRACTION, assemble_csi, parse_ce, parse_else, parse_info
from opencsi.formats.store import StoreWriter

log = logging.getLogger(__name__)

#: manifest keys that may map '<id>' to a true position [x_m, y_m, ...] (twin only)
TRUE_POSITION_KEYS = ("true_position_m", "true_positions_m", "true_poses")


@dataclasses.dataclass
class ConvertSummary:
    """Totals of a conversion and the locations that lost data."""

    out: Path
    n_subcarriers: int = 0
    n_locations: int = 0
    n_snapshots: int = 0
    n_bytes: int = 0
    n_gap_bytes: int = 0
    n_flagged_records: int = 0
    n_repaired_measurements: int = 0
    n_dropped_measurements: int = 0
    #: ce bytes after the last whole float (a file cut inside a record)
    n_trailing_bytes: int = 0
    #: ce records found again off the 4-byte grid after an insertion (not lost: reported)
    n_resynced_records: int = 0
    #: ce records dropped by the options: an SC_ID beyond ``n_subcarriers`` (``--n-subcarriers``)
    n_out_of_range_records: int = 0
    #: ce records whose (TTI, SC_ID) was seen before in the file (the first is kept)
    n_duplicate_records: int = 0
    #: else/info bytes no record covers (torn, garbage, cut), both kinds together
    n_side_gap_bytes: int = 0
    empty_locations: list[int] = dataclasses.field(default_factory=list)
    lossy_locations: list[int] = dataclasses.field(default_factory=list)
    #: locations whose else.txt / info.txt holds no valid record (empty, zeros, garbage) while their
    #: ce.txt has measurements: ``"<id>: else"``
    empty_side_files: list[str] = dataclasses.field(default_factory=list)
    #: the cell info.txt names: (PCI, NOF_PRB, NOF_PORTS) of the first location with a valid record
    cell: tuple[int, int, int] | None = None

    @property
    def lossy(self) -> bool:
        """Whether anything was lost: what ``opencsi convert --strict`` fails on (skipped or trailing
        bytes of any file, dropped measurements, records dropped by the options, a location without a
        measurement, an else/info file without a valid record)."""
        return bool(
            self.n_gap_bytes
            or self.n_trailing_bytes
            or self.n_dropped_measurements
            or self.n_out_of_range_records
            or self.n_side_gap_bytes
            or self.empty_locations
            or self.empty_side_files
        )

    def lines(self) -> list[str]:
        s = [
            f"{self.out}: {self.n_snapshots} snapshots of {self.n_locations} locations "
            f"from {self.n_bytes / 1e6:.1f} MB of ce.txt"
        ]
        if self.cell is not None:
            pci, prb, ports = self.cell
            what = {4 * prb: "pilot positions, 4 per PRB", 12 * prb: "every subcarrier, 12 per PRB"}.get(
                self.n_subcarriers, f"neither 4 nor 12 per PRB: {4 * prb} or {12 * prb} expected"
            )
            s.append(
                f"  cell: PCI {pci}, {prb} PRB, {ports} port(s); {self.n_subcarriers} subcarriers ({what})"
                + (f"; ports {ports}..3 are not sent and read zero" if ports < 4 else "")
            )
        if self.n_gap_bytes:
            s.append(
                f"  torn or unreadable: {self.n_gap_bytes} bytes skipped (per location: /locations/report)"
            )
        if self.n_flagged_records:
            s.append(f"  records with NaN/inf values: {self.n_flagged_records}")
        if self.n_repaired_measurements:
            s.append(f"  measurements repaired by interpolation: {self.n_repaired_measurements}")
        if self.n_trailing_bytes:
            s.append(f"  cut inside a record: {self.n_trailing_bytes} bytes after the last whole float")
        if self.n_resynced_records:
            s.append(f"  records found again off the 4-byte grid: {self.n_resynced_records}")
        if self.n_out_of_range_records:
            s.append(
                f"  records dropped: SC_ID beyond the {self.n_subcarriers} subcarriers asked for "
                f"(--n-subcarriers): {self.n_out_of_range_records}"
            )
        if self.n_duplicate_records:
            s.append(f"  duplicate records (same TTI and SC_ID; the first kept): {self.n_duplicate_records}")
        if self.n_dropped_measurements:
            s.append(f"  measurements dropped (too incomplete to repair): {self.n_dropped_measurements}")
        if self.n_side_gap_bytes:
            s.append(f"  else/info files: {self.n_side_gap_bytes} torn or unreadable bytes skipped")
        if self.empty_side_files:
            s.append(
                f"  else/info files without a valid record: {len(self.empty_side_files)} "
                f"({_abbrev(self.empty_side_files)})"
            )
        if self.lossy_locations:
            s.append(
                f"  locations that lost data: {len(self.lossy_locations)} "
                f"(ids {_abbrev(self.lossy_locations)})"
            )
        if self.empty_locations:
            s.append(
                f"  locations with no measurement at all: {len(self.empty_locations)} "
                f"(ids {_abbrev(self.empty_locations)})"
            )
        return s


def _abbrev(ids: list[int], n: int = 10) -> str:
    return ", ".join(map(str, ids[:n])) + (", ..." if len(ids) > n else "")


def _true_positions(manifest: dict[str, Any]) -> dict[int, tuple[float, float]] | None:
    """True stop positions (m) from the manifest, or None where the map has none (a real floor).

    The survey (opencsi.acquisition.survey) logs each stop under ``stops`` -> ``"<id>"`` with
    ``true_position_cm`` where the world knows it; ``true_position_m`` / ``true_positions_m`` /
    ``true_poses`` = ``{"<id>": [x_m, y_m, ...]}`` are accepted too.
    """
    try:
        stops = manifest.get("stops")
        if isinstance(stops, dict) and stops:
            got = {int(i): v.get("true_position_cm") for i, v in stops.items() if isinstance(v, dict)}
            if got and all(p is not None for p in got.values()):
                return {i: (float(p[0]) / 100.0, float(p[1]) / 100.0) for i, p in got.items()}
        for k in TRUE_POSITION_KEYS:
            v = manifest.get(k)
            if isinstance(v, dict) and v:
                return {int(i): (float(p[0]), float(p[1])) for i, p in v.items()}
    except (TypeError, ValueError, IndexError, AttributeError) as exc:
        raise FormatError(
            f"manifest.json: true positions are not of the form '<id>' -> [x, y] ({exc})"
        ) from exc
    return None


def _cell(rm: RadioMapFolder, locs) -> tuple[int, int, int] | None:
    """(PCI, NOF_PRB, NOF_PORTS) from the first info.txt with a valid record (any LTE bandwidth: a
    recording holds 4 x NOF_PRB pilot positions or 12 x NOF_PRB subcarriers, not only 20 MHz's 400/1200)."""
    for i in locs:
        info = parse_info(rm.paths(i).info)
        if len(info):
            pci, prb, ports = (int(v) for v in info.values[0, :3])
            return pci, prb, ports
    return None


def _checked_locations(rm: RadioMapFolder, map_dir: str | os.PathLike) -> tuple[dict, dict, dict | None]:
    """The folder's locations, manifest and true positions, checked to be non-empty and complete."""
    locs = rm.locations()
    if not locs:
        raise FormatError(f"{map_dir}: empty radio map (no location in locations.json); nothing to convert")
    manifest = rm.manifest()
    truth = _true_positions(manifest)
    if truth is not None:
        lacking = sorted(set(locs) - set(truth))
        if lacking:
            raise FormatError(f"{map_dir}/manifest.json: true positions lack location ids {_abbrev(lacking)}")
    return locs, manifest, truth


def _provenance(
    map_dir: str | os.PathLike, manifest: dict[str, Any], max_repair_fraction: float, sources: dict[str, str]
) -> dict[str, Any]:
    """The store's provenance: tool, code version, source folder, its manifest, config and seed."""
    return {
        "tool": "opencsi convert",
        "code_version": code_version(),
        "source": str(Path(map_dir).resolve()),
        "manifest": manifest,
        "config": manifest.get("config"),
        "seed": manifest.get("seed"),
        "max_repair_fraction": max_repair_fraction,
        "source_sha256": sources,
    }


def _infer_n_subcarriers(
    rm: RadioMapFolder, locs: dict, map_dir: str | os.PathLike, max_repair_fraction: float
) -> int:
    """Subcarriers of the first location whose ce file holds a record (one file parsed only)."""
    for i in locs:
        rec = parse_ce(rm.paths(i).ce)
        if len(rec):
            m0 = assemble_csi(rec, None, max_repair_fraction=max_repair_fraction)
            return m0.report.n_subcarriers
    raise FormatError(
        f"{map_dir}: no ce file holds a single valid record (all "
        f"{len(locs)} locations); are these ce.txt files of the modified srsLTE?"
    )


def _tally(summary: ConvertSummary, i: int, rec: Any, m: Any, el: Any, info: Any) -> None:
    """Add one location's counts to the summary and mark it empty or lossy."""
    summary.n_locations += 1
    summary.n_snapshots += len(m)
    summary.n_bytes += rec.report.n_bytes
    summary.n_gap_bytes += rec.report.n_gap_bytes
    summary.n_flagged_records += rec.report.n_flagged
    summary.n_repaired_measurements += m.report.n_repaired
    summary.n_dropped_measurements += m.report.n_dropped_incomplete
    summary.n_trailing_bytes += rec.report.trailing_bytes
    summary.n_resynced_records += rec.report.n_resynced
    summary.n_out_of_range_records += m.report.n_out_of_range
    summary.n_duplicate_records += m.report.n_duplicates
    side_gaps = el.report.n_gap_bytes + el.report.trailing_bytes
    side_gaps += info.report.n_gap_bytes + info.report.trailing_bytes
    summary.n_side_gap_bytes += side_gaps
    if len(m):
        pairs = (("else", el), ("info", info))
        summary.empty_side_files += [f"{i}: {k}" for k, r in pairs if not len(r)]
    if len(m) == 0:
        summary.empty_locations.append(i)
        log.warning("location %d: no measurement (%s)", i, rec.report)
    elif (
        rec.report.n_gap_bytes
        or rec.report.trailing_bytes
        or m.report.n_dropped_incomplete
        or m.report.n_out_of_range
        or side_gaps
        or not len(el)
        or not len(info)
    ):
        summary.lossy_locations.append(i)


def _convert_location(
    writer: StoreWriter,
    rm: RadioMapFolder,
    i: int,
    xy_cm: tuple[float, float],
    n_subcarriers: int,
    max_repair_fraction: float,
    truth: dict | None,
    hash_sources: bool,
    sources: dict[str, str],
    summary: ConvertSummary,
) -> None:
    """Parse one location's three files, add it to the store, hash its sources and tally it."""
    x_cm, y_cm = xy_cm
    p = rm.paths(i)
    rec = parse_ce(p.ce)
    m = assemble_csi(rec, n_subcarriers, max_repair_fraction=max_repair_fraction)
    el = parse_else(p.else_)
    info = parse_info(p.info)
    report = {
        "ce": rec.report.summary(),
        "assemble": m.report.summary(),
        "else": el.report.summary(),
        "info": info.report.summary(),
    }
    writer.add_location(
        i,
        (x_cm / 100.0, y_cm / 100.0),
        m.amplitude,
        m.phase,
        repaired=m.repaired,
        tti=m.tti,
        tti_unwrapped=m.tti_unwrapped,
        else_values=el.values,
        info_values=info.values,
        true_position_m=None if truth is None else truth[i],
        report=report,
    )
    if hash_sources:
        for kind, path in p.as_dict().items():
            sources[f"{kind}/{path.name}"] = sha256_file(path)
    _tally(summary, i, rec, m, el, info)


def convert_folder(
    map_dir: str | os.PathLike,
    out: str | os.PathLike,
    *,
    n_subcarriers: int | None = None,
    max_repair_fraction: float = MAX_REPAIR_FRACTION,
    compression: str | None = "gzip",
    hash_sources: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> ConvertSummary:
    """Convert a radio map folder into one store (see :mod:`opencsi.formats.store`).

    Args:
        map_dir: the folder (``ce/``, ``else/``, ``info/``, ``locations.json``).
        out: target ``.h5``; written under a temporary name and renamed at the end.
        n_subcarriers: ``None`` infers it from the first location that has records.
        max_repair_fraction: passed to :func:`~opencsi.formats.srsfiles.assemble_csi`.
        compression: ``"gzip"``, ``"lzf"`` or ``None``.
        hash_sources: record the SHA-256 of every source file in the provenance.
        progress: called with (locations done, locations in all).

    Raises:
        FormatError: the folder is not a radio map, is empty, or no location holds a measurement.
    """
    rm = RadioMapFolder.open(map_dir)
    locs, manifest, truth = _checked_locations(rm, map_dir)
    summary = ConvertSummary(out=Path(out), n_subcarriers=n_subcarriers or 0)
    sources: dict[str, str] = {}
    provenance = _provenance(map_dir, manifest, max_repair_fraction, sources)
    if n_subcarriers is None:
        n_subcarriers = _infer_n_subcarriers(rm, locs, map_dir, max_repair_fraction)
    summary.n_subcarriers = int(n_subcarriers)
    summary.cell = _cell(rm, locs)
    writer = StoreWriter(
        out,
        n_subcarriers=n_subcarriers,
        provenance=provenance,
        with_true_position=truth is not None,
        stage="raw",
        compression=compression,
    )
    job = (n_subcarriers, max_repair_fraction, truth, hash_sources, sources, summary)
    try:
        for k, (i, xy_cm) in enumerate(locs.items()):
            _convert_location(writer, rm, i, xy_cm, *job)
            if progress is not None:
                progress(k + 1, len(locs))
        provenance["summary"] = {k: v for k, v in dataclasses.asdict(summary).items() if k != "out"}
        writer.set_provenance(provenance)
    except BaseException:
        writer.abort()
        raise
    writer.close()
    if summary.n_snapshots == 0:
        Path(out).unlink(missing_ok=True)
        raise FormatError(f"{map_dir}: no location holds a valid measurement; nothing written")
    return summary


def measurement_count(store_path: str | os.PathLike) -> int:
    """Snapshots in a store (small helper for scripts)."""
    from opencsi.formats.store import RadioMapStore

    with RadioMapStore.open(store_path) as s:
        return len(s)


__all__ = ["ConvertSummary", "convert_folder", "measurement_count"]
