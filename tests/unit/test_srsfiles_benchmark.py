"""Smoke test: the ce.txt benchmark runs at a tiny size and its figures make sense."""

from __future__ import annotations

from tests.benchmarks import bench_srsfiles


def test_the_srsfiles_benchmark_runs_and_keeps_every_intact_record(capsys):
    r = bench_srsfiles.run(subframes=20, repeats=1, loop_bytes=4400)
    assert r["records_clean"] == 20 * 400
    assert r["records_torn"] == r["records_clean"] - r["torn_records"]
    assert r["clean_GBps"] > 0 and r["torn_GBps"] > 0 and r["copy_GBps"] > 0 and r["loop_MBps"] > 0
    assert bench_srsfiles.main(["--subframes", "10", "--repeats", "1", "--loop-bytes", "4400"]) == 0
    assert "x copy" in capsys.readouterr().out


def test_the_original_cleaner_loop_drops_records_holding_123():
    buf = bench_srsfiles.make_clean(2, n_sc=130)  # subcarrier 123 occurs
    kept = bench_srsfiles.original_cleaner_loop(buf)
    assert len(kept) < 2 * 130
