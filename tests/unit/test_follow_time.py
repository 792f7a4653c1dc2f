"""A follower's own time: every call's wall time measured and summed up per follower, a budget, the
real-loop mode (a late answer holds the previous targets for the periods it overran; durations injected,
not slept), the per-call limit, Ctrl-C keeping what had finished, and the start-up calibration's levels
reported with a low-contrast warning."""

import json

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.config import load_config
from opencsi.registry import build_follower
from opencsi.workbench.drive import StepRules, drive_floor, step_times
from tests.unit.test_follow_cli import FLOOR, USER

PERIOD_S = 0.01  # [survey] loop_period_s's default


class Ticks:
    """A timer whose every call pair (before, after a step) is ``per_call_s`` apart."""

    def __init__(self, per_call_s: float) -> None:
        self.t, self.n, self.per_call_s = 0.0, 0, per_call_s

    def __call__(self) -> float:
        self.n += 1
        if self.n % 2 == 0:
            self.t += self.per_call_s
        return self.t


@pytest.fixture
def cfg(tmp_path):
    (tmp_path / "floor.toml").write_text(FLOOR)
    return load_config(tmp_path / "floor.toml")


def drive(cfg, rules=None):
    (run,) = drive_floor(cfg, build_follower(cfg), "pid", rules=rules)
    return run


def test_the_default_mode_measures_each_call_and_drives_as_if_the_follower_were_instant(cfg):
    plain = drive(cfg)
    slow = drive(cfg, StepRules(timer=Ticks(0.035)))  # 3.5 control periods a call, reported only
    assert np.array_equal(plain.trajectory, slow.trajectory)  # the world stays deterministic
    assert slow.completed and slow.late_steps == 0
    t = step_times(slow.step_s, PERIOD_S)
    assert t["calls"] == len(slow.step_s) > 10
    assert t["median_s"] == pytest.approx(0.035) and t["max_s"] == pytest.approx(0.035)
    assert t["over_budget"] == t["calls"]


def test_the_real_loop_mode_holds_the_previous_targets_for_the_periods_a_late_call_overran(cfg):
    plain = drive(cfg)
    late = drive(cfg, StepRules(real_loop=True, timer=Ticks(0.035)))
    calls, steps = len(late.step_s), len(late.trajectory)
    # each call took 3.5 periods: its answer lands 3 steps later, the follower not asked meanwhile
    assert late.late_steps == calls and abs(calls - steps / 4) <= 2
    targets = late.trajectory[:, 9:11]
    changes = np.flatnonzero(np.any(np.diff(targets, axis=0) != 0, axis=1))
    assert np.all(np.diff(changes) >= 4)  # targets change at most every fourth step
    assert not np.array_equal(plain.trajectory[: len(late.trajectory)], late.trajectory)
    # a call within its budget is on time: the same run as the default mode's
    on_time = drive(cfg, StepRules(real_loop=True, timer=Ticks(0.004)))
    assert np.array_equal(on_time.trajectory, plain.trajectory) and on_time.late_steps == 0


def test_a_call_over_the_per_call_limit_stops_the_line_with_a_clear_error(cfg):
    run = drive(cfg, StepRules(timer=Ticks(6.0)))
    assert not run.completed and len(run.step_s) == 1
    assert "follower 'pid' took 6.00 s for step 1" in run.error and "--step-limit-s" in run.error


INTERRUPTING = (
    USER
    + """

class Interrupting(Mine):
    def step(self, reading):
        self.n = getattr(self, "n", 0) + 1
        if self.n == 40:
            raise KeyboardInterrupt  # Ctrl-C while the follower runs
        return super().step(reading)
"""
)


def test_ctrl_c_keeps_the_metrics_and_trajectories_finished_so_far_marked_interrupted(tmp_path, capsys):
    (tmp_path / "floor.toml").write_text(FLOOR)
    (tmp_path / "mine.py").write_text(INTERRUPTING)
    out = tmp_path / "out"
    rc = main(
        ["follow", "--config", str(tmp_path / "floor.toml"), "--out", str(out), "--no-progress"]
        + [
            "--follower",
            "pid",
            "--follower",
            f"{tmp_path / 'mine.py'}:Interrupting",
            "--follower",
            "original",
        ]
    )
    assert rc == 130 and "interrupted; kept what had finished" in capsys.readouterr().err
    m = json.loads((out / "metrics.json").read_text())
    mine = f"{tmp_path / 'mine.py'}:Interrupting"
    assert m["interrupted"] and set(m["followers"]) == {"pid", mine}  # original never started
    assert m["followers"]["pid"]["summary"]["completed"]
    (line,) = m["followers"][mine]["lines"]
    assert line["interrupted"] and not line["completed"] and line["ended"] == "interrupted (Ctrl-C)"
    (csv,) = (out / "trajectories").glob("*Interrupting_floor_short.csv")
    traj = csv.read_text().splitlines()
    assert len(traj) == 1 + 39  # the header and the 39 steps before the interrupted call
    assert (out / "report.html").is_file()


def test_the_calibration_and_step_times_are_reported_and_low_contrast_is_warned_of(tmp_path, capsys):
    cv2 = pytest.importorskip("cv2")
    img = np.full((500, 900), 200, np.uint8)  # grey 110 tape on a grey 200 floor
    cv2.line(img, (100, 250), (800, 250), 110, 19, cv2.LINE_AA)
    cv2.imwrite(str(tmp_path / "grey.png"), img)
    (tmp_path / "grey.toml").write_text('[floor]\nimage = "grey.png"\npixel_m = 0.001\n')
    out = tmp_path / "out"
    rc = main(
        ["follow", "--floor", str(tmp_path / "grey.toml"), "--follower", "original", "--out", str(out)]
        + ["--no-progress", "--no-report"]
    )
    text = capsys.readouterr().out
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    cal = m["followers"]["original"]["floors"]["grey"]["calibration"]
    assert all(w > b for w, b in zip(cal["white"], cal["black"], strict=True))
    assert all(0.5 <= c < 0.7 for c in cal["contrast"]) and cal["low_contrast"] == ["left", "right"]
    assert "calibration on grey: left white" in text and "warning: the tape's contrast" in text
    (line,) = m["followers"]["original"]["lines"]
    assert not line["completed"] and line["ended"].startswith("left the line: ")  # it says why
    assert line["ended"] in text
    t = m["followers"]["original"]["step_time_s"]
    assert t["calls"] > 0 and t["budget_s"] == PERIOD_S and t["median_s"] <= t["p99_s"] <= t["max_s"]
    assert f"original: {t['calls']} calls, median" in text


def test_a_two_second_a_step_follower_is_reported_and_in_the_real_loop_scored_late(cfg):
    free = drive(cfg, StepRules(timer=Ticks(2.0)))  # reported, the world waiting for it
    assert free.completed and step_times(free.step_s, PERIOD_S)["median_s"] == pytest.approx(2.0)
    late = drive(cfg, StepRules(real_loop=True, timer=Ticks(2.0)))
    # each answer lands 199 periods late: the robot drives on old targets, and is scored so
    assert late.late_steps == len(late.step_s) and len(late.trajectory) >= 199 * (len(late.step_s) - 1)
    assert late.cross_track_rms_m > 5 * free.cross_track_rms_m
