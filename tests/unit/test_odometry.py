"""Dead reckoning from measured wheel speeds."""

import math

import pytest

from opencsi.acquisition.odometry import Odometry
from opencsi.parts.robot import Pose2D, WheelSpeeds


def _run(odo, left, right, seconds, dt=0.01, t0=0.0):
    n = int(round(seconds / dt))
    for i in range(n + 1):
        odo.update(WheelSpeeds(left, right, t0 + i * dt))
    return odo.pose


def test_equal_speeds_drive_straight_by_speed_times_scale_times_time():
    odo = Odometry(Pose2D(1.0, 2.0, math.pi / 2), speed_mm_s_per_unit=0.332, wheel_base_m=0.094)
    p = _run(odo, 100, 100, 10.0)
    assert p.x_m == pytest.approx(1.0, abs=1e-9)
    assert p.y_m == pytest.approx(2.0 + 0.332, rel=1e-9)
    assert odo.distance_m == pytest.approx(0.332, rel=1e-9)


def test_opposite_speeds_turn_on_the_spot_by_the_arc_over_half_the_track():
    odo = Odometry(Pose2D(0.0, 0.0, 0.0), speed_mm_s_per_unit=0.332, wheel_base_m=0.094)
    p = _run(odo, -100, 100, 1.0)
    assert (p.x_m, p.y_m) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert p.yaw_rad == pytest.approx(2 * 0.0332 / 0.094, rel=1e-9)
    assert odo.distance_m == pytest.approx(0.0, abs=1e-12)


def test_unequal_speeds_follow_the_exact_circle_of_a_differential_drive():
    track = 0.094
    odo = Odometry(Pose2D(0.0, 0.0, 0.0), speed_mm_s_per_unit=1.0, wheel_base_m=track)
    vl, vr = 50, 150  # mm/s: radius = track/2 * (vr+vl)/(vr-vl)
    radius = track / 2 * (vr + vl) / (vr - vl)
    w = (vr - vl) / 1000 / track
    t = math.pi / w  # half a circle, in coarse steps (the arc is exact per step)
    p = _run(odo, vl, vr, t, dt=t / 7)
    assert p.x_m == pytest.approx(0.0, abs=1e-9)
    assert p.y_m == pytest.approx(2 * radius, rel=1e-9)


def test_a_reading_with_no_time_since_the_last_changes_nothing():
    odo = Odometry(Pose2D(0.0, 0.0, 0.0), 0.332, 0.094)
    odo.update(WheelSpeeds(100, 100, 1.0))
    odo.update(WheelSpeeds(100, 100, 1.0))
    assert odo.pose == Pose2D(0.0, 0.0, 0.0)


def test_the_speeds_of_each_reading_hold_until_the_next_one():
    odo = Odometry(Pose2D(0.0, 0.0, 0.0), 1.0, 0.094)
    odo.update(WheelSpeeds(100, 100, 0.0))  # 0.1 m/s from t = 0
    odo.update(WheelSpeeds(0, 0, 1.0))  # integrated 0.1 m; stopped from t = 1
    odo.update(WheelSpeeds(0, 0, 5.0))
    assert odo.pose.x_m == pytest.approx(0.1)


def test_a_reading_gap_longer_than_the_robots_coast_is_held_only_that_long():
    """A link outage the driver rode out: the robot stopped itself when its lease ran out (coast_s)."""
    odo = Odometry(Pose2D(0.0, 0.0, 0.0), 1.0, 0.094, max_hold_s=0.5)
    odo.update(WheelSpeeds(100, 100, 0.0))  # 0.1 m/s
    odo.update(WheelSpeeds(100, 100, 0.1))
    assert odo.distance_m == pytest.approx(0.01)
    odo.update(WheelSpeeds(0, 0, 3.1))  # 3 s without readings
    assert odo.distance_m == pytest.approx(0.01 + 0.05)
    assert odo.gaps == [(0.1, pytest.approx(3.0))]
    unbounded = Odometry(Pose2D(0.0, 0.0, 0.0), 1.0, 0.094)
    for t in (0.0, 0.1, 3.1):
        unbounded.update(WheelSpeeds(100, 100, t))
    assert unbounded.distance_m == pytest.approx(0.31) and unbounded.gaps == []
