"""The follower seam: the original follower, the guard, check_follower, [follower] parameters, and the
survey driving with the configured follower."""

import dataclasses
import math

import pytest

from opencsi.acquisition.follower import Calibration, PidFollower
from opencsi.acquisition.guard import GuardedFollower
from opencsi.acquisition.original import OriginalFollower
from opencsi.config import Config, FloorConfig, FollowerConfig, LineConfig, SurveyConfig, parse_config
from opencsi.errors import FollowerError
from opencsi.parts.robot import GroundReading
from opencsi.registry import build_follower, follower_params
from opencsi.testing import ContractError, check_follower

CAL = Calibration(white=(800.0, 850.0), black=(80.0, 90.0))


def r(left, right, t=0.0):
    return GroundReading(left, right, t)


def test_the_original_steers_by_its_fixed_levels_one_tick_late_as_the_host_loop_did():
    f = OriginalFollower()
    f.reset(CAL)
    assert f.step(r(850, 100)) == (100, 100)  # the first tick sees the initial [0, 0]
    assert f.step(r(850, 100)) == (150, 50)  # left above 300: delta = |850 - 900| * 1
    assert f.step(r(100, 920)) == (150, 50)  # still the previous reading
    assert f.step(r(100, 920)) == (40, 160)  # right above 300: delta = |920 - 950| * 2
    assert f.step(r(400, 900)) == (40, 160)
    assert f.step(r(100, 100)) == (200, 0)  # left wins: delta = min(500, 100)
    assert f.step(r(100, 100)) == (100, 100)  # both on the tape: straight at the base speed


def test_the_originals_dead_reckoning_keeps_its_published_factor_four():
    f = OriginalFollower()
    f.reset(CAL)
    f.ground = (900 - 40, 0)  # left 860: delta 40 -> targets 140 / 60
    f.step(r(0, 0))
    dr = f.dead_reckoning
    w = 9.53 / 500
    assert dr.x_cm == pytest.approx(1.91 * (140 + 60) * w / 2 * 0.01)
    assert dr.heading_rad == pytest.approx(1.91 / (4 * 10.1) * (140 - 60) * w * 0.01)


def test_the_builtins_pass_check_follower():
    check_follower(PidFollower())
    check_follower(OriginalFollower())
    check_follower(build_follower(Config()))


class Returns:
    def __init__(self, value):
        self.value = value

    def reset(self, calibration):
        pass

    def step(self, reading):
        return self.value


class Raises(Returns):
    def step(self, reading):
        raise ZeroDivisionError("boom")


@pytest.mark.parametrize(
    ("follower", "words"),
    [
        (Returns((100.0, 100)), "float, not an integer"),
        (Returns((math.nan, 100)), "nan"),
        (Returns((100, 501)), "outside ±500"),
        (Returns(100), "not a pair"),
        (Raises(0), "ZeroDivisionError: boom"),
    ],
)
def test_check_follower_names_the_call_and_the_value_that_broke_the_contract(follower, words):
    with pytest.raises(ContractError, match="step") as e:
        check_follower(follower)
    assert words in str(e.value)


def test_check_follower_rejects_a_follower_that_steers_away_from_the_tape():
    class Away:
        def reset(self, calibration):
            self.cal = calibration

        def step(self, reading):
            nl, nr = self.cal.normalise(reading)
            return (100, 160) if nl > nr else (160, 100) if nr > nl else (100, 100)

    with pytest.raises(ContractError, match="wrong way"):
        check_follower(Away())


def test_check_follower_rejects_a_follower_that_never_steers():
    with pytest.raises(ContractError, match="does not steer towards the tape with the tape to the right"):
        check_follower(Returns((100, 100)))


def test_check_follower_rejects_a_follower_that_steers_towards_the_tape_from_one_side_only():
    class OneSided:
        def reset(self, calibration):
            self.cal = calibration

        def step(self, reading):
            nl, nr = self.cal.normalise(reading)
            return (160, 100) if nl > nr + 0.2 else (100, 100)  # turns right, never left

    with pytest.raises(ContractError, match="never turn it left"):
        check_follower(OneSided())


def test_check_follower_rejects_hidden_randomness():
    import random

    class Noisy(Returns):
        def step(self, reading):
            return (random.randint(90, 110), 100)

    with pytest.raises(ContractError, match="not repeatable"):
        check_follower(Noisy(None))


def test_the_guard_names_the_follower_the_step_and_the_value():
    g = GuardedFollower(Returns((100, math.inf)), "my.py:Bad")
    g.reset(CAL)
    with pytest.raises(FollowerError) as e:
        g.step(r(300, 400, 1.25))
    msg = str(e.value)
    assert "'my.py:Bad'" in msg and "step 1" in msg and "t = 1.25 s" in msg and "inf" in msg


def test_the_guards_time_counts_from_the_reset_and_a_raise_names_the_users_file_and_line(tmp_path):
    from opencsi.parts import plugins

    src = tmp_path / "users_follower.py"
    src.write_text(
        "class Mine:\n"
        "    def reset(self, calibration):\n"
        "        pass\n"
        "\n"
        "    def step(self, reading):\n"
        "        return self.helper(reading)\n"
        "\n"
        "    def helper(self, reading):\n"
        "        raise KeyError('gain')\n"
    )
    follower = plugins.load("follower", f"{src}:Mine")()
    g = GuardedFollower(follower, "users_follower.py:Mine")
    g.reset(CAL, t0_s=5.0)  # the line starts 5 s after the rig (the start-up calibration before it)
    with pytest.raises(FollowerError) as e:
        g.step(r(300, 400, 8.02))
    msg = str(e.value)
    assert "t = 3.02 s" in msg and f"at {src}:9 in helper" in msg and "KeyError: 'gain'" in msg


def test_numpy_integers_pass_the_guard_as_ints():
    import numpy as np

    g = GuardedFollower(Returns((np.int64(120), np.int16(80))), "np")
    assert g.step(r(1, 2)) == (120, 80) and all(type(v) is int for v in g.step(r(1, 2)))


def test_pid_takes_the_survey_gains_unless_the_follower_table_gives_them():
    cfg = parse_config({"survey": {"kp": 42.0, "speed": 90}, "follower": {"kd": 7.0}})
    assert follower_params(cfg) == {"base_speed": 90, "kp": 42.0, "ki": 0.0, "kd": 7.0, "max_turn": 80.0}
    f = build_follower(cfg)
    assert (f.params.kp, f.params.kd, f.params.base_speed) == (42.0, 7.0, 90)
    orig = parse_config({"survey": {"kp": 42.0}, "follower": {"kind": "original", "base_speed": 120}})
    assert follower_params(orig) == {"base_speed": 120}


def test_a_parameter_the_follower_does_not_take_is_named_with_the_ones_it_does():
    from opencsi.parts.plugins import PluginError

    cfg = parse_config({"follower": {"kind": "original", "kp": 3.0}})
    msg = r"follower\.kp: not a parameter of OriginalFollower.*threshold_left"
    with pytest.raises(PluginError, match=msg):
        build_follower(cfg)


STRAIGHT = Config(
    floor=FloorConfig(lines=(LineConfig(points=((0.5, 1.0), (0.9, 1.0)), name="a"),)),
    survey=SurveyConfig(step_m=0.1, subframes_per_stop=2),
)


def _survey(config, tmp_path, follower=None):
    from opencsi.acquisition.survey import Survey
    from tests.unit.test_survey import make_rig

    with make_rig(config) as rig:
        s = Survey(rig.robot, rig.radio, rig.clock, config, tmp_path / "map", follower=follower)
        try:
            return s, s.run(), rig.robot.targets
        except FollowerError as exc:
            return s, exc, rig.robot.targets


def test_the_survey_drives_with_the_configured_follower(tmp_path):
    cfg = dataclasses.replace(STRAIGHT, follower=FollowerConfig(kind="original"))
    s, res, _ = _survey(cfg, tmp_path)
    assert isinstance(s.follower.follower, OriginalFollower)
    assert sorted(res.recorded) == list(range(5))


def test_a_survey_follower_that_returns_nan_stops_the_robot_with_its_name_and_step(tmp_path):
    class NanLater:
        def reset(self, calibration):
            self.n = 0

        def step(self, reading):
            self.n += 1
            return (100, 100) if self.n < 200 else (math.nan, 100)

    s, err, targets = _survey(STRAIGHT, tmp_path, follower=NanLater())
    assert isinstance(err, FollowerError) and "step 200" in str(err) and "nan" in str(err)
    assert targets == (0, 0)
    import json

    stops = json.loads((tmp_path / "map" / "manifest.json").read_text())["stops"]
    assert stops  # the stops before the error are logged
