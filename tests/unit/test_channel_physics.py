"""Physics checks of the channel twin's default room, with stated tolerances.

Measured with ``python -m opencsi.twin.channel`` (200 random survey positions, antenna 15 cm above the floor),
with
the exact polarization of every bounce and the furniture's penetration loss: delay spread median 18-20 ns
per port, K-factor median 8.0 / 5.5 / 8.1 / 5.6 dB (ports 0-3: the -45 degree ports couple less of the
direct path into the 5 degree slanted antenna); amplitude-fingerprint correlation 0.93 at 1 cm, 0.77 at
2 cm, 0.10 at 5 cm, -0.13 at 10 cm (one wavelength is 14.07 cm). Before (a first-order polarization
approximation, furniture transparent): 22-25 ns, K 7.2 / 4.8 / 7.3 / 4.9 dB, 0.93 / 0.75 / 0.08 / -0.13.
"""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.config import ChannelConfig
from opencsi.twin.channel import lte
from opencsi.twin.channel.paths import cfr, cfr_exact, delay_spread_s, k_factor_db
from opencsi.twin.channel.twin import ChannelTwin

LAMBDA_M = 299_792_458.0 / lte.FC_HZ


@pytest.fixture(scope="module")
def twin() -> ChannelTwin:
    return ChannelTwin(ChannelConfig())


@pytest.fixture(scope="module")
def positions() -> np.ndarray:
    rng = np.random.default_rng(1)
    return np.c_[rng.uniform(0.2, 4.8, 80), rng.uniform(0.2, 3.3, 80)]


def test_the_delay_spread_of_the_default_room_lies_between_15_and_45_ns(twin, positions):
    paths = twin.paths(positions)
    for port in range(4):
        ds_ns = delay_spread_s(paths, port) * 1e9
        assert 15.0 <= np.median(ds_ns) <= 45.0, f"port {port}: median {np.median(ds_ns):.1f} ns"
        assert np.percentile(ds_ns, 5) >= 10.0


def test_the_k_factor_lies_in_the_inh_office_los_range(twin, positions):
    # TR 38.901 InH-Office LOS: K = 7 +- 4 dB (docs/reference.md §4); the median must lie within one sigma
    paths = twin.paths(positions)
    for port in range(4):
        k_db = k_factor_db(paths, port)
        assert 3.0 <= np.median(k_db) <= 11.0, f"port {port}: median {np.median(k_db):.1f} dB"


def _fingerprint_correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson correlation of amplitude fingerprints ``[L, 4, K]``, each port's mean level removed."""
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - b.mean(axis=-1, keepdims=True)
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    return (a * b).sum(axis=1) / np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_amplitude_fingerprints_decorrelate_within_half_a_wavelength(twin, positions):
    rng = np.random.default_rng(2)
    ang = rng.uniform(0, 2 * np.pi, len(positions))
    u = np.c_[np.cos(ang), np.sin(ang)]
    a0 = np.abs(twin.pilot_channel(positions))
    rho = {}
    for d_cm in (1, 10, 20, 50):
        a1 = np.abs(twin.pilot_channel(positions + d_cm / 100 * u))
        rho[d_cm] = _fingerprint_correlation(a0, a1).mean()
    assert rho[1] >= 0.8, rho
    assert rho[10] <= 0.5, rho
    for d_cm in (20, 50):  # beyond one wavelength (14.07 cm)
        assert d_cm / 100 > LAMBDA_M
        assert abs(rho[d_cm]) <= 0.15, rho


def test_the_estimated_fingerprint_keeps_the_1_cm_correlation_through_noise_and_impairments(twin, positions):
    # what a localizer sees: the mean amplitude over the full-CRS subframes of a stop
    def fp(p, first):
        ch = twin.simulate(p, np.arange(first, first + len(p)), 40)
        amp = np.abs(ch.csi)
        keep = ~ch.reduced
        return np.stack([amp[i][keep[i]].mean(axis=0) for i in range(len(p))])

    p = positions[:16]
    rho_1cm = _fingerprint_correlation(fp(p, 0), fp(p + [0.01, 0.0], 100)).mean()
    rho_50cm = _fingerprint_correlation(fp(p, 0), fp(p + [0.0, 0.5], 200)).mean()
    assert rho_1cm >= 0.8
    assert abs(rho_50cm) <= 0.2


def test_the_fast_frequency_response_equals_the_obvious_sum_over_paths(twin, positions):
    paths = twin.paths(positions[:5])
    for f in (twin.f_pilot_hz, lte.subcarrier_offsets_hz()):
        fast, exact = cfr(paths, f), cfr_exact(paths, f)
        assert np.abs(fast - exact).max() <= 1e-5 * np.abs(exact).max()


def test_large_scale_power_changes_slowly_across_the_survey_area(twin):
    # docs/reference.md §4: about 1.7 dB/m; small-scale fading averaged over a 20 cm square
    rng = np.random.default_rng(3)

    def mean_power_db(x, y):
        p = np.c_[x + rng.uniform(-0.1, 0.1, 32), y + rng.uniform(-0.1, 0.1, 32)]
        return 10 * np.log10(np.mean(np.abs(twin.pilot_channel(p)) ** 2))

    near, far = mean_power_db(2.5, 1.75), mean_power_db(0.3, 0.3)
    dist = np.hypot(2.2, 1.45)
    assert 0.0 < (near - far) / dist < 4.0
