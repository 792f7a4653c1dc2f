"""The training benchmark runs at a tiny size and reports a sane ratio."""

from tests.benchmarks.bench_training import main, run


def test_the_training_benchmark_reports_throughput_beside_the_matmul_rate(capsys):
    r = run(steps=2, batch=64, matmul_n=256)
    assert r["samples_per_s"] > 0 and r["matmul_gflops"] > 0
    assert 0 < r["percent_of_allowed"] < 200
    assert main(["--steps", "1", "--batch", "32", "--matmul-n", "128"]) == 0
    assert "% of what the FLOP count allows" in capsys.readouterr().out
