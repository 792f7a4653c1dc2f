"""Benchmark: ce.txt parsing speed, clean and with 1 % torn records, beside its two anchors.

Anchors measured in the same run on the same buffer: an in-memory copy (the physical limit; into a
reused buffer, and into a fresh one, which adds the page faults that any new output pays) and the
original cleaner's documented algorithm (keep a record when the previous 123.0 is exactly 10 floats
back) as a per-float Python loop, timed on a small slice. Figures are medians of ``--repeats`` runs,
all timed in turn within each repeat; on a shared machine compare the ratios, not the absolute rates.

    python -m tests.benchmarks.bench_srsfiles [--subframes 1100] [--repeats 7]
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


def run(subframes: int = 1100, repeats: int = 7, loop_bytes: int = 400_000) -> dict[str, float]:
    clean = make_clean(subframes)
    torn = tear(clean)
    loop_slice = clean[:loop_bytes]
    r = {}
    r["bytes_clean"] = len(clean)
    src = np.frombuffer(clean, np.uint8)
    dst = np.empty_like(src)
    np.copyto(dst, src)  # touch the pages once: the anchor is memory bandwidth, not page faults
    # interleaved: each repeat times all of them in turn, so they see the same load on a shared machine
    ts: dict[str, list[float]] = {}
    fns = {
        "copy": lambda: np.copyto(dst, src),
        "copy_fresh": lambda: bytearray(clean),
        "clean": lambda: parse_ce(clean),
        "torn": lambda: parse_ce(torn),
        "loop": lambda: original_cleaner_loop(loop_slice),
    }
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            ts.setdefault(k, []).append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in ts.items()}
    r["copy_GBps"] = len(clean) / med["copy"] / 1e9
    r["copy_fresh_GBps"] = len(clean) / med["copy_fresh"] / 1e9
    r["clean_GBps"] = len(clean) / med["clean"] / 1e9
    r["torn_GBps"] = len(torn) / med["torn"] / 1e9
    r["loop_MBps"] = len(loop_slice) / med["loop"] / 1e6
    rec_c, rec_t = parse_ce(clean), parse_ce(torn)
    r["records_clean"] = len(rec_c)
    r["records_torn"] = len(rec_t)
    r["torn_records"] = int(round(0.01 * len(clean) // 44))
    r["loop_records_kept_of_slice"] = len(original_cleaner_loop(loop_slice))
    r["slice_records"] = loop_bytes // 44
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--subframes",
        type=int,
        default=1100,
        help="subframes of 400 records (1100 = 19.4 MB: one stop's ce.txt, cut at 20 MB)",
    )
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--loop-bytes", type=int, default=400_000, help="slice timed with the Python loop")
    a = ap.parse_args(argv)
    r = run(a.subframes, a.repeats, a.loop_bytes)
    copy, clean, torn, loop = r["copy_GBps"], r["clean_GBps"], r["torn_GBps"], r["loop_MBps"] / 1e3
    intact = r["records_clean"] - r["torn_records"]
    print(
        f"ce.txt of {r['bytes_clean'] / 1e6:.1f} MB ({r['records_clean']} records), "
        f"medians of {a.repeats} runs (shared CPU: compare the ratios)"
    )
    print(
        f"  in-memory copy (anchor)      {copy:8.2f} GB/s into a reused buffer, "
        f"{r['copy_fresh_GBps']:.2f} GB/s into a fresh one (page faults)"
    )
    print(
        f"  parse, clean                 {clean:8.2f} GB/s = {clean / copy:.3f} x copy, "
        f"{clean / loop:.0f} x loop"
    )
    print(
        f"  parse, 1 % torn records      {torn:8.2f} GB/s = {torn / copy:.3f} x copy, "
        f"{torn / loop:.0f} x loop;"
        f" kept {r['records_torn']} records, {intact} intact"
    )
    print(
        f"  original cleaner as a per-float Python loop (anchor, {a.loop_bytes / 1e3:.0f} kB slice) "
        f"{loop * 1e3:.1f} MB/s; it kept {r['loop_records_kept_of_slice']} of the slice's "
        f"{r['slice_records']} records"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
