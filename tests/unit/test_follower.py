"""The line follower, the start-up calibration and the lost-line watch: pure functions."""

import numpy as np
import pytest

from opencsi.acquisition.calibration import calibration_from_samples
from opencsi.acquisition.follower import (
    Calibration,
    FollowerParams,
    FollowerState,
    LineWatch,
    follow,
    watch,
)
from opencsi.errors import SurveyError
from opencsi.parts.robot import GroundReading

CAL = Calibration(white=(800.0, 900.0), black=(80.0, 100.0))


def test_a_centred_tape_gives_equal_targets_at_the_base_speed():
    g = GroundReading(440, 500, 0.0)  # both sensors half way between their own black and white
    (left, right), _ = follow(g, CAL, FollowerState(), FollowerParams(base_speed=100))
    assert (left, right) == (100, 100)


def test_tape_under_the_right_sensor_turns_the_robot_right():
    g = GroundReading(800, 100, 0.0)  # left white, right black: the tape is to the right
    (left, right), _ = follow(g, CAL, FollowerState(), FollowerParams(base_speed=100))
    assert left > 100 > right


def test_tape_under_the_left_sensor_turns_the_robot_left():
    g = GroundReading(80, 900, 0.0)
    (left, right), _ = follow(g, CAL, FollowerState(), FollowerParams(base_speed=100))
    assert left < 100 < right


def test_the_steering_term_is_clipped_to_max_turn():
    g = GroundReading(800, 100, 0.0)
    (left, right), _ = follow(g, CAL, FollowerState(), FollowerParams(base_speed=100, kp=1000, max_turn=30))
    assert (left, right) == (130, 70)


def test_the_integral_accumulates_error_over_time_and_the_derivative_reacts_to_change():
    params = FollowerParams(base_speed=100, kp=0.0, ki=10.0, kd=0.0)
    st = FollowerState()
    _, st = follow(GroundReading(800, 100, 0.0), CAL, st, params)
    (l1, _), st = follow(GroundReading(800, 100, 0.5), CAL, st, params)
    (l2, _), st = follow(GroundReading(800, 100, 1.0), CAL, st, params)
    assert st.integral == pytest.approx(1.0)
    assert 100 < l1 < l2
    (ld, _), _ = follow(
        GroundReading(800, 100, 1.1),
        CAL,
        FollowerState(0.0, 0.0, 1.0),
        FollowerParams(kp=0.0, kd=1.0, max_turn=1e9),
    )
    assert ld == 100 + 10  # error jumped 0 -> 1 in 0.1 s


def test_readings_are_normalised_per_sensor_and_clipped():
    assert CAL.normalise(GroundReading(80, 900, 0)) == (0.0, 1.0)
    assert CAL.normalise(GroundReading(2000, -5, 0)) == (1.0, 0.0)


def test_a_calibration_whose_white_is_not_above_black_is_refused_with_the_remedy():
    with pytest.raises(SurveyError, match="place the robot"):
        Calibration(white=(100.0, 900.0), black=(100.0, 80.0))


def test_calibration_from_a_sweep_takes_robust_extremes_per_sensor():
    rng = np.random.default_rng(0)
    left = np.concatenate([rng.normal(80, 5, 200), rng.normal(800, 5, 200), [5000.0]])
    right = np.concatenate([rng.normal(100, 5, 200), rng.normal(900, 5, 200), [-50.0]])
    cal = calibration_from_samples(np.column_stack([left, right]))
    assert cal.black[0] == pytest.approx(80, abs=15) and cal.white[0] == pytest.approx(800, abs=15)
    assert cal.black[1] == pytest.approx(100, abs=15) and cal.white[1] == pytest.approx(900, abs=15)


def test_the_tape_counts_as_gone_only_after_off_tape_m_of_white_travel():
    st = LineWatch()
    gone, st = watch(True, 1.00, st, off_tape_m=0.03)
    assert not gone
    gone, st = watch(True, 1.02, st, off_tape_m=0.03)
    assert not gone
    gone, st = watch(True, 1.031, st, off_tape_m=0.03)
    assert gone


def test_seeing_the_tape_again_resets_the_lost_line_watch():
    st = LineWatch()
    _, st = watch(True, 1.0, st)
    _, st = watch(False, 1.02, st)
    assert st.off_since_m is None
    gone, st = watch(True, 1.04, st)
    assert not gone


def test_no_tape_means_both_sensors_above_half_way_from_their_centred_level_to_white():
    # the twin: centred on 19 mm tape a sensor reads ~0.6 of white; Aseba Playground: ~0.9
    twin = Calibration(white=(800.0, 900.0), black=(80.0, 100.0), centred=(0.6, 0.6))
    assert twin.gone_level() == pytest.approx((0.8, 0.8))
    enki = Calibration(white=(938.0, 938.0), black=(77.0, 77.0), centred=(0.88, 0.9))
    assert enki.gone_level() == pytest.approx((0.94, 0.95))
    centred_enki = GroundReading(835, 852, 0.0)  # 0.88 / 0.9 normalised: still on the tape
    assert not enki.sees_no_tape(centred_enki)
    assert enki.sees_no_tape(GroundReading(930, 935, 0.0))
    assert twin.sees_no_tape(GroundReading(790, 880, 0.0))
    assert not twin.sees_no_tape(GroundReading(790, 600, 0.0))  # one sensor on the tape is enough


def test_the_no_tape_level_stays_within_its_bounds():
    dark = Calibration(white=(800.0, 800.0), black=(0.0, 0.0), centred=(0.0, 0.05))
    bright = Calibration(white=(800.0, 800.0), black=(0.0, 0.0), centred=(1.0, 0.99))
    assert dark.gone_level() == (0.6, 0.6)
    assert bright.gone_level() == (0.97, 0.97)


def test_the_centred_level_is_the_mean_of_the_centred_readings_normalised():
    sweep = np.array([[80.0, 100.0], [800.0, 900.0]] * 50)
    cal = calibration_from_samples(sweep, 0.0, 100.0, centred_samples=np.array([[512.0, 580.0]] * 5))
    assert cal.centred == pytest.approx((0.6, 0.6))
