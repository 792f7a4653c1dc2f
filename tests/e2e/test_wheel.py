"""The package as a user installs it: a wheel, in a fresh virtual environment, run from an empty folder.

Builds the wheel from a copy of the checkout's package sources, installs it with its dependencies into a
new venv outside the checkout (pip resolves them from the configured indexes and wheel folders; nothing is
borrowed from the test's own environment), then runs the CLI from an empty folder. Afterwards the same venv
gets an editable install of the copy, which must work from an empty folder too.
"""

import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

import opencsi
from tests.repo import REPO_ROOT

#: the first test also pays for the build and the install (pip downloads what it has no copy of)
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]

#: what the build needs from the checkout (the links inside opencsi/ come along as links)
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "opencsi", "twin", "hardware", "assets")
#: modules that ``import opencsi`` must not load (backends and heavy libraries)
BACKENDS = (
    "pybullet",
    "torch",
    "h5py",
    "tables",
    "serial",
    "cv2",
    "trimesh",
    "matplotlib",
    "scipy",
    "ray",
    "twin",
    "hardware",
    "opencsi.twin",
    "opencsi.hardware",
)
#: seconds for one pip install of the wheel and all its dependencies (CI has 90 minutes for everything)
INSTALL_TIMEOUT_S = 1200


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    return dict(env, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")


def _run(cmd, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(c) for c in cmd], cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout
    )


def _ok(cmd, cwd: Path, timeout: float = 600) -> str:
    out = _run(cmd, cwd, timeout)
    assert out.returncode == 0, f"{cmd} exited {out.returncode}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    return out.stdout


def _has_new_setuptools(python: str) -> bool:
    code = "import setuptools, sys; sys.exit(int(setuptools.__version__.split('.')[0]) < 77)"
    return subprocess.run([python, "-c", code], capture_output=True).returncode == 0


def _pip_build_args(python: str) -> list[str]:
    # PEP 639 licence metadata needs setuptools >= 77; without it here, pip fetches one in isolation
    return ["--no-build-isolation"] if _has_new_setuptools(python) else []


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """``(venv folder, wheel, source copy, empty folder, install seconds)``."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    for name in SOURCES:
        p = REPO_ROOT / name
        if p.is_dir():
            shutil.copytree(
                p, src / name, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "*.pyc")
            )
        else:
            shutil.copy2(p, src / name)
    dist = base / "dist"
    _ok(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            *_pip_build_args(sys.executable),
            "-w",
            dist,
            src,
        ],
        base,
    )
    (wheel,) = dist.glob("opencsi_twin-*.whl")
    env_dir = base / "venv"
    _ok([sys.executable, "-m", "venv", env_dir], base)
    t0 = time.monotonic()
    _ok(
        [env_dir / "bin" / "python", "-m", "pip", "install", "--disable-pip-version-check", wheel],
        base,
        timeout=INSTALL_TIMEOUT_S,
    )
    install_s = time.monotonic() - t0
    print(f"\nfresh venv: pip install of the wheel and its dependencies took {install_s:.0f} s")
    empty = base / "empty"
    empty.mkdir()
    return env_dir, wheel, src, empty, install_s


def test_the_wheel_carries_every_asset_the_licence_and_the_one_version(venv):
    _, wheel, src, _, _ = venv
    names = set(zipfile.ZipFile(wheel).namelist())
    assets = sorted(
        p.relative_to(src / "assets").as_posix()
        for p in (src / "assets").rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    )
    assert assets and [a for a in assets if f"opencsi/assets/{a}" not in names] == []
    dist_info = f"opencsi_twin-{opencsi.__version__}.dist-info"
    assert f"{dist_info}/licenses/LICENSE" in names
    meta = zipfile.ZipFile(wheel).read(f"{dist_info}/METADATA").decode()
    assert f"\nVersion: {opencsi.__version__}\n" in meta and "License-Expression: MIT" in meta
    assert "Provides-Extra: distributed" in meta and "Project-URL" not in meta


def test_import_opencsi_from_the_install_loads_no_backend(venv):
    env_dir, _, _, empty, _ = venv
    code = (
        "import json, sys, opencsi\n"
        f"print(json.dumps([opencsi.__file__, opencsi.code_version(), "
        f"[m for m in {BACKENDS!r} if m in sys.modules]]))"
    )
    where, version, loaded = json.loads(_ok([env_dir / "bin" / "python", "-c", code], empty))
    assert Path(where).is_relative_to(env_dir) and version == opencsi.__version__
    assert loaded == []


def test_config_show_names_the_built_ins_inside_the_installed_package(venv):
    env_dir, _, _, empty, _ = venv
    out = _ok([env_dir / "bin" / "opencsi", "config", "show", "paper", "--floor", "small"], empty)
    site = next((env_dir / "lib").glob("python3*/site-packages"))
    assert f'# config:       built-in config "paper" ({site}/opencsi/assets/configs/paper.toml)' in out
    assert f'# floor:        built-in floor "small" ({site}/opencsi/assets/floors/small.toml)' in out
    assert f'# room:         built-in room "default" ({site}/opencsi/assets/rooms/default/room.toml)' in out


def test_survey_on_a_built_in_floor_runs_from_an_empty_folder(venv):
    env_dir, _, _, empty, _ = venv
    out = _ok(
        [env_dir / "bin" / "opencsi", "survey", "--floor", "small", "--out", "m", "--no-progress"], empty
    )
    assert "m: 27 of 27 stops" in out
    assert len(json.loads((empty / "m" / "locations.json").read_text())) == 27
    bad = _run([env_dir / "bin" / "opencsi", "survey", "--floor", "nope", "--out", "x"], empty)
    assert bad.returncode == 2 and "floor 'nope': not a built-in floor" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_the_demo_runs_from_an_empty_folder_at_ci_size(venv):
    env_dir, _, _, empty, _ = venv
    out = _ok([env_dir / "bin" / "opencsi", "demo", "--out", "d", "--size", "ci", "--no-progress"], empty)
    assert "report:" in out
    for name in ("report.html", "report.md", "demo.json", "map.h5", "features.h5"):
        assert (empty / "d" / name).is_file(), name


def test_an_editable_install_of_the_same_sources_works_from_an_empty_folder(venv):
    env_dir, _, src, empty, _ = venv
    py = str(env_dir / "bin" / "python")
    _ok(
        [
            py,
            "-m",
            "pip",
            "install",
            "--disable-pip-version-check",
            "--no-deps",
            *_pip_build_args(py),
            "-e",
            src,
        ],
        empty,
        timeout=INSTALL_TIMEOUT_S,
    )
    code = (
        "import opencsi, opencsi.core.paths as P; print(opencsi.__file__); "
        "print(P.asset('thymio/thymio.urdf'))"
    )
    where, urdf = _ok([py, "-c", code], empty).split()
    assert Path(where).is_relative_to(src) and Path(urdf).is_file() and Path(urdf).is_relative_to(src)
    out = _ok(
        [env_dir / "bin" / "opencsi", "survey", "--floor", "small", "--out", "m2", "--no-progress"], empty
    )
    assert "m2: 27 of 27 stops" in out
