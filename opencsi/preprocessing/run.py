"""The store driver: the pipeline over an HDF5 store in chunks, written to a features file
(:func:`preprocess_store`)."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

from opencsi._version import code_version
from opencsi.errors import FormatError
from opencsi.preprocessing.batch import OUT_POINTS
from opencsi.preprocessing.pipeline import DropReport, run_batch, to_features
from opencsi.preprocessing.steps import PAPER, PipelineConfig

if TYPE_CHECKING:
    from opencsi.formats.features import FeaturesWriter
    from opencsi.formats.store import RadioMapStore, Snapshots

#: measurements per batch inside a chunk read from disk: small enough for the passes to stay in cache
BATCH_ROWS = 512


def preprocess_store(
    store_path: str | os.PathLike,
    out: str | os.PathLike,
    cfg: PipelineConfig = PAPER,
    *,
    chunk_rows: int = 4096,
    hash_source: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> DropReport:
    """Run the pipeline over a store in chunks and write ``features.h5`` (crash-safe). Returns the report.

    Raises:
        FormatError: the store is unreadable, or the result does not have 39 points per port (the
            configuration and the store's subcarrier count do not fit).
    """
    # the stores and threadpoolctl load when a store is processed: the CLI's parser imports this package
    # (its step names) on every command
    from threadpoolctl import threadpool_limits

    from opencsi.formats._io import sha256_file
    from opencsi.formats.features import FeaturesWriter
    from opencsi.formats.store import RadioMapStore

    store_path = Path(store_path)
    report = DropReport()
    with (
        RadioMapStore.open(store_path) as s,
        ThreadPoolExecutor(1, thread_name_prefix="sha256") as bg,
        threadpool_limits(1, user_api="blas"),  # the fused path's small products; the cores inflate chunks
    ):
        # the source's hash (seconds for a paper-size map) is computed while the pipeline runs
        source_sha = bg.submit(sha256_file, store_path) if hash_source else None
        prov = _provenance(store_path, s, cfg)
        with FeaturesWriter(out, provenance=prov, with_true_position=s.has_true_position) as w:
            done = 0
            for c in s.iter_chunks(chunk_rows):
                _write_chunk(c, cfg, report, w, store_path, s.n_subcarriers)
                done += len(c)
                if progress is not None:
                    progress(done, len(s))
            prov["drop_report"] = report.as_dict()
            prov["source_sha256"] = source_sha.result() if source_sha is not None else None
            w.set_provenance(prov)
    return report


def _provenance(store_path: Path, s: RadioMapStore, cfg: PipelineConfig) -> dict[str, Any]:
    """What a features file records of its source and pipeline (the hash and drop report come later)."""
    return {
        "tool": "opencsi preprocess",
        "code_version": code_version(),
        "source": str(store_path.resolve()),
        "source_sha256": None,
        "pipeline": cfg.as_dict(),
        "store_provenance": s.provenance,
        "seed": s.provenance.get("seed"),
        "config": s.provenance.get("config"),
    }


def _write_chunk(
    c: Snapshots,
    cfg: PipelineConfig,
    report: DropReport,
    w: FeaturesWriter,
    store_path: Path,
    n_subcarriers: int,
) -> None:
    """Run the pipeline over one chunk read from the store, in cache-sized batches, and append the rows."""
    for a in range(0, len(c), BATCH_ROWS):  # cache-sized batches of the chunk read
        sl = slice(a, a + BATCH_ROWS)
        b = run_batch(c.amplitude[sl], c.phase[sl], cfg, copy=False)
        report.add(min(BATCH_ROWS, len(c) - a), b, cfg)
        if len(b) and b.n_points != OUT_POINTS:
            raise FormatError(
                f"{store_path}: the pipeline leaves {b.n_points} points per port, the features "
                f"file needs {OUT_POINTS} (store has {n_subcarriers} subcarriers; the paper's "
                "steps need 400, or 1200 with every_third)"
            )
        r = b.rows + a
        w.append(
            to_features(b),
            c.position_m[r],
            c.location_id[r],
            c.snapshot_id[r],
            None if c.true_position_m is None else c.true_position_m[r],
        )
