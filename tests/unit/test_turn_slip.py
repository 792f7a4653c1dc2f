"""The twin's turn scrub and slip (off in twin.toml: see assets/thymio/README.md): only the measured
speeds turn less than the wheels, the wheels' true motion and the motor noise stay as they were."""

import math

import numpy as np
import pytest

from opencsi.core.paths import asset
from opencsi.twin.robot import MotorModel


def _table(**kw):
    import tomllib

    t = dict(tomllib.loads(asset("thymio/twin.toml").read_text())["motor"])
    t.update(kw)
    return t


def _spin(table, ticks=300):
    m = MotorModel(table, np.random.default_rng(1), np.random.default_rng(2))
    m.reset()
    m.set_targets(-200, 200)
    true, meas = [], []
    for _ in range(ticks):
        true.append(m.tick())
        meas.append(m.measured_units)
    return np.array(true), np.array(meas, dtype=float)


def test_a_turn_gain_scales_the_measured_rotation_and_leaves_the_wheels_alone():
    plain_true, plain_meas = _spin(_table())
    true, meas = _spin(_table(turn_gain=0.9, turn_gain_rate_rad_s=0.5))
    assert np.array_equal(true, plain_true)  # the same wheels, the same motor noise
    half = lambda v: 0.5 * (v[100:, 1] - v[100:, 0]).sum()  # noqa: E731  (steady spin)
    assert half(meas) / half(plain_meas) == pytest.approx(0.9, abs=0.01)


def test_the_slip_wanders_with_the_turned_angle_and_not_when_driving_straight():
    table = _table(turn_slip_sd=0.2, turn_slip_corr_rad=math.pi)
    true, meas = _spin(table)
    plain_true, plain_meas = _spin(_table())
    assert np.array_equal(true, plain_true)
    assert not np.array_equal(meas, plain_meas)
    m = MotorModel(table, np.random.default_rng(1), np.random.default_rng(2))
    m.reset()
    m.set_targets(200, 200)
    for _ in range(300):
        m.tick()
    assert abs(m.slip) < 0.02  # barely turning (the wheels differ by their noise): it barely moves
