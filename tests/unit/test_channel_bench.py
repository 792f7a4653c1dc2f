"""A smoke run of the channel benchmark at a tiny size: its figures are consistent with each other, and
the report prints the figures of the run beside their anchors and targets."""

import pytest

from tests.benchmarks import bench_channel


def test_the_channel_benchmark_runs_at_a_tiny_size_and_its_derived_figures_follow_from_the_measured():
    r = bench_channel.run(locations=2, subframes=8, naive_subframes=2, n_subcarriers=400, repeats=1)
    # one repeat: the ratio is the quotient of the two rates, the survey time their extrapolation
    assert r["ratio"] == pytest.approx(r["vectorized_sf_s"] / r["naive_sf_s"])
    assert r["ratio_cached"] == pytest.approx(r["vectorized_sf_s"] / r["naive_cached_sf_s"])
    stops, subframes = bench_channel.FULL_MAP_STOPS, bench_channel.FULL_MAP_SUBFRAMES
    assert r["full_map_min"] == pytest.approx(stops * subframes / r["vectorized_sf_s"] / 60)
    assert r["full_map_cpu_min"] == pytest.approx(stops * subframes / r["vectorized_sf_cpu_s"] / 60)


def test_the_report_prints_the_runs_figures_beside_the_anchor_and_target(monkeypatch, capsys):
    figures = dict(
        vectorized_sf_s=60_000.0, vectorized_sf_cpu_s=50_000.0, naive_sf_s=1_500.0, naive_sf_cpu_s=1_400.0,
        naive_cached_sf_s=6_000.0, naive_cached_sf_cpu_s=5_900.0, encode_sf_s=90_000.0, ratio=40.0,
        ratio_cached=10.0, full_map_min=0.4, full_map_cpu_min=0.5,
    )  # fmt: skip
    monkeypatch.setattr(bench_channel, "run", lambda *a, **k: figures)
    assert (
        bench_channel.main(["--repeats", "1", "--rooms", "default,corridor", "--sionna-positions", "0"]) == 0
    )
    out = " ".join(capsys.readouterr().out.split())  # the figures, not the column layout
    f = figures
    assert "room 'default'" in out and "room 'corridor'" in out
    assert f"vectorized {f['vectorized_sf_s']:.0f} | {f['vectorized_sf_cpu_s']:.0f} subframes/s" in out
    assert "ratio 40x (target >= 20x)" in out and "ratio 10.0x" in out
    assert "full survey 3983 x 366: 0.4 min wall, 0.5 min CPU" in out
