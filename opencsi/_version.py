"""Package version and the code version recorded in every result.

``__version__`` is the one place the version is written: ``pyproject.toml`` reads it from here
(``[tool.setuptools.dynamic]``), so the distribution's metadata and the results always agree.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

__version__ = "0.2.0"

#: the folder of this package (git finds the checkout around it, if there is one)
_PACKAGE_DIR = Path(__file__).resolve().parent


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(_PACKAGE_DIR), *args], capture_output=True, text=True, timeout=5, check=True
    ).stdout.strip()


@functools.cache
def code_version() -> str:
    """``<version>+g<commit>[.dirty]`` when the package runs from a git checkout, else the package version.

    An installed wheel may sit in a virtual environment inside some other checkout: the commit is only
    taken when git tracks this very file, so such an install reports its own version.
    """
    try:
        _git("ls-files", "--error-unmatch", Path(__file__).name)
        sha = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return __version__
    return f"{__version__}+g{sha}{'.dirty' if dirty else ''}"
