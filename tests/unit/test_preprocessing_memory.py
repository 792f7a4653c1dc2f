"""Memory is bounded by the chunk size, not the map size: doubling the map leaves the peak unchanged.

Peaks are of the allocations tracemalloc sees (numpy arrays, Python objects); each function runs once
untraced first, so that module imports and caches do not count.
"""

from __future__ import annotations

import tracemalloc

import numpy as np

from opencsi.formats.release import import_release, store_chunks, write_release
from opencsi.formats.store import StoreWriter
from opencsi.preprocessing import preprocess_store
from tests.unit.test_preprocessing import raw_csi


def _peak(fn) -> int:
    fn()
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def _raw_store(path, n_loc: int) -> int:
    a, p = raw_csi(100, seed=1)
    with StoreWriter(path, n_subcarriers=400, provenance={}, compression=None, buffer_bytes=1 << 20) as w:
        for i in range(n_loc):
            w.add_location(i, (i * 0.01, 0.5), a, p)
    return n_loc * a.nbytes * 2


def test_preprocessing_twice_the_map_needs_no_more_memory(tmp_path):
    # fixed costs beside the chunk: the chunk read ahead while this one is processed, and the features
    # writer's queue of at most two feature chunks (2.6 MB) written whole; both maps are past the point
    # where that queue first fills (about 2000 snapshots), so what is left to grow is the map's share
    peaks = {}
    for n_loc in (40, 80):  # 4000 and 8000 snapshots: 51.2 and 102.4 MB of CSI
        _raw_store(tmp_path / f"m{n_loc}.h5", n_loc)
        peaks[n_loc] = _peak(
            lambda n=n_loc: preprocess_store(
                tmp_path / f"m{n}.h5", tmp_path / f"f{n}.h5", chunk_rows=128, hash_source=False
            )
        )
    assert peaks[80] < 1.2 * peaks[40] + 1e6, peaks
    assert peaks[80] < 0.25 * 102.4e6, peaks


def test_importing_twice_the_release_file_needs_no_more_memory(tmp_path):
    rng = np.random.default_rng(0)
    peaks = {}
    for n_loc in (40, 80):
        with StoreWriter(
            tmp_path / f"s{n_loc}.h5", n_subcarriers=39, provenance={}, stage="preprocessed", compression=None
        ) as w:
            for i in range(n_loc):
                w.add_location(
                    i, (i * 0.01, 0.5), rng.uniform(0.1, 1, (50, 4, 39)), rng.normal(size=(50, 4, 39))
                )
        write_release(tmp_path / f"d{n_loc}.h5", store_chunks(tmp_path / f"s{n_loc}.h5", 200))
        peaks[n_loc] = _peak(
            lambda n=n_loc: import_release(
                tmp_path / f"d{n}.h5",
                tmp_path / f"m{n}.h5",
                chunk_snapshots=100,
                compression=None,
                hash_source=False,
                buffer_bytes=1 << 20,
            )
        )
    assert peaks[80] < 1.2 * peaks[40] + 1e6, peaks
