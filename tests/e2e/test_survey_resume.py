"""A survey killed with SIGKILL mid-way and resumed gives the map of an uninterrupted run (PyBullet twin).

Runs ``opencsi survey`` as a subprocess on ``assets/floors/small.toml`` (two lines, 27 stops) with the
test-only pose radio, kills it once some stops are committed, resumes it with ``--resume`` and compares
every file with an uninterrupted run's: ``locations.json``, each stop's ce/else/info, the stop logs.
"""

import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from opencsi.config import RadioConfig, dumps_toml, load_config
from opencsi.core.paths import asset
from tests.repo import REPO_ROOT

FLOOR = asset("floors/small.toml")
#: the test-only radio, chosen by the config as any plugin radio is
RADIO = "tests.pose_radio:PoseRadio"


@pytest.fixture
def config_file(tmp_path) -> Path:
    config = load_config(FLOOR)
    path = tmp_path / "small-pose-radio.toml"
    path.write_text(dumps_toml(dataclasses.replace(config, radio=RadioConfig(kind=RADIO))))
    return path


def _cmd(config: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "opencsi",
        "survey",
        "--config",
        str(config),
        "--out",
        str(out),
        "--no-progress",
        "--no-plot",
        *extra,
    ]


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO_ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _committed(out: Path) -> int:
    try:
        return len(json.loads((out / "locations.json").read_text()))
    except (OSError, ValueError):
        return 0


@pytest.mark.slow
def test_a_survey_killed_mid_way_and_resumed_equals_an_uninterrupted_run(tmp_path, config_file):
    full, part = tmp_path / "full", tmp_path / "part"
    subprocess.run(
        _cmd(config_file, full), check=True, cwd=REPO_ROOT, env=_env(), capture_output=True, timeout=300
    )

    proc = subprocess.Popen(
        _cmd(config_file, part),
        cwd=REPO_ROOT,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        while _committed(part) < 10:
            try:
                proc.wait(timeout=0.01)  # a poll that also notices an early exit
                pytest.fail(f"the survey ended (rc {proc.returncode}) before it could be killed")
            except subprocess.TimeoutExpired:
                pass
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed_at = _committed(part)
    assert 10 <= killed_at < 27

    r = subprocess.run(
        _cmd(config_file, part, "--resume"),
        cwd=REPO_ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert f"({27 - killed_at} recorded in this run)" in r.stdout

    # positions bit for bit: the resumed run's clock stands elsewhere (no recording at the stops it skips),
    # and the odometry integrates the stamps' differences rounded to 1 ns, the same at any time
    lf, lp = (json.loads((d / "locations.json").read_text()) for d in (full, part))
    assert list(lp) == list(lf) == [str(i) for i in range(27)]
    assert lp == lf
    for kind in ("ce", "else", "info"):
        names = sorted(p.name for p in (full / kind).iterdir())
        assert names == sorted(p.name for p in (part / kind).iterdir())
        assert len(names) == 27
        for name in names:
            assert (part / kind / name).read_bytes() == (full / kind / name).read_bytes(), f"{kind}/{name}"
    mf, mp = (json.loads((d / "manifest.json").read_text()) for d in (full, part))
    for i in map(str, range(27)):
        a, b = mf["stops"][i], mp["stops"][i]
        assert a["true_pose"] == b["true_pose"], i  # the twin's physics: bit for bit
        assert (a["line"], a["k"]) == (b["line"], b["k"])
        assert b["odometry_pose"] == a["odometry_pose"], i
    assert mp["complete"] is True
