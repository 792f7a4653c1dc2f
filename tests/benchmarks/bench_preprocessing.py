"""Benchmark: preprocessing throughput (snapshots/s, 4 ports x 400 subcarriers in, 2 x 39 x 4 out).

Beside its anchor measured in the same run: a per-snapshot loop of the same steps (the step functions
called on one snapshot at a time), timed on a subset. The three are timed in turn within each repeat
(interleaved), so that on a shared machine they see the same load: the per-snapshot loop, the step
functions over batches (no fusion) and the fused path; with ``--store`` also the whole
``preprocess_store`` including HDF5 reads and writes. Medians of ``--repeats``; compare the ratios.

    python -m tests.benchmarks.bench_preprocessing [--snapshots 20000] [--batch 512] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from opencsi.preprocessing import PipelineConfig, preprocess_store, run_batch


def make_raw(n: int, n_sc: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Raw-like CSI: multipath channel, random phase offset and timing slope per snapshot, noise."""
    rng = np.random.default_rng(seed)
    k = np.arange(n_sc)
    df_hz = 45e3  # pilot spacing (docs/reference.md, "LTE downlink and srsLTE's channel estimate")
    delays = rng.uniform(0, 60e-9, 6)
    g = rng.normal(size=(4, 6)) + 1j * rng.normal(size=(4, 6))
    h = (g[:, :, None] * np.exp(-2j * np.pi * df_hz * k * delays[None, :, None])).sum(1)
    phi0 = rng.uniform(-np.pi, np.pi, (n, 1, 1))
    tau = rng.uniform(100e-9, 400e-9, (n, 1, 1))
    x = h[None] * np.exp(1j * (phi0 - 2 * np.pi * df_hz * k * tau))
    x += 0.02 * np.abs(x).mean() * (rng.normal(size=x.shape) + 1j * rng.normal(size=x.shape))
    return np.abs(x).astype(np.float32), np.angle(x).astype(np.float32)


def _median(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def _interleaved(fns: dict, repeats: int) -> dict[str, float]:
    """Median seconds of each function, the functions run in turn within every repeat."""
    ts: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            ts[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in ts.items()}


def run(
    snapshots: int = 20000, batch: int = 512, repeats: int = 5, loop_snapshots: int = 300, store: bool = False
) -> dict[str, float]:
    a, p = make_raw(snapshots)
    cfg = PipelineConfig()

    def batched(fast: bool) -> None:
        for i in range(0, snapshots, batch):
            run_batch(a[i : i + batch], p[i : i + batch], cfg, fast=fast)

    def per_snapshot() -> None:
        for i in range(loop_snapshots):
            run_batch(a[i : i + 1], p[i : i + 1], cfg, fast=False)

    r: dict[str, float] = {"snapshots": snapshots, "batch": batch}
    # interleaved: each repeat times all three in turn, so they see the same load on a shared machine
    t = _interleaved(
        {"fused": lambda: batched(True), "steps": lambda: batched(False), "loop": per_snapshot}, repeats
    )
    r["fused_per_s"] = snapshots / t["fused"]
    r["steps_per_s"] = snapshots / t["steps"]
    r["loop_per_s"] = loop_snapshots / t["loop"]
    if store:
        from opencsi.formats.store import StoreWriter

        with tempfile.TemporaryDirectory() as d:
            sp = Path(d) / "map.h5"
            with StoreWriter(sp, n_subcarriers=400, provenance={}) as w:
                for i in range(0, snapshots, 1000):
                    w.add_location(i // 1000, (0.01 * i, 0.5), a[i : i + 1000], p[i : i + 1000])
            import h5py

            def h5py_read() -> None:  # the anchor: h5py alone reading the two big datasets, in one thread
                with h5py.File(sp, "r") as f:
                    for i in range(0, snapshots, 4096):
                        f["amplitude"][i : i + 4096], f["phase"][i : i + 4096]

            def store_run() -> None:
                preprocess_store(sp, Path(d) / "f.h5", cfg, chunk_rows=4096, hash_source=False)

            t = _interleaved({"store": store_run, "h5py": h5py_read}, max(1, repeats // 2))
            r["store_per_s"] = snapshots / t["store"]
            r["h5py_read_per_s"] = snapshots / t["h5py"]
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--snapshots", type=int, default=20000)
    ap.add_argument("--batch", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--loop-snapshots", type=int, default=300)
    ap.add_argument("--store", action="store_true", help="also time preprocess_store with HDF5 I/O")
    a = ap.parse_args(argv)
    r = run(a.snapshots, a.batch, a.repeats, a.loop_snapshots, a.store)
    loop, steps, fused = r["loop_per_s"], r["steps_per_s"], r["fused_per_s"]
    print(
        f"{a.snapshots} snapshots (4 x 400 in, 2 x 39 x 4 out), batches of {a.batch}, medians of "
        f"{a.repeats} (shared CPU: compare the ratios)"
    )
    print(f"  per-snapshot loop of the steps (anchor, {a.loop_snapshots} snapshots) {loop:10.0f} /s")
    print(f"  step functions over batches   {steps:10.0f} /s = {steps / loop:6.1f} x loop")
    print(
        f"  fused path over batches       {fused:10.0f} /s = {fused / loop:6.1f} x loop "
        f"(target 50000 /s: {fused / 50000:.2f} x)"
    )
    if "store_per_s" in r:
        print(f"  h5py reading amplitude and phase of the store (anchor) {r['h5py_read_per_s']:10.0f} /s")
        print(
            f"  preprocess_store (HDF5 in and out, gzip) {r['store_per_s']:10.0f} /s = "
            f"{r['store_per_s'] / r['h5py_read_per_s']:5.2f} x h5py's read alone"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
