"""The worked examples of docs/extending.md are real: each file on the page is written into a folder outside
the package, passes its checker, and a survey runs with them through the command line, no project file
edited."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.repo import REPO_ROOT

DOC = REPO_ROOT / "docs" / "extending.md"
#: ``<!-- file: NAME -->`` followed by a fenced block: a file of the worked examples
FILE_BLOCK = re.compile(r"<!-- file: (?P<name>[\w.]+) -->\n```\w*\n(?P<body>.*?)\n```", re.S)


def doc_files() -> dict[str, str]:
    return {m["name"]: m["body"] + "\n" for m in FILE_BLOCK.finditer(DOC.read_text())}


@pytest.fixture
def lab(tmp_path) -> Path:
    """A folder outside the package holding every file of the page."""
    for name, body in doc_files().items():
        (tmp_path / name).write_text(body)
    return tmp_path


def run(lab: Path, *args: str, timeout_s: float = 300) -> subprocess.CompletedProcess:
    # this checkout's opencsi, whatever the venv's editable install points at
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    )
    return subprocess.run(
        [sys.executable, *args], cwd=lab, capture_output=True, text=True, env=env, timeout=timeout_s
    )


def test_the_page_holds_a_robot_a_radio_their_configs_and_checks():
    assert set(doc_files()) >= {
        "slipbot.py",
        "slip.toml",
        "check_slipbot.py",
        "losradio.py",
        "lab.toml",
        "check_lab.py",
    }


def test_the_example_robot_passes_check_robot(lab):
    r = run(lab, "check_slipbot.py")
    assert r.returncode == 0, r.stderr
    assert "SlipRobot passes check_robot" in r.stdout


def test_the_example_radio_passes_check_radio(lab):
    r = run(lab, "check_lab.py")
    assert r.returncode == 0, r.stderr
    assert "LosRadio passes check_radio" in r.stdout


def test_config_check_names_a_misspelt_parameter_and_a_run_a_bad_value(lab):
    r = run(lab, "-m", "opencsi", "config", "check", "lab.toml")
    assert r.returncode == 0 and ": ok (backend sim); a run builds:" in r.stdout, r.stderr
    assert "radio 'losradio.py:LosRadio' (" in r.stdout and "LosRadio)" in r.stdout, r.stdout
    text = (lab / "slip.toml").read_text()
    (lab / "typo.toml").write_text(text.replace("slip = 0.03", "slp = 0.03"))
    r = run(lab, "-m", "opencsi", "config", "check", "typo.toml")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert (
        "typo.toml: robot.slp: not a parameter of SlipRobot (did you mean 'slip'?); its parameters: slip"
        in (r.stderr)
    )
    (lab / "bad.toml").write_text((lab / "lab.toml").read_text().replace("slip = 0.03", "slip = 1.5"))
    r = run(lab, "-m", "opencsi", "survey", "--config", "bad.toml", "--out", "bad-map", "--no-progress")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "bad.toml: robot: SlipRobot rejected its parameters: slip must be in [0, 1), got 1.5" in r.stderr


def test_a_survey_runs_with_the_example_robot_and_radio_and_converts(lab):
    r = run(lab, "-m", "opencsi", "survey", "--config", "lab.toml", "--out", "lab-map", "--no-progress")
    assert r.returncode == 0, r.stderr
    locations = json.loads((lab / "lab-map" / "locations.json").read_text())
    # a 40 cm line, a stop every 5 cm of odometry: 7 to 9 stops (the line's ends and the slip's shortfall)
    assert 7 <= len(locations) <= 9, locations
    xs = sorted(x for x, _ in locations.values())
    assert xs[-1] - xs[0] == pytest.approx(5.0 * (len(xs) - 1) * 0.97, rel=0.15), xs
    r = run(lab, "-m", "opencsi", "convert", "lab-map", "--out", "lab-map.h5", "--no-progress")
    assert r.returncode == 0, r.stderr
    import h5py

    with h5py.File(lab / "lab-map.h5") as f:
        assert len(set(f["location_id"][:].tolist())) == len(locations)


def test_the_error_the_page_shows_for_a_misspelt_spec_is_the_one_the_cli_prints(lab):
    shown = re.search(r"<!-- output: survey with .*? -->\n```\n(.*?)\n```", DOC.read_text(), re.S)[1]
    (lab / "typo.toml").write_text((lab / "lab.toml").read_text().replace('LosRadio"', 'LosRadoi"'))
    r = run(lab, "-m", "opencsi", "survey", "--config", "typo.toml", "--out", "typo-map", "--no-progress")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert " ".join(r.stderr.split()) == " ".join(shown.replace("lab.toml", "typo.toml").split())


def test_the_page_holds_a_split_and_its_check():
    assert {"halfroom.py", "check_halfroom.py", "nearest.py", "check_nearest.py"} <= set(doc_files())


def test_every_checker_works_from_a_fresh_interpreter_with_a_name_a_spec_or_a_class(lab):
    # a fresh interpreter has imported nothing of the project: the checkers find the part tables themselves
    code = (
        "from opencsi.testing import check_channel, check_follower, check_localizer, check_split\n"
        "import importlib.util, sys\n"
        "check_localizer('nearest.py:NearestFingerprint'); print('localizer spec ok')\n"
        "check_localizer('centroid'); print('localizer name ok')\n"
        "check_follower('pid'); check_follower('original'); print('follower names ok')\n"
        "from opencsi.acquisition.follower import PidFollower\n"
        "check_follower(PidFollower); print('follower class ok')\n"
        "check_split('holes'); check_split('halfroom.py:HalfRoom'); print('split name and spec ok')\n"
        "from opencsi.experiments.splits import Spacing\n"
        "check_split(Spacing); print('split class ok')\n"
        "check_channel('image-source'); print('channel name ok')\n"
        "from opencsi.testing import ContractError, check_radio, check_robot\n"
        "for check in (check_robot, check_radio, check_follower, check_localizer, check_channel,\n"
        "              check_split):\n"
        "    try:\n"
        "        check('nowhere.py:Mine')\n"
        "    except ContractError as exc:\n"
        "        assert \"'nowhere.py:Mine' cannot be built\" in str(exc), exc\n"
        "    else:\n"
        "        raise SystemExit(f'{check.__name__} passed a spec naming no file')\n"
        "print('bad specs are contract errors ok')\n"
    )
    r = run(lab, "-c", code)
    assert r.returncode == 0, r.stderr
    for line in (
        "localizer spec",
        "localizer name",
        "follower names",
        "follower class",
        "split name and spec",
        "bad specs are contract errors",
        "split class",
        "channel name",
    ):
        assert f"{line} ok" in r.stdout, r.stdout


def test_the_example_split_passes_check_split(lab):
    r = run(lab, "check_halfroom.py")
    assert r.returncode == 0, r.stderr
    assert "HalfRoom passes check_split" in r.stdout


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_a_split_from_a_file_runs_in_the_benchmark_beside_the_built_ins(lab):
    from opencsi.localization.data import save_features
    from opencsi.localization.synthetic import synthetic_feature_set

    save_features(
        lab / "f.h5", synthetic_feature_set(n_lines=5, n_points=30, step_m=0.02, snapshots=2, seed=3)
    )
    r = run(
        lab,
        "-m",
        "opencsi",
        "benchmark",
        "--map",
        "room=f.h5",
        "--split",
        "random-tp",
        "--split",
        "halfroom.py:HalfRoom:20",
        "--model",
        "knn",
        "--model",
        "centroid",
        "--out",
        "bench",
        "--workers",
        "1",
    )
    assert r.returncode == 0, r.stderr
    board = json.loads((lab / "bench" / "leaderboard.json").read_text())
    text = json.dumps(board)
    assert "half-room:20" in text and "random-tp" in text
    r = run(
        lab,
        "-m",
        "opencsi",
        "benchmark",
        "--map",
        "room=f.h5",
        "--split",
        "halfroom.py:Nope",
        "--model",
        "knn",
        "--out",
        "bench2",
        "--workers",
        "1",
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and "has no attribute 'Nope'" in r.stderr
