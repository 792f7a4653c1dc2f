"""Benchmark: what the NaN/inf check at the door costs a features load.

A features file of ``--rows`` random rows (gzip + shuffle, as ``opencsi preprocess`` writes) is loaded
with :func:`opencsi.formats.features.read_features`, alternately with the check (the decoding threads
test each chunk's most significant byte plane; ``opencsi.formats.h5chunks.read_rows_checked``) and
without it (the same reader with the check switched off), ``--repeats`` times each. Prints the medians
and their ratio, which should stay under 1.02; on a shared machine compare the ratio, not the times.

    python -m tests.benchmarks.bench_finite_check [--rows 60000] [--repeats 9]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from opencsi.formats import features as F
    from opencsi.formats import h5chunks as H
    from opencsi.formats.features import read_features, write_features

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=60_000)
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    n = args.rows // 20 * 20
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "features.h5"
        write_features(
            path,
            rng.normal(size=(n, 2, 39, 4)).astype(np.float32),
            rng.uniform(0, 5, size=(n, 2)),
            np.repeat(np.arange(n // 20), 20).astype(np.int64),
            np.tile(np.arange(20), n // 20).astype(np.int64),
            provenance={},
        )
        check, rows = F.check_finite, H.read_rows_checked

        def load(on: bool) -> float:
            F.check_finite = check if on else (lambda *a, **k: None)
            H.read_rows_checked = rows if on else (lambda ds, a, b, finite=True: rows(ds, a, b, finite=False))
            t0 = time.perf_counter()
            read_features(path)
            return time.perf_counter() - t0

        try:
            times: dict[bool, list[float]] = {True: [], False: []}
            for _ in range(args.repeats):
                for on in (False, True):
                    times[on].append(load(on))
        finally:
            F.check_finite, H.read_rows_checked = check, rows
        on, off = statistics.median(times[True]), statistics.median(times[False])
        print(
            f"features load, {n} rows ({path.stat().st_size / 1e6:.0f} MB): median {off * 1e3:.1f} ms "
            f"unchecked, {on * 1e3:.1f} ms checked; checked/unchecked = {on / off:.3f} (budget 1.02)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
