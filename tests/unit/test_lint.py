"""The tree passes ruff (configured in pyproject.toml), so style problems fail CI, not review."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.repo import REPO_ROOT


def test_ruff_finds_nothing_in_the_packages_and_tests():
    ruff = Path(sys.executable).with_name("ruff")
    if not ruff.exists():
        ruff = Path(shutil.which("ruff") or "ruff")
    if not ruff.exists():
        pytest.skip("ruff is not installed (it is in the test extra)")
    out = subprocess.run(
        [ruff, "check", "opencsi", "twin", "hardware", "studies", "tests"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout[-4000:]
