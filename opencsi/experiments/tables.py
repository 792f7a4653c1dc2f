"""Results as data: the tidy per-location error table every benchmark and experiment writes.

One row per (run, test location): ``map, split, split_name, split_hash, disposition, seed, method,
location_id, x_m, y_m, pred_x_m, pred_y_m, error_m, unit``. ``error_m`` is the mean over the location's
test snapshots of the per-snapshot error (the board's per-location error before averaging over seeds);
``unit`` is the resampling unit of :func:`opencsi.core.stats.units_for`. Any median of a board is a
``groupby`` away (docs/methods.md, "Statistics")::

    e = pandas.read_csv("errors.csv")
    per_loc = e.groupby(["map", "split", "method", "split_name", "location_id"]).error_m.mean()
    per_loc.groupby(["map", "split", "method"]).median()
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core import stats
from opencsi.core.atomic import atomic_open, atomic_path
from opencsi.experiments.verdict import unit_kind

log = logging.getLogger(__name__)

ERRORS_COLUMNS = [
    "map",
    "split",
    "split_name",
    "split_hash",
    "disposition",
    "seed",
    "method",
    "location_id",
    "x_m",
    "y_m",
    "pred_x_m",
    "pred_y_m",
    "error_m",
    "unit",
]


def error_rows(results: list[dict[str, Any]], map_name: str | None = None) -> list[dict[str, Any]]:
    """The rows of :data:`ERRORS_COLUMNS` for ``results`` (a benchmark's: ``split`` is the benchmark's
    split label; an experiment's: ``experiment:group``)."""
    out = []
    for r in results:
        t = r["test"]
        n = len(t["location_id"])
        true = np.asarray(t.get("true_m") or np.full((n, 2), np.nan), dtype=np.float64).reshape(-1, 2)
        pred = np.asarray(t.get("pred_mean_m") or np.full((n, 2), np.nan), dtype=np.float64).reshape(-1, 2)
        kind = unit_kind(str(r.get("experiment", "")), true)
        units = stats.units_for(kind, true, [r["split"]] * n)
        label = r.get("benchmark_split") or f"{r.get('experiment')}:{r.get('group')}"
        for i in range(n):
            out.append(
                {
                    "map": r.get("map") or map_name or "",
                    "split": label,
                    "split_name": r["split"],
                    "split_hash": r.get("split_hash", ""),
                    "disposition": int(r.get("disposition") or 0),
                    "seed": int(r["seed"]),
                    "method": r["method"],
                    "location_id": int(t["location_id"][i]),
                    "x_m": float(true[i, 0]),
                    "y_m": float(true[i, 1]),
                    "pred_x_m": float(pred[i, 0]),
                    "pred_y_m": float(pred[i, 1]),
                    "error_m": float(t["error_m"][i]),
                    "unit": str(units[i]),
                }
            )
    return out


def write_errors(results: list[dict[str, Any]], out_dir: str | Path, map_name: str | None = None) -> Path:
    """``out_dir/errors.csv`` (and ``errors.parquet`` when pyarrow is installed); returns the CSV."""
    out = Path(out_dir)
    rows = error_rows(results, map_name)
    path = out / "errors.csv"
    with atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=ERRORS_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return path
    table = pa.Table.from_pylist(rows) if rows else pa.table({c: [] for c in ERRORS_COLUMNS})
    with atomic_path(out / "errors.parquet") as tmp:
        pq.write_table(table, tmp)
    return path


def read_errors(path: str | Path) -> list[dict[str, Any]]:
    """Rows of an ``errors.csv`` with numbers parsed (no pandas needed)."""
    from opencsi.errors import FormatError

    p = Path(path)
    try:
        with open(p, newline="") as f:
            rows = list(csv.DictReader(f))
    except FileNotFoundError:
        raise FormatError(f"{p}: no such file (a board written before errors.csv existed?)") from None
    missing = [c for c in ERRORS_COLUMNS if rows and c not in rows[0]]
    if missing:
        raise FormatError(f"{p}: not an errors table (missing columns {', '.join(missing)})")
    for i, r in enumerate(rows):
        try:
            for k in ("x_m", "y_m", "pred_x_m", "pred_y_m", "error_m"):
                r[k] = float(r[k])
            for k in ("disposition", "seed", "location_id"):
                r[k] = int(r[k])
        except ValueError as exc:
            raise FormatError(f"{p}: row {i + 2}: {exc}") from None
    return rows
