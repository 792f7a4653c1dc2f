"""Open a page in headless Chromium (Debian ``chromium``), for report tests."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
#: flags for a closed network and a root user (see the env notes: background networking is refused here)
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--enable-logging=stderr",
    "--v=0",
]


def render(html_path: Path, png_path: Path, width: int = 1200, height: int = 2400) -> tuple[str, str]:
    """Screenshot ``html_path`` into ``png_path``; return (DOM as Chromium parsed it, Chromium's log)."""
    with tempfile.TemporaryDirectory() as profile:
        url = Path(html_path).resolve().as_uri()
        shot = subprocess.run(
            [
                CHROMIUM,
                *FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={width},{height}",
                f"--screenshot={png_path}",
                url,
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        dom = subprocess.run(
            [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--dump-dom", url],
            capture_output=True,
            text=True,
            timeout=120,
        )
    if shot.returncode != 0 or dom.returncode != 0:
        raise RuntimeError(f"chromium failed: {shot.stderr[-2000:]}{dom.stderr[-2000:]}")
    return dom.stdout, shot.stderr + dom.stderr


def console_errors(log: str) -> list[str]:
    """Lines of Chromium's log that report a page error (console errors, failed loads)."""
    return [
        ln
        for ln in log.splitlines()
        if ("CONSOLE" in ln and "ERROR" in ln) or ("net::ERR_" in ln and "file://" in ln)
    ]
