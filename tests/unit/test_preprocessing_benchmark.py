"""Smoke test: the preprocessing benchmark runs at a tiny size."""

from __future__ import annotations

from tests.benchmarks import bench_preprocessing


def test_the_preprocessing_benchmark_runs_with_and_without_the_store(capsys):
    r = bench_preprocessing.run(snapshots=64, batch=32, repeats=1, loop_snapshots=4, store=True)
    assert r["fused_per_s"] > 0 and r["steps_per_s"] > 0 and r["loop_per_s"] > 0 and r["store_per_s"] > 0
    assert bench_preprocessing.main(["--snapshots", "32", "--batch", "16", "--repeats", "1",
                                     "--loop-snapshots", "2"]) == 0
    assert "x loop" in capsys.readouterr().out
