"""srsLTE's estimator, impairments, metrics and the reduced-CRS fault in the channel twin."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from opencsi.config import ChannelConfig
from opencsi.formats.srsfiles import ELSE_FIELDS, TTI_MODULO
from opencsi.twin.channel import lte
from opencsi.twin.channel.twin import ChannelTwin, generate_snapshots

COL = {name: i for i, name in enumerate(ELSE_FIELDS)}
POS = np.array([[1.0, 1.0], [2.5, 2.0], [4.2, 3.1]])


def _twin(**changes) -> ChannelTwin:
    return ChannelTwin(dataclasses.replace(ChannelConfig(), **changes))


def test_pilots_sit_on_every_third_subcarrier_with_the_comb_set_by_the_pci():
    for pci in (0, 1, 2, 301):
        n = lte.pilot_indices(pci)
        assert len(n) == 400 and np.all(n % 3 == pci % 3)
    f = lte.subcarrier_offsets_hz()
    assert len(f) == 1200 and 0.0 not in f and f[599] == -15e3 and f[600] == 15e3
    assert lte.reduced_crs_pilots(1).sum() == 24  # 6 RBs x 12 subcarriers / 3


@pytest.mark.parametrize("n_sc", [400, 1200])
@pytest.mark.parametrize("pci", [0, 2])
def test_the_vectorized_estimate_equals_the_subframe_by_subframe_reference(n_sc, pci):
    tw = _twin(n_subcarriers=n_sc, pci=pci)
    fast = tw.simulate(POS, np.arange(3), 24)
    for i in range(3):
        ref = tw.simulate_naive(POS[i], i, 24, recompute_channel=False)
        scale = np.abs(ref.csi).max()
        assert np.abs(fast.csi[i] - ref.csi[0]).max() <= 1e-5 * scale
        np.testing.assert_allclose(fast.metrics[i], ref.metrics[0], atol=1e-3, equal_nan=True)


def test_smoothing_keeps_a_line_inside_and_bends_its_ends_as_srsran_does_and_interpolation_is_exact():
    m = np.arange(400, dtype=np.float32)
    a, d = 2 + 0.5j, 0.01 - 0.02j
    line = (a + d * m).astype(np.complex64)
    s = lte.smooth(line[None])[0]
    # the taps sum to 0.999, not 1: a straight line comes back scaled by 0.999 inside
    np.testing.assert_allclose(s[2:-2], 0.999 * line[2:-2], rtol=1e-5, atol=1e-5)
    # srsran_conv_same_cf (convolution.c) extends with the line at +4, +3 before the first sample and at
    # +3, +4 past the last: the outer two estimates at each edge lean into the band
    w = lte.SMOOTHING_TAPS
    first = a + d * np.array([4, 3, 0, 1, 2, 3])
    last = a + d * np.array([396, 397, 398, 399, 402, 403])
    expect = [w @ first[:5], w @ first[1:], w @ last[:5], w @ last[1:]]
    np.testing.assert_allclose(s[[0, 1, -2, -1]], expect, rtol=1e-5, atol=1e-5)
    assert abs(s[0] - line[0]) > 0.01
    for pci in (0, 1, 2):
        n = np.arange(1200)
        v = pci % 3
        full = lte.interpolate(line[None], pci)[0]
        expect = (2 + 0.5j) + (0.01 - 0.02j) * (n - v) / 3
        np.testing.assert_allclose(full, expect, rtol=1e-4, atol=1e-4)


def test_the_reduced_crs_fault_leaves_about_80_of_1200_subcarriers_in_about_half_the_subframes():
    tw = _twin(n_subcarriers=1200)
    ch = tw.simulate(POS[:1], np.arange(1), 400)
    assert 0.44 <= ch.reduced.mean() <= 0.56
    valid = np.count_nonzero(np.abs(ch.csi[0]) > 0, axis=-1)  # [T, 4]
    red = valid[ch.reduced[0]]
    assert np.all((red >= 70) & (red <= 90)), np.unique(red)
    assert np.all(valid[~ch.reduced[0]] == 1200)
    off = _twin(reduced_crs=False).simulate(POS[:1], np.arange(1), 400)
    assert not off.reduced.any()


def test_the_timing_offset_is_corrected_in_whole_samples_every_50_ms_as_srsran_ue_sync_does():
    tw = _twin(timing_jitter_ns=0.0, timing_drift_ppm=2.0)
    d = tw.draws(0, 366)
    ts = lte.SAMPLE_PERIOD_S
    assert abs(d.tau_s[0]) <= ts / 2  # the UE starts on a PSS peak: within half a sample
    jumps = np.diff(d.tau_s)
    big = np.flatnonzero(np.abs(jumps) > ts / 2)
    # corrections only at the end of a 10-peak period (a peak every 5 subframes: subframes 49, 99, ...)
    assert set((big + 1) % 50) <= {0}, big
    # each a whole number of samples (less the drift of that subframe, 2 ppm x 1 ms = 2 ns)
    steps = np.abs(jumps[big]) + 2e-9
    np.testing.assert_allclose(steps / ts, np.round(steps / ts), atol=1e-6)
    # the EMA reaches 65 % of the offset in a period: the residual grows past one sample before a
    # correction, and stays bounded (2 ppm is 2.3 samples per 50 ms)
    assert 1.0 < np.ptp(d.tau_s) / ts < 5.0
    # srsRAN measured on the twin's signal at 2 ppm: 2 jumps of 1 and 2 samples, a span of 3.3 samples
    r = lte.timing_residual(0.3 * ts + 2e-6 * np.arange(140) * 1e-3)[12:] / ts
    j = np.abs(np.diff(r))
    assert (j > 0.5).sum() == 2 and np.ptp(r) == pytest.approx(3.3, abs=0.5)


def test_the_phase_of_the_estimate_carries_the_timing_slope_and_a_fresh_common_phase_each_subframe():
    tw = _twin(snr_db=60.0, evm_floor_db=60.0, reduced_crs=False)
    ch = tw.simulate(POS[1:2], np.arange(1), 50)
    d = tw.draws(0, 50)
    h = tw.pilot_channel(POS[1:2])[0]
    f = tw.f_pilot_hz
    for t in (0, 17, 49):
        rel = np.unwrap(np.angle(ch.csi[0, t, 0, 10:-10] / h[0, 10:-10]))
        slope = np.polyfit(f[10:-10], rel, 1)[0]
        assert slope == pytest.approx(-2 * np.pi * d.tau_s[t], abs=2 * np.pi * 0.3e-9)
    common = np.angle(ch.csi[0, :, 0, 200] / h[0, 200])
    assert np.std(np.diff(np.unwrap(common))) > 1.0


def test_the_reported_metrics_follow_srslte_definitions():
    tw = _twin(snr_db=25.0, evm_floor_db=60.0)
    centre = np.array([[2.5, 1.75]])
    ch = tw.simulate(centre, np.arange(1), 200)
    m = ch.metrics[0][~ch.reduced[0]]
    assert np.all(np.isnan(m[:, COL["SYNC_ERROR"]]))
    assert np.all(m[:, COL["RSRP_NEIGH"]] == 0)
    # RSRP is the largest port's (srsRAN chest_dl.c get_rsrp), RSRQ port 0's
    rsrp_ports = m[:, COL["RSRP_DBM_0"] : COL["RSRP_DBM_3"] + 1]
    np.testing.assert_allclose(m[:, COL["RSRP_DBM"]], rsrp_ports.max(axis=1), atol=1e-4)
    np.testing.assert_array_equal(m[:, COL["RSRQ_DB"]], m[:, COL["RSRQ_DB_0"]])
    # the noise srsRAN's pilot-neighbour estimator reads is 0.8 of one pilot's noise for ports 0/1 and 2/3
    # of it for ports 2/3: at 25 dB per RE, SNR_DB_0 = 25 - 10 log10(0.8) = 26 dB
    assert np.median(m[:, COL["SNR_DB_0"]]) == pytest.approx(26.0, abs=1.5)
    # so ports 2/3 read 0.8 dB less noise, though their estimates carry 3 dB more (no two-slot average)
    noise_db = rsrp_ports - m[:, COL["SNR_DB_0"] : COL["SNR_DB_3"] + 1]
    extra = np.median(noise_db[:, 2:], axis=0).mean() - np.median(noise_db[:, :2], axis=0).mean()
    assert extra == pytest.approx(10 * np.log10((2 / 3) / 0.8), abs=1.0)
    # RSRQ = N_PRB RSRP_0 / the power summed over the 1200 REs (srsRAN get_rsrq) = RSRP_0 / (12 RSSI / 4)
    rsrq = m[:, COL["RSRP_DBM_0"]] - m[:, COL["RSSI_DBM"]] - 10 * np.log10(12 / 4)
    np.testing.assert_allclose(m[:, COL["RSRQ_DB"]], rsrq, atol=1e-3)
    tti = ch.tti[0]
    assert np.all(np.diff(tti) % TTI_MODULO == 1) and tti.max() < TTI_MODULO
    np.testing.assert_array_equal(ch.info[0][:, 4], tti)
    np.testing.assert_array_equal(ch.info[0][0, :4], [tw.cfg.pci, 100, 4, 1])


def test_the_same_position_and_seed_give_identical_csi_in_two_receivers():
    a = ChannelTwin(ChannelConfig()).simulate(POS, np.arange(3), 30)
    b = ChannelTwin(ChannelConfig()).simulate(POS, np.arange(3), 30)
    np.testing.assert_array_equal(a.csi, b.csi)
    np.testing.assert_array_equal(a.metrics, b.metrics)


def test_another_seed_changes_noise_and_impairments_but_not_the_geometry():
    a, b = ChannelTwin(ChannelConfig()), ChannelTwin(ChannelConfig(), seed=7)
    np.testing.assert_array_equal(a.pilot_channel(POS), b.pilot_channel(POS))
    ca, cb = a.simulate(POS, np.arange(3), 60), b.simulate(POS, np.arange(3), 60)
    assert not np.allclose(ca.csi, cb.csi)
    # the fingerprint (mean amplitude over full-CRS subframes) stays the same up to noise
    for i in range(3):
        fa = np.abs(ca.csi[i][~ca.reduced[i]]).mean(axis=0)
        fb = np.abs(cb.csi[i][~cb.reduced[i]]).mean(axis=0)
        for p in range(4):  # per-port gain offsets differ between seeds: compare shapes
            assert np.corrcoef(fa[p], fb[p])[0, 1] > 0.95


def test_the_stream_does_not_depend_on_the_chunk_size():
    cfg = ChannelConfig()
    one = list(generate_snapshots(cfg, POS, 12, chunk_locations=1))
    all3 = list(generate_snapshots(cfg, POS, 12, chunk_locations=3))
    assert [c.csi.shape[0] for c in one] == [1, 1, 1] and len(all3) == 1
    np.testing.assert_array_equal(np.concatenate([c.csi for c in one]), all3[0].csi)
    np.testing.assert_array_equal(all3[0].location_index, [0, 1, 2])
    later = next(generate_snapshots(cfg, POS[2:], 12, start_index=2))
    np.testing.assert_array_equal(later.csi[0], all3[0].csi[2])


def test_a_position_outside_the_room_is_refused():
    with pytest.raises(ValueError, match="outside room"):
        ChannelTwin(ChannelConfig()).simulate(np.array([[50.0, 0.0]]), np.arange(1), 2)


def test_streaming_a_map_holds_one_chunk_at_a_time_not_the_map():
    import tracemalloc

    cfg = dataclasses.replace(ChannelConfig(), n_subcarriers=1200)
    rng = np.random.default_rng(5)
    pos = np.c_[rng.uniform(0, 5, 24), rng.uniform(0, 3.5, 24)]
    whole_map_bytes = 24 * 40 * 4 * 1200 * 8  # complex64 CSI of every location: 37 MB
    tracemalloc.start()
    n = 0
    for chunk in generate_snapshots(cfg, pos, 40, chunk_locations=2):
        n += len(chunk.location_index)
        del chunk
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert n == 24
    assert peak < whole_map_bytes / 3, f"peak {peak / 1e6:.1f} MB"
