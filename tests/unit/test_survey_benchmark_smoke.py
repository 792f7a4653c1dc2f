"""The robot benchmark runs at a tiny size and prints every figure beside its anchor."""

from tests.benchmarks import bench_robot


def test_the_robot_benchmark_runs_quick_and_prints_each_figure_with_its_anchor(capsys):
    assert bench_robot.main(["--quick"]) == 0
    out = capsys.readouterr().out
    for phrase in (
        "real-time factor",
        "100x target",
        "standing still 10 s: 0",
        "straight tape",
        "1 cm target",
        "30 cm-radius bend",
        "2 cm target",
        "odometry error",
        "paper's 5 %",
        "real robot's 1.2 %",
    ):
        assert phrase in out, phrase
