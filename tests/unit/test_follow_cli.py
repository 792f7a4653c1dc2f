"""``opencsi follow``: a user's follower from a file scored beside the built-ins, the files it writes,
bad followers and bad specs, videos, tuning and the floor suite."""

import json
import math
import subprocess
import sys

import pytest

from opencsi.commands.cli import main

FLOOR = """
[robot]
url = "sim://ideal"

[survey]
step_m = 0.05

[[floor.lines]]
name = "short"
points = [[0.5, 0.5], [0.65, 0.5], [0.75, 0.55]]
"""

USER = '''
class Mine:
    """A proportional follower in a few lines."""

    def __init__(self, speed=90, turn=60.0):
        self.speed, self.turn = speed, turn

    def reset(self, calibration):
        self.cal = calibration

    def step(self, reading):
        left, right = self.cal.normalise(reading)
        u = round(self.turn * (left - right))
        return self.speed + u, self.speed - u


class NanLater(Mine):
    def step(self, reading):
        self.n = getattr(self, "n", 0) + 1
        return (float("nan"), 100) if self.n >= 300 else super().step(reading)
'''


@pytest.fixture
def setup(tmp_path):
    (tmp_path / "floor.toml").write_text(FLOOR)
    (tmp_path / "mine.py").write_text(USER)
    return tmp_path


def test_a_follower_from_a_file_is_scored_beside_the_builtins(setup, capsys):
    out = setup / "out"
    rc = main(
        [
            "follow",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(out),
            "--no-progress",
            "--follower",
            "pid",
            "--follower",
            "original",
            "--follower",
            f"{setup / 'mine.py'}:Mine",
        ]
    )
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["followers"]) == {"pid", "original", f"{setup / 'mine.py'}:Mine"}
    for f in m["followers"].values():
        line = f["lines"][0]
        assert set(line) >= {
            "line",
            "completed",
            "cross_track_rms_m",
            "cross_track_max_m",
            "lost_line_events",
            "distance_m",
            "duration_s",
            "odometry_end_error_m",
        }
        assert line["line"] == "short" and set(f["summary"]) >= set(line) - {"line", "ended"}  # ended: words
    pid = m["followers"]["pid"]["lines"][0]
    assert (
        pid["completed"]
        and pid["cross_track_rms_m"] < 0.005
        and pid["distance_m"] == pytest.approx(0.262, abs=0.01)
    )
    csv = (out / "trajectories" / "Mine_floor_short.csv").read_text().splitlines()
    assert csv[0].startswith("t_s,true_x_m,true_y_m,true_yaw_rad,odo_x_m") and len(csv) > 100
    assert (out / "report.html").stat().st_size > 10_000 and "Mine" in (out / "report.md").read_text()
    assert m["seed"] == 0 and m["code_version"]


def test_a_follower_that_returns_nan_exits_2_naming_it_and_keeps_the_trajectory(setup, capsys):
    out = setup / "out"
    rc = main(
        [
            "follow",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(out),
            "--no-progress",
            "--no-report",
            "--follower",
            "mine.py:NanLater",
        ]
    )
    err = capsys.readouterr().err
    assert rc == 2
    assert "'" in err and "NanLater" in err and "step 300" in err and "nan" in err
    rows = (out / "trajectories" / "NanLater_floor_short.csv").read_text().splitlines()
    assert len(rows) == 300  # the header and the 299 good steps
    line = json.loads((out / "metrics.json").read_text())["followers"]["mine.py:NanLater"]["lines"][0]
    assert not line["completed"] and "step 300" in line["error"]


def test_a_spec_that_does_not_import_exits_2_naming_it_without_a_traceback(setup):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "opencsi.commands.cli",
            "follow",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(setup / "o"),
            "--follower",
            "no_such_module_xyz:F",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2, r.stderr
    assert "no_such_module_xyz:F" in r.stderr and "Traceback" not in r.stderr


def test_gui_without_a_display_is_a_clear_error(setup, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rc = main(["follow", "--config", str(setup / "floor.toml"), "--out", str(setup / "o"), "--gui"])
    assert rc == 2 and "needs a display" in capsys.readouterr().err


def test_the_suite_has_ten_or_more_floors_each_a_valid_config_with_criteria():
    from opencsi.config import load_config
    from opencsi.workbench.suite import load_suite

    floors = load_suite()
    assert len(floors) >= 10
    names = {f.name for f in floors}
    assert {
        "bend-10cm",
        "bend-20cm",
        "bend-30cm",
        "s-bend",
        "corner-90",
        "gap-2cm",
        "x-crossing",
        "worn-tape",
        "grey-floor",
        "glossy-floor",
        "tape-12mm",
        "tape-30mm",
        "ambient-ir",
    } <= names
    for f in floors:
        load_config(f.path, environ={})
        assert f.what and f.criteria


@pytest.mark.slow
def test_the_original_fails_the_gap_and_worn_floors_where_pid_passes_in_the_pybullet_twin(tmp_path, capsys):
    rc = main(
        [
            "follow",
            "--suite",
            "--floor",
            "gap-2cm",
            "--floor",
            "worn-tape",
            "--follower",
            "pid",
            "--follower",
            "original",
            "--out",
            str(tmp_path),
            "--no-progress",
            "--no-report",
        ]
    )
    assert rc == 0
    floors = {
        (lab, fl): v["passed"]
        for lab, f in json.loads((tmp_path / "metrics.json").read_text())["followers"].items()
        for fl, v in f["floors"].items()
    }
    assert floors == {
        ("pid", "gap-2cm"): True,
        ("pid", "worn-tape"): True,
        ("original", "gap-2cm"): False,
        ("original", "worn-tape"): False,
    }
    assert "passed" in capsys.readouterr().out


@pytest.mark.slow
def test_video_of_a_user_follower_decodes(setup):
    from opencsi.workbench.video import decode_frames

    cfg = setup / "floor.toml"
    cfg.write_text(FLOOR.replace('url = "sim://ideal"', 'url = "sim://"'))
    out = setup / "out"
    rc = main(
        [
            "follow",
            "--config",
            str(cfg),
            "--out",
            str(out),
            "--no-progress",
            "--no-report",
            "--video",
            "--follower",
            "mine.py:Mine",
            "--video-renderer",
            "tinyrenderer",
            "--video-fps",
            "5",
        ]
    )
    assert rc == 0
    n, size, first = decode_frames(out / "Mine_floor_short.mp4")
    sim_s = json.loads((out / "metrics.json").read_text())["followers"]["mine.py:Mine"]["lines"][0][
        "duration_s"
    ]
    assert size == (320, 240) and abs(n - 5 * sim_s) <= 2
    assert first.std() > 5  # not a blank frame: the floor, the tape and the robot


def test_tune_finds_parameters_and_writes_a_follower_snippet(setup, capsys):
    out = setup / "tune"
    rc = main(
        [
            "follow",
            "tune",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(out),
            "--no-progress",
            "--follower",
            "mine.py:Mine",
            "--param",
            "turn=5:80",
            "--param",
            "speed=60:140:int",
            "--trials",
            "4",
            "--seed",
            "3",
        ]
    )
    assert rc == 0
    snippet = (out / "best.toml").read_text()
    import tomllib

    table = tomllib.loads(snippet)["follower"]
    assert (
        table["kind"].endswith("mine.py:Mine")
        and 5 <= table["turn"] <= 80
        and isinstance(table["speed"], int)
    )
    trials = json.loads((out / "trials.json").read_text())["trials"]
    best = min(trials, key=lambda t: t["value"])
    assert len(trials) == 4 and best["value"] < 0.01  # completed: no penalty
    assert (
        table["turn"] == pytest.approx(best["params"]["turn"], rel=1e-5)
        and table["speed"] == best["params"]["speed"]
    )
    assert (out / "search.png").stat().st_size > 5000
    # the snippet is a follower the workbench runs
    rc = main(
        [
            "follow",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(setup / "o2"),
            "--no-progress",
            "--no-report",
            "--follower",
            str(out / "best.toml"),
        ]
    )
    assert rc == 0
    assert math.isfinite(
        json.loads((setup / "o2" / "metrics.json").read_text())["followers"]["best"]["summary"][
            "cross_track_rms_m"
        ]
    )


def test_a_bad_param_range_exits_2(setup, capsys):
    rc = main(
        [
            "follow",
            "tune",
            "--config",
            str(setup / "floor.toml"),
            "--out",
            str(setup / "t"),
            "--param",
            "kp=9:1",
        ]
    )
    assert rc == 2 and "LOW < HIGH" in capsys.readouterr().err


@pytest.mark.slow
def test_tune_on_a_local_ray_writes_the_best_of_its_trials(setup, capsys):
    """Two workers on a local Ray (sized for CI's 2 cores: the kinematic twin, a 20 cm line, 2 trials in
    one batch); the same search on the local pool finds the same best."""
    pytest.importorskip("ray", reason="ray is not installed (pip install 'opencsi-twin[distributed]')")
    pytest.importorskip("optuna", reason="optuna is not installed (pip install 'opencsi-twin[gym]')")
    import tomllib

    args = [
        "follow",
        "tune",
        "--config",
        str(setup / "floor.toml"),
        "--no-progress",
        "--follower",
        "pid",
        "--param",
        "kp=20:120",
        "--trials",
        "2",
        "--workers",
        "2",
        "--seed",
        "5",
    ]
    assert main([*args, "--out", str(setup / "ray"), "--executor", "ray"]) == 0
    assert main([*args, "--out", str(setup / "local")]) == 0
    best = {k: tomllib.loads((setup / k / "best.toml").read_text())["follower"] for k in ("ray", "local")}
    assert best["ray"]["kind"] == "pid" and 20 <= best["ray"]["kp"] <= 120
    assert best["ray"] == best["local"]
    trials = json.loads((setup / "ray" / "trials.json").read_text())["trials"]
    assert len(trials) == 2 and all(math.isfinite(t["value"]) for t in trials)


def test_a_followers_error_gives_line_time_as_the_csv_the_users_line_and_the_floor(setup, capsys):
    (setup / "late.py").write_text(
        "class Late:\n"
        "    def reset(self, calibration):\n"
        "        self.cal, self.n = calibration, 0\n"
        "\n"
        "    def step(self, reading):\n"
        "        self.n += 1\n"
        "        if self.n >= 300:\n"
        "            raise RuntimeError('late')\n"
        "        left, right = self.cal.normalise(reading)\n"
        "        u = round(60 * (left - right))\n"
        "        return 90 + u, 90 - u\n"
    )
    out = setup / "out"
    args = ["follow", "--config", str(setup / "floor.toml"), "--out", str(out), "--no-progress"]
    rc = main([*args, "--no-report", "--follower", "late.py:Late", "--floor", "bend-10cm"])
    err = capsys.readouterr().err
    assert rc == 2 and "on floor 'bend-10cm'" in err
    assert f"at {(setup / 'late.py').resolve()}:8 in step" in err and "RuntimeError: late" in err
    rows = (out / "trajectories" / "Late_bend-10cm_bend.csv").read_text().splitlines()
    last_t_s = float(rows[-1].split(",")[0])
    # the error's time is the line's, as the CSV's t_s (the start-up calibration before it not counted)
    assert f"t = {last_t_s + 0.01:.2f} s" in err


def test_floor_names_a_built_in_floor_as_in_the_survey_and_reaches_suite_floors(setup, capsys):
    from opencsi.core.paths import builtin_names

    assert {"curve", "paper", "s-bend", "x-crossing"} <= set(builtin_names("floor"))
    out = setup / "out"
    args = [
        "follow",
        "--config",
        str(setup / "floor.toml"),
        "--out",
        str(out),
        "--no-progress",
        "--no-report",
    ]
    assert main([*args, "--floor", "curve", "--floor", "x-crossing"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert [ln["line"] for ln in m["followers"]["pid"]["lines"]] == ["curve", "across", "along"]
    assert m["followers"]["pid"]["summary"]["completed"]
    assert main([*args, "--floor", "no-such-floor"]) == 2
    assert "not a built-in floor (built-in: ambient-ir" in capsys.readouterr().err


def test_the_follow_help_names_the_files_where_they_are_written(capsys):
    with pytest.raises(SystemExit):
        main(["follow", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "DIR/FOLLOWER_FLOOR_LINE.mp4" in text and "DIR/videos" not in text and "s-bend" in text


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
def suite(setup):
    (setup / "one.toml").write_text(FLOOR[FLOOR.index("[[floor") :])
    (setup / "two.toml").write_text(FLOOR[FLOOR.index("[[floor") :].replace("0.5]", "0.7]"))
    (setup / "suite.toml").write_text(SUITE)
    return setup


def test_a_floor_passes_over_seeds_only_when_every_seed_passes():
    from opencsi.workbench.suite import judge_seeds

    good = {"completed": True, "cross_track_rms_m": 0.01}
    bad = {"completed": False, "lines_completed": 0, "lines": 1, "cross_track_rms_m": 0.01}
    v = judge_seeds([(0, good), (1, bad), (2, good)], {"completed": True})
    assert (v["passed"], v["seeds_passed"], v["seeds"]) == (False, 2, 3)
    assert v["why"] == ["seed 1: 0 of 1 lines completed"]
    assert judge_seeds([(0, good), (1, bad)], {"completed": True}, required_share=0.5)["passed"]


def test_the_suite_on_several_seeds_counts_passes_per_floor(suite, capsys):
    out = suite / "s"
    args = [
        "follow",
        "--config",
        str(suite / "floor.toml"),
        "--suite",
        "--suite-index",
        str(suite / "suite.toml"),
    ]
    rc = main(
        [
            *args,
            "--out",
            str(out),
            "--no-progress",
            "--no-report",
            "--follower",
            "mine.py:Mine",
            "--seeds",
            "3",
        ]
    )
    assert rc == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["seeds"] == [0, 1, 2]
    floors = metrics["followers"]["mine.py:Mine"]["floors"]
    assert {n: (f["seeds"]["seeds_passed"], f["seeds"]["seeds"]) for n, f in floors.items()} == {
        "one": (3, 3),
        "two": (3, 3),
    }
    text = capsys.readouterr().out
    assert "pass 3/3" in text and "passes on every seed" in text
    # trajectories of the first seed only
    assert len(list((out / "trajectories").glob("*.csv"))) == 2


def test_tune_over_seeds_rescores_the_best_on_held_out_seeds(suite, capsys):
    out = suite / "t"
    rc = main(
        [
            "follow",
            "tune",
            "--config",
            str(suite / "floor.toml"),
            "--suite",
            "--suite-index",
            str(suite / "suite.toml"),
            "--out",
            str(out),
            "--no-progress",
            "--follower",
            "mine.py:Mine",
            "--param",
            "turn=20:80",
            "--trials",
            "2",
            "--seeds",
            "2",
            "--holdout-seeds",
            "2",
        ]
    )
    assert rc == 0
    trials = json.loads((out / "trials.json").read_text())
    assert trials["seeds"] == [0, 1] and trials["holdout"]["seeds"] == [2, 3]
    assert all(set(t["per_seed"]) == {"0", "1"} and t["worst"] >= t["value"] for t in trials["trials"])
    assert (
        "mean over 2 noise seeds" in trials["objective_is"]
        and "per floor not completed" in trials["objective_is"]
    )
    best = (out / "best.toml").read_text()
    assert "# search: seeds 0-1: mean" in best and "# held out: seeds 2-3 (never seen by the search)" in best
    assert "# held out: one: passed 2 of 2 seeds" in best and "# held out: two: passed 2 of 2 seeds" in best
    assert "held-out seeds 2-3" in capsys.readouterr().out
