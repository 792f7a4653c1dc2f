"""The parallel chunk reader gives h5py's arrays byte for byte, and falls back to h5py where it must."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from opencsi.formats import h5chunks
from opencsi.formats.h5chunks import append_rows, read_rows

RANGES = [(0, 300), (0, 64), (5, 70), (63, 65), (64, 128), (100, 299), (250, 10_000), (299, 300), (7, 7)]


def _file(tmp_path, **kw):
    rng = np.random.default_rng(0)
    path = tmp_path / "a.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("f4", data=rng.normal(size=(300, 4, 7)).astype("<f4"), chunks=(64, 4, 7), **kw)
        f.create_dataset("i8", data=rng.integers(-(2**40), 2**40, 300), chunks=(32,), **kw)
        f.create_dataset("u1", data=rng.integers(0, 2, (300, 4, 7)).astype("u1"), chunks=(64, 4, 7), **kw)
        f.create_dataset("f8", data=rng.normal(size=(300, 2)), chunks=(50, 2), **kw)
    return path


@pytest.mark.parametrize(
    "filters",
    [
        dict(compression="gzip", compression_opts=1, shuffle=True),
        dict(compression="gzip", compression_opts=6),
        dict(),
        dict(compression="lzf", shuffle=True),
        dict(shuffle=True),
    ],
    ids=["gzip+shuffle", "gzip", "none", "lzf (h5py reads it)", "shuffle only (h5py reads it)"],
)
def test_every_row_range_equals_what_h5py_reads(tmp_path, filters):
    with h5py.File(_file(tmp_path, **filters), "r") as f:
        for name in f:
            for a, b in RANGES:
                got, want = read_rows(f[name], a, b), f[name][a:b]
                assert got.dtype == want.dtype and got.shape == want.shape, (name, a, b)
                assert got.tobytes() == want.tobytes(), (name, a, b)


def test_the_fast_path_is_taken_for_our_filters_and_not_for_others(tmp_path):
    with h5py.File(_file(tmp_path, compression="gzip", shuffle=True), "r") as f:
        assert h5chunks._plan(f["f4"]) == (True, True, 4)  # h5py's default gzip level
    with h5py.File(_file(tmp_path, compression="lzf"), "r") as f:
        assert h5chunks._plan(f["f4"]) is None
    with h5py.File(tmp_path / "b.h5", "w") as f:  # chunks that split an inner axis
        f.create_dataset("x", data=np.zeros((100, 8), "<f4"), chunks=(10, 4), compression="gzip")
        assert h5chunks._plan(f["x"]) is None
        assert read_rows(f["x"], 3, 17).shape == (14, 8)


def test_chunks_never_written_read_as_the_fill_value(tmp_path):
    with h5py.File(tmp_path / "c.h5", "w") as f:
        ds = f.create_dataset(
            "x", shape=(256, 3), dtype="<f4", chunks=(64, 3), compression="gzip", shuffle=True, fillvalue=-1.5
        )
        ds[64:128] = 2.0
        np.testing.assert_array_equal(read_rows(ds, 0, 256), ds[:])
        assert read_rows(ds, 0, 10).tolist() == [[-1.5] * 3] * 10


def test_a_chunk_that_will_not_inflate_raises_oserror_naming_its_first_row(tmp_path):
    path = _file(tmp_path, compression="gzip", shuffle=True)
    with h5py.File(path, "r") as f:
        info = f["f4"].id.get_chunk_info(2)  # rows 128..191
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + 4)
        fh.write(b"\xff" * 64)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(read_rows(f["f4"], 0, 128), f["f4"][0:128])
        with pytest.raises(OSError, match="chunk at row 128"):
            read_rows(f["f4"], 100, 200)


@pytest.mark.parametrize(
    "filters",
    [
        dict(compression="gzip", compression_opts=1, shuffle=True),
        dict(compression="gzip", compression_opts=4),
        dict(),
        dict(compression="lzf", shuffle=True),
    ],
    ids=["gzip+shuffle", "gzip", "none", "lzf (h5py writes it)"],
)
def test_appended_rows_read_back_the_same_through_h5py(tmp_path, filters):
    rng = np.random.default_rng(1)
    parts = [rng.normal(size=(k, 4, 7)).astype("<f4") for k in (128, 64, 5, 59, 200, 1)]  # on and off chunks
    path = tmp_path / "w.h5"
    with h5py.File(path, "w") as f:
        ds = f.create_dataset(
            "x", shape=(0, 4, 7), maxshape=(None, 4, 7), dtype="<f4", chunks=(64, 4, 7), **filters
        )
        for p in parts:
            append_rows(ds, p)
    want = np.concatenate(parts)
    with h5py.File(path, "r") as f:
        assert f["x"].shape == want.shape
        assert f["x"][:].tobytes() == want.tobytes()  # h5py's own reader, through HDF5's filters
        assert read_rows(f["x"], 0, len(want)).tobytes() == want.tobytes()


def test_a_writer_flushes_whole_chunks_and_keeps_the_rest_queued(tmp_path):
    from opencsi.formats.features import FeaturesWriter, read_features

    rng = np.random.default_rng(2)
    w = FeaturesWriter(tmp_path / "f.h5", provenance={"k": 1})
    w._buffer_bytes = 200_000  # flush often
    feats = rng.normal(size=(5000, 2, 39, 4)).astype("<f4")
    for a in range(0, 5000, 333):
        b = min(a + 333, 5000)
        w.append(feats[a:b], np.zeros((b - a, 2)), np.arange(a, b) // 50, np.arange(a, b))
        chunk = w._ds["features"].chunks[0]
        assert w._ds["features"].shape[0] % chunk == 0  # every intermediate write ends on a chunk
    w.close()
    f = read_features(tmp_path / "f.h5")
    assert f.features.tobytes() == feats.tobytes()
    np.testing.assert_array_equal(f.location_id, np.arange(5000) // 50)


def test_a_forked_child_reads_with_a_pool_of_its_own(tmp_path):
    import multiprocessing as mp

    path = _file(tmp_path, compression="gzip", shuffle=True)
    with h5py.File(path, "r") as f:
        want = read_rows(f["f4"], 0, 300).tobytes()  # the parent's pool now exists
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_read_in_child, args=(str(path), q))
    p.start()
    p.join(timeout=30)
    if p.is_alive():
        p.kill()
    assert p.exitcode == 0, "the child hung or failed (a pool without threads after fork)"
    assert q.get(timeout=5) == want


def _read_in_child(path: str, q) -> None:
    with h5py.File(path, "r") as f:
        q.put(read_rows(f["f4"], 0, 300).tobytes())
