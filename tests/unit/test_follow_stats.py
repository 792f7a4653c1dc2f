"""Followers under the statistics layer's rules: a follower's error is a FAIL with its message in every
table and in report.md; a multi-seed suite keeps every seed's metrics and trajectories, a row shows the
seeds' spread and a failing row the failing seed's own numbers; tune prints mm as follow does."""

import json

import pytest

from opencsi.commands.cli import main
from tests.unit.test_follow_cli import FLOOR
from tests.unit.test_follow_cli import USER as FOLLOW_USER

# the follow tests' floor and proportional follower, and two that raise
USER = (
    FOLLOW_USER
    + '''
class Raises(Mine):
    def step(self, reading):
        self.n = getattr(self, "n", 0) + 1
        if self.n >= 200:
            raise RuntimeError("motor table lost at step 200")
        return super().step(reading)


class SecondSeedRaises(Mine):
    """Raises on the second seed only: the suite runs here seed by seed, two one-line floors a seed."""

    resets = 0

    def reset(self, calibration):
        super().reset(calibration)
        self.seed_index = SecondSeedRaises.resets // 2
        SecondSeedRaises.resets += 1

    def step(self, reading):
        self.n = getattr(self, "n", 0) + 1
        if self.seed_index == 1 and self.n >= 150:
            raise RuntimeError("gave up on seed two")
        return super().step(reading)
'''
)

SUITE = """
[[floor]]
name = "one"
file = "one.toml"
what = "a short line"
completed = true
max_cross_track_rms_m = 0.05

[[floor]]
name = "two"
file = "two.toml"
what = "the same line, further on"
completed = true
max_cross_track_rms_m = 0.05
"""


@pytest.fixture
def setup(tmp_path):
    (tmp_path / "floor.toml").write_text(FLOOR)
    (tmp_path / "mine.py").write_text(USER)
    (tmp_path / "one.toml").write_text(FLOOR[FLOOR.index("[[floor") :])
    (tmp_path / "two.toml").write_text(FLOOR[FLOOR.index("[[floor") :].replace("0.5]", "0.7]"))
    (tmp_path / "suite.toml").write_text(SUITE)
    return tmp_path


def _follow(setup, out, *extra):
    return main(["follow", "--config", str(setup / "floor.toml"), "--out", str(out), "--no-progress", *extra])


def test_a_follower_that_raises_is_a_fail_with_its_error_in_report_md(setup, capsys):
    out = setup / "out"
    rc = _follow(setup, out, "--follower", "pid", "--follower", "mine.py:Raises")
    assert rc == 2
    md = (out / "report.md").read_text()
    assert "FAIL" in md and "motor table lost at step 200" in md
    assert "Follower errors (FAIL)" in md and "FAIL mine.py:Raises on floor" in md
    assert "| FAIL: 1 floor(s) raised |" in md and "(before the error)" in md
    printed = capsys.readouterr()
    assert "FAIL: " in printed.out and "motor table lost" in printed.out
    assert "FAIL on floor" in printed.err


def test_a_three_seed_suite_keeps_the_failing_seeds_numbers_and_trajectories(setup, capsys):
    out = setup / "s"
    rc = main(
        [
            "follow",
            "--config",
            str(setup / "floor.toml"),
            "--suite",
            "--suite-index",
            str(setup / "suite.toml"),
            "--out",
            str(out),
            "--no-progress",
            "--follower",
            "mine.py:SecondSeedRaises",
            "--seeds",
            "3",
        ]
    )
    assert rc == 2
    metrics = json.loads((out / "metrics.json").read_text())
    floors = metrics["followers"]["mine.py:SecondSeedRaises"]["floors"]
    for name, f in floors.items():
        per = {p["seed"]: p for p in f["per_seed"]}
        assert set(per) == {0, 1, 2}, name
        assert "gave up on seed two" in per[1]["summary"]["error"]
        assert not per[0]["summary"].get("error") and per[1]["lines"][0]["cross_track_rms_m"] is not None
        assert (f["seeds"]["seeds_passed"], f["seeds"]["seeds"], f["seeds"]["passed"]) == (2, 3, False)
        assert any("seed 1: the follower raised: " in w for w in f["seeds"]["why"])
    # every seed's trajectories, the failing seed's among them
    names = sorted(p.name for p in (out / "trajectories").glob("*.csv"))
    assert len(names) == 6 and any(n.endswith("_s1.csv") for n in names)
    md = (out / "report.md").read_text()
    assert "FAIL 2/3 seeds" in md and "seed 1: " in md and "gave up on seed two" in md
    assert "over 3 seeds" in md and "mm over seeds" in md
    text = capsys.readouterr().out
    assert "FAIL 2/3" in text and "(s1: " in text


def test_tune_prints_lengths_in_mm(setup, capsys):
    rc = main(
        [
            "follow",
            "tune",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(setup / "t"),
            "--no-progress",
            "--follower",
            "mine.py:Mine",
            "--param",
            "turn=20:80",
            "--trials",
            "2",
        ]
    )
    assert rc == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("best "))
    assert line.startswith("best cross_track_rms = ") and " mm with " in line
