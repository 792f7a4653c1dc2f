"""Smoke test: the ce.txt benchmark runs at a tiny size, keeps every intact record, and its report prints
the run's rates as ratios to the copy and the Python loop (the anchors)."""

from __future__ import annotations

from tests.benchmarks import bench_srsfiles


def test_the_srsfiles_benchmark_runs_and_keeps_every_intact_record():
    r = bench_srsfiles.run(subframes=20, repeats=1, loop_bytes=4400)
    assert r["records_clean"] == 20 * 400
    assert r["bytes_clean"] == 20 * 400 * 44
    assert r["records_torn"] == r["records_clean"] - r["torn_records"]
    assert 0 < r["torn_records"] < 0.05 * r["records_clean"]


def test_the_report_prints_the_rates_as_ratios_to_the_anchors(monkeypatch, capsys):
    figures = dict(
        copy_GBps=10.0,
        copy_fresh_GBps=4.0,
        clean_GBps=2.0,
        torn_GBps=1.0,
        loop_MBps=5.0,
        records_clean=8000,
        torn_records=80,
        records_torn=7920,
        bytes_clean=352000,
        loop_records_kept_of_slice=99,
        slice_records=100,
    )
    monkeypatch.setattr(bench_srsfiles, "run", lambda *a, **k: figures)
    assert bench_srsfiles.main(["--subframes", "10"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # the figures and their ratios, not the column layout
    f = figures
    copy_ratio, loop_ratio = f["clean_GBps"] / f["copy_GBps"], f["clean_GBps"] * 1000 / f["loop_MBps"]
    assert (
        f"parse, clean {f['clean_GBps']:.2f} GB/s = {copy_ratio:.3f} x copy, {loop_ratio:.0f} x loop" in out
    )
    assert "kept 7920 records, 7920 intact" in out
    assert "5.0 MB/s; it kept 99 of the slice's 100 records" in out


def test_the_original_cleaner_loop_drops_records_holding_123():
    buf = bench_srsfiles.make_clean(2, n_sc=130)  # subcarrier 123 occurs
    kept = bench_srsfiles.original_cleaner_loop(buf)
    assert len(kept) < 2 * 130
