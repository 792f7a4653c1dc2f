"""Smoke test: the preprocessing benchmark runs at a tiny size, and its report prints the run's rates with
each one's ratio to the per-snapshot loop (the anchor) and to the store's h5py read."""

from __future__ import annotations

import math

from tests.benchmarks import bench_preprocessing


def test_the_preprocessing_benchmark_runs_with_and_without_the_store():
    r = bench_preprocessing.run(snapshots=64, batch=32, repeats=1, loop_snapshots=4, store=True)
    assert set(r) >= {"fused_per_s", "steps_per_s", "loop_per_s", "store_per_s", "h5py_read_per_s"}
    assert all(math.isfinite(v) and v > 0 for v in r.values())
    assert "store_per_s" not in bench_preprocessing.run(snapshots=32, batch=16, repeats=1, loop_snapshots=2)


def test_the_report_prints_each_rate_beside_its_ratio_to_the_anchor(monkeypatch, capsys):
    figures = dict(
        loop_per_s=1000.0,
        steps_per_s=20000.0,
        fused_per_s=75000.0,
        store_per_s=30000.0,
        h5py_read_per_s=60000.0,
    )
    monkeypatch.setattr(bench_preprocessing, "run", lambda *a, **k: figures)
    assert bench_preprocessing.main(["--snapshots", "32", "--store"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # the figures and their ratios, not the column layout
    f = figures
    steps_x = f["steps_per_s"] / f["loop_per_s"]
    assert f"step functions over batches {f['steps_per_s']:.0f} /s = {steps_x:.1f} x loop" in out
    assert (
        f"fused path over batches {f['fused_per_s']:.0f} /s = {f['fused_per_s'] / f['loop_per_s']:.1f} x loop"
        in out
    )
    assert f"(target 50000 /s: {f['fused_per_s'] / 50000:.2f} x)" in out
    assert (
        f"{f['store_per_s']:.0f} /s = {f['store_per_s'] / f['h5py_read_per_s']:.2f} x h5py's read alone"
        in out
    )
