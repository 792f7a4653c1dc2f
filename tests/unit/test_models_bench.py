"""The training benchmark runs at a tiny size; its ratio is the training rate over what the same run's
matmul rate allows for the paper CNN's FLOP count, and the report prints those figures."""

import pytest

from opencsi.localization.models import paper_cnn_flops
from tests.benchmarks import bench_training
from tests.benchmarks.bench_training import main, run


def test_the_training_benchmark_reports_throughput_as_a_share_of_the_matmul_rate():
    r = run(steps=2, batch=64, matmul_n=256)
    flops = paper_cnn_flops()["train"]
    assert r["allowed_samples_per_s"] == pytest.approx(r["matmul_gflops"] * 1e9 / flops)
    assert r["percent_of_allowed"] == pytest.approx(100 * r["samples_per_s"] / r["allowed_samples_per_s"])
    assert r["train_gflops"] == pytest.approx(r["samples_per_s"] * flops / 1e9)
    assert r["batch"] == 64


def test_the_report_prints_the_runs_figures(monkeypatch, capsys):
    figures = dict(
        threads=2, batch=32, samples_per_s=1234.0, train_gflops=15.0, matmul_gflops=30.0,
        allowed_samples_per_s=2470.0, percent_of_allowed=49.96,
    )  # fmt: skip
    monkeypatch.setattr(bench_training, "run", lambda *a, **k: figures)
    assert main(["--steps", "1", "--batch", "32", "--matmul-n", "128"]) == 0
    out = " ".join(capsys.readouterr().out.split())  # the figures, not the column layout
    assert (
        f"training: {figures['samples_per_s']:.0f} samples/s = {figures['train_gflops']:.1f} GFLOP/s" in out
    )
    assert "allows 2470 samples/s" in out
    assert "50.0 % of what the FLOP count allows (target >= 40 %)" in out
