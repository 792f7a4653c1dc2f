"""Benchmark: ce.txt parsing speed, clean and with 1 % torn records, beside its two anchors.

Anchors measured in the same run on the same buffer: an in-memory copy (the physical limit) and the
original cleaner's documented algorithm (keep a record when the previous 123.0 is exactly 10 floats
back) as a per-float Python loop, timed on a small slice. Figures are medians of ``--repeats`` runs;
on a shared machine compare the ratios, not the absolute rates.

    python -m tests.benchmarks.bench_srsfiles [--subframes 5000] [--repeats 7]
"""

from __future__ import annotations

import argparse
import statistics
import struct
import time

import numpy as np

from opencsi.formats.srsfiles import CE_RECORD_FLOATS, encode_ce, parse_ce


def make_clean(n_subframes: int, n_sc: int = 400, seed: int = 0) -> bytes:
    """A ce.txt of ``n_subframes`` x ``n_sc`` records with random CSI, TTIs counting from 0 (so TTI 123
    and SC_ID 123 occur, as in real files)."""
    rng = np.random.default_rng(seed)
    csi = rng.normal(size=(n_subframes, 4, n_sc)) + 1j * rng.normal(size=(n_subframes, 4, n_sc))
    return encode_ce(np.arange(n_subframes), csi.astype(np.complex64))


def tear(buf: bytes, fraction: float = 0.01, seed: int = 1) -> bytes:
    """Tear ``fraction`` of the records: each loses a random 1..10-float tail (its head stays, like a
    PHY thread's buffer that ended mid-record), 4-byte aligned."""
    rng = np.random.default_rng(seed)
    w = np.frombuffer(buf, "<u4")
    n_rec = w.shape[0] // CE_RECORD_FLOATS
    torn = rng.choice(n_rec, int(round(fraction * n_rec)), replace=False)
    keep = np.ones(w.shape[0], bool)
    cut = rng.integers(1, CE_RECORD_FLOATS, torn.shape[0])
    for r, c in zip(torn, cut, strict=True):
        keep[r * CE_RECORD_FLOATS + CE_RECORD_FLOATS - c : (r + 1) * CE_RECORD_FLOATS] = False
    return w[keep].tobytes()


def original_cleaner_loop(buf: bytes) -> list[tuple[float, ...]]:
    """The original cleaning script's rule, one float at a time in Python."""
    out = []
    window: list[float] = []
    last_stop = -1
    for i, (v,) in enumerate(struct.iter_unpack("<f", buf[: len(buf) // 4 * 4])):
        window.append(v)
        if len(window) > CE_RECORD_FLOATS:
            window.pop(0)
        if v == 123.0:
            if last_stop >= 0 and i - last_stop == CE_RECORD_FLOATS:
                out.append(tuple(window))
            last_stop = i
    return out


def _median_time(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def run(subframes: int = 5000, repeats: int = 7, loop_bytes: int = 400_000) -> dict[str, float]:
    clean = make_clean(subframes)
    torn = tear(clean)
    loop_slice = clean[:loop_bytes]
    r = {}
    r["bytes_clean"] = len(clean)
    r["copy_GBps"] = len(clean) / _median_time(lambda: bytearray(clean), repeats) / 1e9
    r["clean_GBps"] = len(clean) / _median_time(lambda: parse_ce(clean), repeats) / 1e9
    r["torn_GBps"] = len(torn) / _median_time(lambda: parse_ce(torn), repeats) / 1e9
    r["loop_MBps"] = (
        len(loop_slice) / _median_time(lambda: original_cleaner_loop(loop_slice), max(3, repeats // 2)) / 1e6
    )
    rec_c, rec_t = parse_ce(clean), parse_ce(torn)
    r["records_clean"] = len(rec_c)
    r["records_torn"] = len(rec_t)
    r["torn_records"] = int(round(0.01 * len(clean) // 44))
    r["loop_records_kept_of_slice"] = len(original_cleaner_loop(loop_slice))
    r["slice_records"] = loop_bytes // 44
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subframes", type=int, default=5000, help="subframes of 400 records (5000 = 88 MB)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--loop-bytes", type=int, default=400_000, help="slice timed with the Python loop")
    a = ap.parse_args(argv)
    r = run(a.subframes, a.repeats, a.loop_bytes)
    print(
        f"ce.txt of {r['bytes_clean'] / 1e6:.1f} MB ({r['records_clean']} records), medians of {a.repeats} runs"
        " (shared CPU: compare ratios)"
    )
    print(f"  in-memory copy (anchor)     {r['copy_GBps']:8.2f} GB/s")
    print(
        f"  parse, clean                {r['clean_GBps']:8.2f} GB/s   = {r['clean_GBps'] / r['copy_GBps']:.3f} x copy"
        f", {r['clean_GBps'] * 1e3 / r['loop_MBps']:.0f} x loop"
    )
    print(
        f"  parse, 1 % torn records     {r['torn_GBps']:8.2f} GB/s   = {r['torn_GBps'] / r['copy_GBps']:.3f} x copy"
        f", {r['torn_GBps'] * 1e3 / r['loop_MBps']:.0f} x loop; kept {r['records_torn']} of "
        f"{r['records_clean'] - r['torn_records']} intact"
    )
    print(
        f"  original cleaner, per-float Python loop (anchor, {a.loop_bytes / 1e3:.0f} kB slice) "
        f"{r['loop_MBps']:8.1f} MB/s; it kept {r['loop_records_kept_of_slice']} of {r['slice_records']} "
        "records of its slice"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
