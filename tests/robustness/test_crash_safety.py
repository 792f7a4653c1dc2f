"""Faults never cost data: a run killed while it writes resumes to the board an uninterrupted run gives; a
damaged result is set aside, named once, and its task run again; a full disk never replaces a good file;
two runs into one folder: the second stops at once, exit 2, naming the first.

The kills are real: a subprocess of the CLI whose crash-safe commit (:func:`opencsi.core.atomic.commit`)
SIGKILLs its own process at the N-th file it writes, after cutting the half-written file in half or just
before the rename. The full disk is a 256 KiB tmpfs (root), filled to a few KiB.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT, _mount_tmpfs, _umount, assert_clean_error, run_cli, tree_digest

#: a CLI run whose N-th crash-safe commit kills the process (argv: N, "torn" | "whole", CLI args...)
KILLER = r"""
import os, signal, sys
import opencsi.core.atomic as A

n, mode, argv = int(sys.argv[1]), sys.argv[2], sys.argv[3:]
calls = [0]
real = A.commit

def commit(tmp, path, check=None):
    calls[0] += 1
    if calls[0] == n:
        if mode == "torn":  # the file half written when the process dies
            os.truncate(tmp, os.path.getsize(tmp) // 2)
        os.kill(os.getpid(), signal.SIGKILL)
    return real(tmp, path, check)

A.commit = commit
from opencsi.commands.cli import main
sys.exit(main(argv))
"""


def _env() -> dict[str, str]:
    """The environment :func:`run_cli` gives (one BLAS thread: the sums of a prediction then do not
    depend on the thread count, so a killed run's results match the reference's to the last bit)."""
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def _bench_args(features: Path, out: Path) -> list[str]:
    return [
        "benchmark", "--map", f"m={features}", "--split", "line-out", "--model", "knn", "--model", "horus",
        "--workers", "1", "--no-plots", "--out", str(out),
    ]  # fmt: skip


def _timeless(value):
    """``value`` without its timings (``fit_s_mean``, ``predict_s_mean``, ...: what differs between two
    runs of the same tasks)."""
    if isinstance(value, dict):
        return {k: _timeless(v) for k, v in value.items() if not re.search(r"_s(_mean)?$", k)}
    if isinstance(value, list):
        return [_timeless(v) for v in value]
    return value


def _differences(a, b, at: str = "") -> list[str]:
    """Where two JSON values differ (paths), for a readable failure."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b)) for d in _differences(a.get(k), b.get(k), f"{at}/{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        pairs = enumerate(zip(a, b, strict=True))
        return [d for i, (x, y) in pairs for d in _differences(x, y, f"{at}[{i}]")]
    return [] if a == b else [f"{at}: {str(a)[:80]} != {str(b)[:80]}"]


def _board(out: Path) -> dict:
    """The board without its run record (wall time, tasks run now) and its timings."""
    board = json.loads((out / "leaderboard.json").read_text())
    board.pop("run")
    return _timeless(board)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted benchmark: its features file and board."""
    from opencsi.localization.data import save_features
    from opencsi.localization.synthetic import synthetic_feature_set

    d = tmp_path_factory.mktemp("ref")
    features = save_features(d / "f.h5", synthetic_feature_set(4, 20, 0.05, snapshots=3, seed=0))
    out = run_cli(*_bench_args(features, d / "b"))
    assert out.returncode == 0, out.stderr
    return features, _board(d / "b")


@pytest.mark.parametrize(
    ("n", "mode"), [(2, "torn"), (5, "whole")], ids=["mid-result", "board-before-rename"]
)
@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_sigkill_during_a_benchmark_write_then_resume_gives_the_same_board(reference, tmp_path, n, mode):
    features, board = reference
    out = tmp_path / "b"
    killed = subprocess.run(
        [sys.executable, "-c", KILLER, str(n), mode, *_bench_args(features, out)],
        capture_output=True, text=True, env=_env(), timeout=300,
    )  # fmt: skip
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    for p in out.rglob("*.json"):  # whatever is there under its own name is whole
        json.loads(p.read_text())
    resumed = run_cli(*_bench_args(features, out))
    assert resumed.returncode == 0, resumed.stderr
    assert "Traceback" not in resumed.stderr
    assert not _differences(_board(out), board)


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_damaged_results_are_set_aside_named_once_and_run_again(reference, tmp_path):
    features, board = reference
    out = tmp_path / "b"
    shutil.copytree(features.parent / "b", out)
    results = sorted((out / "results" / "m").glob("*.json"))
    assert len(results) == 3  # centroid, knn, horus
    results[0].write_text("")  # empty
    results[1].write_text(results[1].read_text()[:100])  # torn
    results[2].write_text("{}")  # not a result
    report = run_cli(*_bench_args(features, out), "--report-only")
    assert report.returncode == 0, report.stderr
    warnings = [w for w in report.stderr.splitlines() if "set aside" in w]
    assert len(warnings) == 1 and all(p.name in warnings[0] for p in results), report.stderr
    assert "empty" in warnings[0] and "torn or not JSON" in warnings[0] and "no 'task_id'" in warnings[0]
    assert "report only: 3 of 3 tasks have no result yet" in report.stderr
    assert sorted(p.name for p in (out / "results" / "m").glob("*.unreadable")) == [
        p.name + ".unreadable" for p in results
    ]
    again = run_cli(*_bench_args(features, out))
    assert again.returncode == 0 and "Traceback" not in again.stderr, again.stderr
    assert not _differences(_board(out), board)


@pytest.fixture
def nearly_full_disk(tmp_path):
    """A 256 KiB tmpfs whose free space a filler file has brought down to a few KiB (root; else skipped)."""
    where = tmp_path / "disk"
    if not _mount_tmpfs(where, "size=256k"):
        pytest.skip("mounting a small tmpfs needs root")
    yield where
    _umount(where)


def _fill(where: Path, leave_bytes: int) -> None:
    st = os.statvfs(where)
    free = st.f_bavail * st.f_frsize
    with open(where / "filler", "wb") as fh:
        fh.write(b"\0" * max(0, free - leave_bytes))


def test_export_onto_a_good_file_of_a_full_disk_keeps_the_good_file(
    map_and_store, nearly_full_disk, tmp_path
):
    _, store = map_and_store
    target = nearly_full_disk / "r.h5"
    first = run_cli("export", store, "--format", "release", "--out", target)
    assert first.returncode == 0, first.stderr
    good = tree_digest(target)
    _fill(nearly_full_disk, 8 << 10)
    out = run_cli("export", store, "--format", "release", "--out", target)
    assert_clean_error(out, str(target), "KiB free on its disk", "the previous file, if any, is kept")
    assert tree_digest(target) == good
    assert sorted(p.name for p in nearly_full_disk.iterdir()) == ["filler", "r.h5"]


def test_a_result_write_cut_by_a_full_disk_raises_and_keeps_the_old_file(nearly_full_disk):
    from opencsi.core.atomic import atomic_write_json, read_json

    target = nearly_full_disk / "result.json"
    atomic_write_json(target, {"task_id": "a", "values": [1.0] * 10})
    _fill(nearly_full_disk, 4 << 10)
    with pytest.raises(OSError, match="No space left"):
        atomic_write_json(target, {"task_id": "a", "values": [2.0] * 4000})
    assert read_json(target)["values"] == [1.0] * 10
    assert not list(nearly_full_disk.glob(".*.partial"))


LOCK_HOLDER = r"""
import sys
from opencsi.core.folderlock import folder_lock

with folder_lock(sys.argv[1], "opencsi benchmark --out " + sys.argv[1]):
    print("held", flush=True)
    sys.stdin.read()
"""


def _hold(folder: Path) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-c", LOCK_HOLDER, str(folder)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=_env(),
    )  # fmt: skip
    assert p.stdout.readline().strip() == "held"
    return p


@pytest.mark.parametrize(
    "argv",
    [
        ["benchmark", "--map", "m={features}", "--split", "line-out", "--model", "knn", "--out", "{out}"],
        ["experiment", "line-out", "--features", "{features}", "--out", "{out}"],
        ["survey", "--floor", "small", "--no-progress", "--no-plot", "--resume", "--out", "{out}"],
    ],
    ids=["benchmark", "experiment", "survey-resume"],
)
def test_a_second_run_into_a_locked_folder_exits_2_naming_the_first(tmp_path, features_file, argv):
    out = tmp_path / "out"
    holder = _hold(out)
    try:
        args = [a.format(features=features_file, out=out) for a in argv]
        got = run_cli(*args, timeout_s=120)
        assert_clean_error(
            got, f"{out}: another run is writing this folder (pid {holder.pid}: opencsi benchmark"
        )
        assert len(got.stderr.strip().splitlines()) == 1, got.stderr
    finally:
        holder.kill()
        holder.wait()


def test_a_lock_dies_with_its_holder_even_by_sigkill(tmp_path):
    from opencsi.core.folderlock import FolderBusy, folder_lock

    holder = _hold(tmp_path / "out")
    with pytest.raises(FolderBusy, match=f"pid {holder.pid}"):
        with folder_lock(tmp_path / "out"):
            pass
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    with folder_lock(tmp_path / "out") as held:
        assert held == tmp_path / "out"
