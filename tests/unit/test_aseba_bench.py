"""The Aseba benchmark runs at a tiny size and prints its figures beside asebamedulla's."""

import shutil

from tests.benchmarks import bench_aseba


def test_the_aseba_benchmark_prints_socket_figures_beside_medulla_at_a_tiny_size(capsys) -> None:
    assert bench_aseba.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "GetVariables round trip, median: socket" in out and "control loop" in out
    if shutil.which("asebamedulla") and shutil.which("dbus-daemon"):
        assert "socket/medulla" in out
