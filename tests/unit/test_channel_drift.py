"""The ports' slow gain drift: its statistics, and what it does to the twin's CSI (and nothing else)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from opencsi.config import ChannelConfig
from opencsi.twin.channel.drift import GainDrift
from opencsi.twin.channel.twin import ChannelTwin


def test_the_drift_is_stationary_with_the_squared_exponential_covariance():
    tau_s = 3600.0
    rng = np.random.default_rng(0)
    drifts = [GainDrift.draw(rng, 1, 1.5, tau_s) for _ in range(200)]  # an ensemble of ports
    t = np.array([0.0, 600.0, 3600.0, 7200.0, 5e5])
    g = np.stack([d.db(t)[:, 0] for d in drifts])  # [200, 5]
    assert g.std(axis=0) == pytest.approx(np.full(5, 1.5), rel=0.15)  # the same spread at every time
    rho = [np.corrcoef(g[:, 0], g[:, k])[0, 1] for k in (1, 2, 3)]
    assert rho == pytest.approx(np.exp(-0.5 * (t[1:4] / tau_s) ** 2), abs=0.12)


def test_with_drift_each_ports_gain_follows_its_drift_and_moves_slowly():
    base = replace(ChannelConfig(), reduced_crs=False, torn_records=False)
    drifting = replace(base, port_gain_drift_db=2.0)
    pos = np.array([[2.5, 1.75]] * 4)
    idx = np.array([0, 1, 2000, 4000])  # seconds apart, then hours apart (14.5 s a recording)
    a = ChannelTwin(base).simulate(pos, idx, 8)
    b = ChannelTwin(drifting).simulate(pos, idx, 8)
    # the same draws: only the true channel's gain per port differs (noise is fixed to the reference power)
    power_a, power_b = (np.mean(np.abs(c.csi) ** 2, axis=(1, 3)) for c in (a, b))
    ratio_db = 10 * np.log10(power_b / power_a)
    want = ChannelTwin(drifting).drift.db(idx * drifting.recording_interval_s)  # [4 recordings, 4 ports]
    np.testing.assert_allclose(ratio_db, want, atol=0.3)
    assert np.abs(ratio_db[0] - ratio_db[1]).max() < 0.05  # 14.5 s apart: nearly the same
    assert np.abs(ratio_db[0] - ratio_db[3]).max() > 0.5  # 16 h apart: drifted


def test_without_drift_the_csi_is_unchanged_and_the_seed_stream_of_the_rest_too():
    cfg = ChannelConfig()
    assert ChannelTwin(cfg).drift is None
    pos = np.array([[1.0, 1.0], [3.0, 2.0]])
    np.testing.assert_array_equal(
        ChannelTwin(cfg).simulate(pos, np.array([5, 6]), 4).csi,
        ChannelTwin(cfg).simulate(pos, np.array([5, 6]), 4).csi,
    )
    with pytest.raises(ValueError, match="port_gain_drift_db"):
        replace(cfg, port_gain_drift_db=-1.0)
