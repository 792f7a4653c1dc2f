"""Shared helpers of the robustness suite: the CLI in a fresh process from this checkout, checksums."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def run_cli(
    *args: str, cwd: Path | None = None, timeout_s: float = 300, file_size_limit_bytes: int | None = None
) -> subprocess.CompletedProcess:
    """``python -m opencsi ARGS`` with this checkout first on the path; ``file_size_limit_bytes`` caps
    every file the process writes (``RLIMIT_FSIZE``, with ``SIGXFSZ`` ignored: a write past it fails with
    ``EFBIG``, a full disk without the privileges to make one)."""
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    env.setdefault("OMP_NUM_THREADS", "1")

    def limit() -> None:
        import resource
        import signal

        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (file_size_limit_bytes, file_size_limit_bytes))

    return subprocess.run(
        [sys.executable, "-m", "opencsi", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=timeout_s,
        preexec_fn=limit if file_size_limit_bytes else None,
    )


def assert_clean_error(out: subprocess.CompletedProcess, *needles: str, rc: int = 2) -> None:
    """Exit ``rc``, no traceback, and every needle in the error output."""
    text = out.stderr + out.stdout
    assert out.returncode == rc, f"rc {out.returncode}\n{text}"
    assert "Traceback" not in text, text
    for n in needles:
        assert n in text, f"{n!r} not in:\n{text}"


def tree_digest(path: Path) -> str:
    """A checksum of a file or of every file under a folder (names and contents)."""
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for p in files:
        h.update(str(p.relative_to(path.parent if path.is_file() else path)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="session")
def features_file(tmp_path_factory) -> Path:
    """A small synthetic features file (4 lines x 20 stops, 3 snapshots each)."""
    from opencsi.localization.data import save_features
    from opencsi.localization.synthetic import synthetic_feature_set

    d = tmp_path_factory.mktemp("features")
    return save_features(d / "features.h5", synthetic_feature_set(4, 20, 0.05, snapshots=3, seed=0))


@pytest.fixture
def map_and_store(tmp_path) -> tuple[Path, Path]:
    """A small radio map folder (3 stops, 6 subframes, 20 subcarriers) and its converted store."""
    from opencsi.formats.convert import convert_folder
    from tests.unit.test_store import _make_map

    folder, _ = _make_map(tmp_path, n_sc=20)
    convert_folder(folder, tmp_path / "s.h5")
    return folder, tmp_path / "s.h5"


def _mount_tmpfs(where: Path, options: str) -> bool:
    where.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True)
    return r.returncode == 0


def _umount(where: Path) -> None:
    subprocess.run(["umount", str(where)], capture_output=True)


@pytest.fixture
def full_disk(tmp_path) -> Path:
    """A folder on a file system with 64 KiB of room (a tmpfs; needs root, else skipped: the
    ``file_size_limit_bytes`` cases cover the same path without privileges)."""
    where = tmp_path / "full"
    if not _mount_tmpfs(where, "size=64k"):
        pytest.skip("mounting a small tmpfs needs root (the RLIMIT_FSIZE cases run instead)")
    yield where
    _umount(where)


@pytest.fixture
def read_only_dir(tmp_path) -> Path:
    """A folder nothing can be written to: mode 0555, or for root (whom modes do not stop) a read-only
    tmpfs; skipped when neither is possible."""
    where = tmp_path / "ro"
    if os.geteuid() != 0:
        where.mkdir()
        where.chmod(0o555)
        yield where
        where.chmod(0o755)
        return
    if not _mount_tmpfs(where, "ro,size=64k"):
        pytest.skip("a read-only folder for root needs a read-only mount")
    yield where
    _umount(where)
