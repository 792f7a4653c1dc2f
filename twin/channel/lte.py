"""What srsLTE's downlink channel estimator makes of a channel, one estimate per port per 1 ms subframe.

The chain (docs/reference.md §3), vectorized over locations and subframes:

1. least-squares estimates at the CRS pilots: every 3rd subcarrier with ``k = PCI mod 3`` (400 per port),
   ``y = H g_p exp(j(phi0(t) + theta_p - 2 pi f_k tau(t))) + n``; ports 0/1 are averaged over the two
   slots, ports 2/3 are not (``port23_extra_noise_db`` ~ 3 dB more noise);
2. noise: a fixed thermal floor set by ``snr_db`` at the survey-area centre plus an EVM floor proportional
   to the received power (``evm_floor_db``);
3. impairments that change from subframe to subframe: the timing offset ``tau(t)`` drifts with the sample
   clock offset and srsRAN's timing loop corrects it in whole samples of 43.4 ns every 50 ms
   (:func:`timing_residual`; each sample a jump of 4.9 rad in the phase slope across the band), a random
   common phase ``phi0(t)``, fixed per-port phase and gain offsets,
   optional gain steps; the residual CFO is reported;
4. the reduced-CRS fault: in about half of the subframes the pilots exist only in the central 6 resource
   blocks; the rest of the estimate is what smoothing and interpolation make of nothing (about 80 of 1200
   subcarriers valid);
5. 5-tap Gaussian smoothing ``[0.054, 0.244, 0.403, 0.244, 0.054]`` across the 400 pilots, the two values
   beyond each edge extrapolated as srsRAN does (:func:`smooth`), then (for 1200-subcarrier output) linear
   interpolation x3 with extrapolation;
6. the reported metrics, as srsRAN 4G defines them (:func:`metrics_rows`): RSRP = the largest port's mean
   pilot power, RSSI = 4 sum|y|^2 / 1200, RSRQ = N_PRB RSRP / sum|y|^2 over the 12 N_PRB resource
   elements, noise = what its pilot-neighbour estimator reads, SNR = RSRP / the ports' mean noise,
   "dBm" = 10 log10(digital power) + 30, SYNC_ERROR = NaN.

The srsRAN lines each step follows are cited where it is written; ``docs/results/srslte-crosscheck/``
compares this model with srsRAN's own estimator run on the twin's signal.

:func:`estimate` is the vectorized path; :func:`estimate_naive` is the same mathematics written one
subframe and one port at a time, the reference the tests and the benchmark compare against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from opencsi.formats.srsfiles import ELSE_FIELDS, ELSE_RECORD_FLOATS, INFO_RECORD_FLOATS, N_PORTS, TTI_MODULO

#: EARFCN 203 in band 1: F_DL = 2110 + 0.1 (203 - 0) MHz (TS 36.101 Table 5.7.3-1)
FC_HZ = 2130.3e6
SUBCARRIER_SPACING_HZ = 15e3
N_PRB = 100
N_SUBCARRIERS = 12 * N_PRB
N_PILOTS = N_SUBCARRIERS // 3
#: srsLTE samples 20 MHz at 23.04 Msps (1536-point FFT); one sample is 43.4 ns
SAMPLE_RATE_HZ = 23.04e6
SAMPLE_PERIOD_S = 1.0 / SAMPLE_RATE_HZ
SUBFRAME_S = 1e-3
#: srsUE's frequency-domain smoothing of the pilot estimates (docs/reference.md §3)
SMOOTHING_TAPS = np.array([0.054, 0.244, 0.403, 0.244, 0.054])
#: E|ls - smoothed|^2 / sigma^2 for white noise in the interior: (1 - w0)^2 + sum of the other w^2
NOISE_BIAS = float((1 - SMOOTHING_TAPS[2]) ** 2 + (SMOOTHING_TAPS**2).sum() - SMOOTHING_TAPS[2] ** 2)
#: pilots averaged into one least-squares estimate per port: ports 0/1 two (one per slot), ports 2/3 one
#: (srsRAN chest_dl.c average_pilots, release_23_11 lines 571-586: 2/nsymbols times the sum)
PILOTS_AVERAGED = np.array([2.0, 2.0, 1.0, 1.0])
#: what srsRAN's noise estimator (chest_dl.c estimate_noise_pilots, lines 325-400, ``phy.snr_estim_alg =
#: refs``) reads for white noise of variance sigma^2 per resource element: ports 0/1 (4 pilot symbols) take a
#: pilot minus the mean of itself and its 4 time-frequency neighbours, (4 x - sum of 4) / 5, variance
#: (16 + 4) / 25 = 0.8 sigma^2; ports 2/3 (2 symbols) a pilot minus the mean of itself and its 2 frequency
#: neighbours, (2 x - sum of 2) / 3, variance 6 / 9 = 2/3 sigma^2
REFS_NOISE_FACTOR = np.array([0.8, 0.8, 2.0 / 3.0, 2.0 / 3.0])
#: the reduced-CRS fault keeps pilots in the central 6 resource blocks (72 subcarriers around DC)
REDUCED_CRS_PRB = 6

_COL = {name: i for i, name in enumerate(ELSE_FIELDS)}


def subcarrier_offsets_hz() -> np.ndarray:
    """``[1200]`` float64 offsets from the carrier of subcarriers ``k = -600..-1, 1..600`` (no DC)."""
    k = np.concatenate([np.arange(-600, 0), np.arange(1, 601)])
    return k * SUBCARRIER_SPACING_HZ


def pilot_indices(pci: int) -> np.ndarray:
    """``[400]`` int indices (0..1199) of the CRS pilot subcarriers of every port: ``n = PCI mod 3 + 3m``."""
    return (pci % 3) + 3 * np.arange(N_PILOTS)


def reduced_crs_pilots(pci: int) -> np.ndarray:
    """``[400]`` bool: pilots inside the central :data:`REDUCED_CRS_PRB` resource blocks."""
    n = pilot_indices(pci)
    half = 6 * REDUCED_CRS_PRB
    return (n >= N_SUBCARRIERS // 2 - half) & (n < N_SUBCARRIERS // 2 + half)


@dataclass(frozen=True)
class LteParams:
    """Estimator and impairment parameters (from ``[channel]``; see :func:`lte_params_from_config`).

    Attributes:
        pci: physical cell id (sets the pilot comb).
        n_subcarriers: 400 (the pilot positions, as the recordings hold) or 1200 (interpolated).
        evm_floor_db: SNR ceiling from transmitter/receiver distortion, per resource element.
        port23_extra_noise_db: ports 2/3 are not averaged over two slots.
        timing_drift_ppm: sample clock offset; tau drifts by ``ppm * 1e-6`` s per second.
        timing_jitter_s: per-subframe standard deviation of the timing estimate.
        port_gain_sd_db: spread of the fixed per-port gain offsets.
        gain_step_rate: probability per subframe of a receive-gain step (0: AGC off, as in the paper).
        gain_step_db: size of a gain step.
        cfo_sd: standard deviation of the reported residual CFO, in subcarrier spacings.
        reduced_crs_fraction: share of subframes with the reduced-CRS fault (0 switches it off).
    """

    pci: int = 1
    n_subcarriers: int = 400
    evm_floor_db: float = 30.0
    port23_extra_noise_db: float = 3.0
    timing_drift_ppm: float = 0.5
    timing_jitter_s: float = 2e-9
    port_gain_sd_db: float = 0.5
    gain_step_rate: float = 0.0
    gain_step_db: float = 1.0
    cfo_sd: float = 0.005
    reduced_crs_fraction: float = 0.5

    def __post_init__(self) -> None:
        if self.n_subcarriers not in (N_PILOTS, N_SUBCARRIERS):
            raise ValueError(f"n_subcarriers must be {N_PILOTS} or {N_SUBCARRIERS}, got {self.n_subcarriers}")
        for name in ("gain_step_rate", "reduced_crs_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")


@dataclass(frozen=True)
class Hardware:
    """Fixed per-port offsets and clock of one radio set-up, drawn once per seed.

    Attributes:
        port_phase_rad: ``[4]`` fixed phase offset of each port.
        port_gain: ``[4]`` fixed linear amplitude gain of each port.
        drift_s_per_s: timing drift (sample clock offset, signed).
    """

    port_phase_rad: np.ndarray
    port_gain: np.ndarray
    drift_s_per_s: float

    @classmethod
    def draw(cls, rng: np.random.Generator, params: LteParams) -> Hardware:
        phase = rng.uniform(-np.pi, np.pi, N_PORTS)
        gain = 10 ** (rng.normal(0.0, params.port_gain_sd_db, N_PORTS) / 20)
        drift = params.timing_drift_ppm * 1e-6 * rng.choice([-1.0, 1.0])
        return cls(port_phase_rad=phase, port_gain=gain, drift_s_per_s=float(drift))


#: srsRAN's timing loop (lib/src/phy/ue/ue_sync.c ``track_peak_ok``, release_23_11 lines 624-669): a PSS
#: peak, a whole-sample offset, every 5 subframes (PSS in subframes 0 and 5); their EMA with coefficient
#: DEFAULT_SFO_EMA_COEFF = 0.1 from 0, applied rounded every DEFAULT_SAMPLE_OFFSET_CORRECT_PERIOD = 10
#: peaks (50 ms) and reset (ue_sync.h lines 59-60; srsue's phy.sfo_correct_period and phy.sfo_emma)
PSS_PERIOD_SUBFRAMES = 5
SFO_CORRECT_PERIOD = 10
SFO_EMA = 0.1


def timing_residual(tau_s: np.ndarray) -> np.ndarray:
    """``[T]`` the timing offset left after srsRAN's corrections of a true offset ``tau_s [T]`` (s).

    The UE starts on the first PSS peak (a whole sample: the residual starts within half a sample); the
    loop above then moves its window by ``round(EMA)`` samples every 50 ms. The EMA restarts from 0 each
    period and so reaches only 1 - 0.9^10 = 65 % of a steady offset: with a drifting clock the residual
    grows past one sample before a correction (measured with srsRAN on the twin's signal at 2 ppm: up to
    3.3 samples, jumps of about 1.5; docs/results/srslte-crosscheck/).
    """
    tau_s = np.asarray(tau_s, dtype=np.float64)
    out = np.empty_like(tau_s)
    corr = np.round(tau_s[0] / SAMPLE_PERIOD_S) if tau_s.size else 0.0
    mean, peaks = 0.0, 0
    for t in range(tau_s.shape[0]):
        out[t] = tau_s[t] - corr * SAMPLE_PERIOD_S
        if t % PSS_PERIOD_SUBFRAMES == PSS_PERIOD_SUBFRAMES - 1:
            mean = SFO_EMA * np.round(out[t] / SAMPLE_PERIOD_S) + (1 - SFO_EMA) * mean
            peaks += 1
            if peaks % SFO_CORRECT_PERIOD == 0:
                corr += np.round(mean)
                mean = 0.0
    return out


@dataclass(frozen=True)
class Draws:
    """The random draws of one recording of ``T`` subframes (everything that is not geometry).

    Attributes:
        tti: ``[T]`` int64 TTI of each subframe (wrapping at 10240).
        tau_s: ``[T]`` float64 residual timing offset after srsRAN's timing loop (:func:`timing_residual`).
        phi0_rad: ``[T]`` float64 common phase.
        gain_db: ``[T]`` float64 receive-gain offset (steps).
        cfo: ``[T]`` float64 reported residual CFO (subcarrier spacings).
        reduced: ``[T]`` bool, True where the subframe has the reduced-CRS fault.
        noise: ``[T, 4, 400]`` complex64 unit-variance complex Gaussian noise at the pilots.
    """

    tti: np.ndarray
    tau_s: np.ndarray
    phi0_rad: np.ndarray
    gain_db: np.ndarray
    cfo: np.ndarray
    reduced: np.ndarray
    noise: np.ndarray

    @classmethod
    def draw(
        cls,
        rng_imp: np.random.Generator,
        rng_noise: np.random.Generator,
        n_subframes: int,
        params: LteParams,
        hardware: Hardware,
    ) -> Draws:
        """Draw one recording: impairments from ``rng_imp``, noise from ``rng_noise`` (separate streams)."""
        T = n_subframes
        tti = (int(rng_imp.integers(TTI_MODULO)) + np.arange(T)) % TTI_MODULO
        tau0 = rng_imp.uniform(-SAMPLE_PERIOD_S / 2, SAMPLE_PERIOD_S / 2)
        t_s = np.arange(T) * SUBFRAME_S
        tau = tau0 + hardware.drift_s_per_s * t_s + rng_imp.normal(0.0, params.timing_jitter_s, T)
        tau = timing_residual(tau)
        phi0 = rng_imp.uniform(-np.pi, np.pi, T)
        steps = rng_imp.random(T) < params.gain_step_rate
        gain_db = np.cumsum(np.where(steps, rng_imp.choice([-1.0, 1.0], T) * params.gain_step_db, 0.0))
        cfo = rng_imp.normal(0.0, params.cfo_sd) + rng_imp.normal(0.0, params.cfo_sd / 4, T)
        reduced = rng_imp.random(T) < params.reduced_crs_fraction
        g = rng_noise.standard_normal((T, N_PORTS, N_PILOTS, 2), dtype=np.float32)
        noise = g.view(np.complex64)[..., 0] * np.float32(np.sqrt(0.5))
        return cls(tti=tti, tau_s=tau, phi0_rad=phi0, gain_db=gain_db, cfo=cfo, reduced=reduced, noise=noise)


def noise_sigma(h_pilot: np.ndarray, p_ref: float, snr_db: float, params: LteParams) -> np.ndarray:
    """``[L, 4]`` standard deviation of the estimation noise per location and port.

    Args:
        h_pilot: ``[L, 4, 400]`` true channel at the pilots.
        p_ref: the received power per RE that ``snr_db`` refers to (port 0 at the survey-area centre).
        snr_db: thermal SNR per resource element at ``p_ref``.
        params: EVM floor and the extra noise of ports 2/3.
    """
    p_rx = np.mean(np.abs(h_pilot) ** 2, axis=-1)  # [L, 4]
    var_re = p_ref * 10 ** (-snr_db / 10) + p_rx * 10 ** (-params.evm_floor_db / 10)
    var = var_re / 2.0  # ports 0/1: two pilots per subcarrier, one per slot, averaged
    var[:, 2:] *= 10 ** (params.port23_extra_noise_db / 10)
    return np.sqrt(var)


# ------------------------------------------------------------------------------------------ vectorized


def _ramp(tau_s: np.ndarray, phi0: np.ndarray, gain_db: np.ndarray, pci: int) -> np.ndarray:
    """``[..., 400]`` complex64 ``g exp(j(phi0 - 2 pi f_k tau))`` at the pilots, with few exponentials.

    The pilots form two uniform combs (below and above DC), step 3 subcarriers: ``f = f0_seg + 3 df (20a+b)``,
    so the ramp is an outer product of 2 x 10 and 20 exponentials instead of 400.
    """
    f_pilot = subcarrier_offsets_hz()[pilot_indices(pci)]
    f0 = np.array([f_pilot[0], f_pilot[200]])  # segment starts
    step = 3 * SUBCARRIER_SPACING_HZ
    w = 2 * np.pi * tau_s[..., None]
    amp = 10 ** (gain_db / 20)
    a_phase = phi0[..., None, None] - w[..., None] * (f0[:, None] + step * 20 * np.arange(10)[None, :])
    a = (amp[..., None, None] * np.exp(1j * a_phase)).astype(np.complex64)  # [..., 2, 10]
    b = np.exp(-1j * w * step * np.arange(20)).astype(np.complex64)  # [..., 20]
    return (a[..., :, :, None] * b[..., None, None, :]).reshape(*tau_s.shape, N_PILOTS)


def edge_extension(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(head [..., 6], tail [..., 6])``: the first and last six inputs of the 5-tap filter at the edges.

    srsRAN's ``srsran_conv_same_cf`` (lib/src/phy/utils/convolution.c, release_23_11 lines 179-217, the
    ``conv_same_extrapolates_extremes`` variant) puts before ``x0`` the values ``4 x1 - 3 x0`` and
    ``3 x1 - 2 x0`` (the line through ``x0, x1`` at +4 and +3, not at -2 and -1) and after ``x[n-1]``
    ``4 x[n-1] - 3 x[n-2]`` and ``5 x[n-1] - 4 x[n-2]`` (the line at +3 and +4 past the end, not +1
    and +2). On a sloped channel the two outermost estimates at each edge are biased; the model does the
    same (docs/results/srslte-crosscheck/).
    """
    x0, x1 = x[..., 0], x[..., 1]
    head = np.stack([4 * x1 - 3 * x0, 3 * x1 - 2 * x0, x0, x1, x[..., 2], x[..., 3]], axis=-1)
    xl, xl1 = x[..., -1], x[..., -2]
    tail = np.stack([x[..., -4], x[..., -3], xl1, xl, 4 * xl - 3 * xl1, 5 * xl - 4 * xl1], axis=-1)
    return head, tail


def smooth(x: np.ndarray) -> np.ndarray:
    """5-tap Gaussian smoothing along the last axis, the two values beyond each edge as srsRAN extends them.

    ``x [..., n]`` (n >= 5) complex; returns the same shape and dtype. The interior uses the taps' symmetry
    (3 multiplies), the two samples at each end :func:`edge_extension`'s signal.
    """
    n = x.shape[-1]
    w = SMOOTHING_TAPS.astype(x.real.dtype)
    out = np.empty_like(x)
    mid = out[..., 2 : n - 2]
    np.multiply(x[..., 2 : n - 2], w[2], out=mid)
    tmp = np.add(x[..., 1 : n - 3], x[..., 3 : n - 1])
    tmp *= w[1]
    mid += tmp
    np.add(x[..., 0 : n - 4], x[..., 4:n], out=tmp)
    tmp *= w[0]
    mid += tmp
    head, tail = edge_extension(x)
    for k in range(2):
        out[..., k] = (head[..., k : k + 5] * w).sum(axis=-1)
        out[..., n - 2 + k] = (tail[..., k : k + 5] * w).sum(axis=-1)
    return out


def interpolate(s: np.ndarray, pci: int) -> np.ndarray:
    """``[..., 400] -> [..., 1200]``: linear interpolation between pilots, extrapolation at the edges.

    Pilot ``m`` sits at subcarrier ``v + 3m`` (``v = PCI mod 3``); between pilots the three subcarriers take
    ``a + r (b - a) / 3``, ``r = 0, 1, 2``; before the first and after the last pilot the end slopes continue.
    """
    v = pci % 3
    n_p = s.shape[-1]
    out = np.empty((*s.shape[:-1], 3 * n_p), dtype=s.dtype)
    a = s[..., :-1]
    d = s[..., 1:] - a
    d *= np.float32(1 / 3)
    core = out[..., v : v + 3 * (n_p - 1)].reshape(*s.shape[:-1], n_p - 1, 3)
    core[..., 0] = a
    np.add(a, d, out=core[..., 1])
    np.add(core[..., 1], d, out=core[..., 2])
    last = v + 3 * (n_p - 1)
    out[..., last] = s[..., -1]
    for n in range(v):  # before the first pilot
        out[..., n] = s[..., 0] + d[..., 0] * (n - v)
    for n in range(last + 1, 3 * n_p):  # after the last pilot
        out[..., n] = s[..., -1] + d[..., -1] * (n - last)
    return out


def _db(x: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 10 * np.log10(x)


def metrics_rows(y: np.ndarray, s: np.ndarray, tti: np.ndarray, cfo: np.ndarray) -> np.ndarray:
    """``[..., 21]`` float32 else.txt rows from LS pilots ``y``, smoothed pilots ``s`` (``[..., 4, 400]``).

    As srsRAN 4G's ``chest_dl.c`` (release_23_11) computes them: per port, RSRP = the mean power of one
    received pilot (``estimate_port``, line 828: before the two-slot average, so the noise of one pilot,
    ``PILOTS_AVERAGED`` times the averaged estimate's) and the noise its pilot-neighbour estimator reads
    (:data:`REFS_NOISE_FACTOR` of one pilot's noise); RSRP_DBM = the largest port's RSRP (``get_rsrp``,
    lines 928-938), SNR_DB = that over the ports' mean noise (``get_snr``, lines 940-948), RSSI and RSRQ
    from port 0 (``get_rssi``/``get_rsrq``, lines 879-898), the cell taken as fully loaded (an idle cell's
    symbols carry only the pilots: its RSSI is lower and its RSRQ higher, docs/results/srslte-crosscheck/).
    """
    p = np.abs(y) ** 2
    var_y = (np.abs(y - s) ** 2).mean(axis=-1) / NOISE_BIAS  # [..., 4] noise of the averaged estimate
    rsrp = p.mean(axis=-1) + (PILOTS_AVERAGED - 1) * var_y  # [..., 4] one pilot's power
    noise = REFS_NOISE_FACTOR * PILOTS_AVERAGED * var_y  # [..., 4] what srsRAN's estimator reads
    rssi = 4 * p.sum(axis=-2).mean(axis=-1)  # 4 sum|y|^2 / 1200 with E|y|^2 = sum over ports, per RE
    out = np.empty((*y.shape[:-2], ELSE_RECORD_FLOATS), dtype=np.float32)
    noise_mean = noise.mean(axis=-1)
    rsrp_max = rsrp.max(axis=-1)
    out[..., _COL["TTI"]] = tti
    out[..., _COL["NOISE_ESTIMATE_DBM"]] = _db(noise_mean) + 30
    out[..., _COL["SNR_DB"]] = _db(rsrp_max / noise_mean)
    out[..., _COL["SNR_DB_0"] : _COL["SNR_DB_3"] + 1] = _db(rsrp / noise)
    out[..., _COL["RSRP_DBM"]] = _db(rsrp_max) + 30
    out[..., _COL["RSRP_NEIGH"]] = 0.0
    out[..., _COL["RSRP_DBM_0"] : _COL["RSRP_DBM_3"] + 1] = _db(rsrp) + 30
    # srsRAN's RSRQ is N_PRB RSRP over the power summed across the 12 N_PRB resource elements of the pilot
    # symbols (get_rsrq: q->rssi is chest_dl_rssi's sum, lines 602-613), i.e. RSRP / (12 x the mean RE
    # power); the mean RE power here is that of a fully loaded cell, every port on every RE (rssi / 4)
    rsrq = rsrp / (12 * (rssi / 4))[..., None]
    out[..., _COL["RSRQ_DB"]] = _db(rsrq[..., 0])
    out[..., _COL["RSRQ_DB_0"] : _COL["RSRQ_DB_3"] + 1] = _db(rsrq)
    out[..., _COL["RSSI_DBM"]] = _db(rssi) + 30
    out[..., _COL["CFO"]] = cfo
    out[..., _COL["SYNC_ERROR"]] = np.nan
    return out


def info_rows(tti: np.ndarray, pci: int) -> np.ndarray:
    """``[T, 5]`` float32 info.txt rows: ``PCI, NOF_PRB, NOF_PORTS, NOF_RX_ANTENNAS, TTI``."""
    out = np.empty((len(tti), INFO_RECORD_FLOATS), dtype=np.float32)
    out[:, 0], out[:, 1], out[:, 2], out[:, 3] = pci, N_PRB, N_PORTS, 1
    out[:, 4] = tti
    return out


def estimate(
    h_pilot: np.ndarray, sigma: np.ndarray, draws: list[Draws], hardware: Hardware, params: LteParams
) -> tuple[np.ndarray, np.ndarray]:
    """srsLTE's estimate of ``L`` channels over ``T`` subframes each, vectorized.

    Args:
        h_pilot: ``[L, 4, 400]`` complex true channel at the pilots.
        sigma: ``[L, 4]`` noise standard deviation (:func:`noise_sigma`).
        draws: ``L`` recordings' random draws, each of ``T`` subframes.
        hardware: fixed per-port offsets.
        params: estimator parameters.

    Returns:
        ``(csi [L, T, 4, n_subcarriers] complex64, metrics [L, T, 21] float32)``.
    """
    tau = np.stack([d.tau_s for d in draws])  # [L, T]
    phi0 = np.stack([d.phi0_rad for d in draws])
    gain = np.stack([d.gain_db for d in draws])
    ramp = _ramp(tau, phi0, gain, params.pci)  # [L, T, 400]
    port = (hardware.port_gain * np.exp(1j * hardware.port_phase_rad)).astype(np.complex64)
    hp = (h_pilot * port[None, :, None]).astype(np.complex64)  # [L, 4, 400]
    noise = np.stack([d.noise for d in draws])  # [L, T, 4, 400]
    y = hp[:, None] * ramp[:, :, None, :]
    y += sigma.astype(np.float32)[:, None, :, None] * noise
    reduced = np.stack([d.reduced for d in draws])  # [L, T]
    if reduced.any():
        outside = ~reduced_crs_pilots(params.pci)
        sel = y[reduced]  # [n_red, 4, 400] copy
        sel[..., outside] = 0
        y[reduced] = sel
    s = smooth(y)
    tti = np.stack([d.tti for d in draws])
    cfo = np.stack([d.cfo for d in draws])
    metrics = metrics_rows(y, s, tti, cfo)
    csi = s if params.n_subcarriers == N_PILOTS else interpolate(s, params.pci)
    return csi, metrics


# ------------------------------------------------------------------------------------------ reference


def estimate_naive(
    h_pilot: np.ndarray, sigma: np.ndarray, d: Draws, hardware: Hardware, params: LteParams
) -> tuple[np.ndarray, np.ndarray]:
    """The same estimate for one location, written one subframe and one port at a time.

    ``h_pilot [4, 400]``, ``sigma [4]``; returns ``(csi [T, 4, n_subcarriers], metrics [T, 21])``. The
    reference for :func:`estimate` (tests) and the naive loop of the benchmark.
    """
    f = subcarrier_offsets_hz()[pilot_indices(params.pci)]
    inside = reduced_crs_pilots(params.pci)
    pil = pilot_indices(params.pci)
    T = len(d.tti)
    csi = np.empty((T, N_PORTS, params.n_subcarriers), dtype=np.complex64)
    metrics = np.empty((T, ELSE_RECORD_FLOATS), dtype=np.float32)
    for t in range(T):
        ys, ss = [], []
        for p in range(N_PORTS):
            y = (
                h_pilot[p]
                * hardware.port_gain[p]
                * 10 ** (d.gain_db[t] / 20)
                * np.exp(1j * (d.phi0_rad[t] + hardware.port_phase_rad[p] - 2 * np.pi * f * d.tau_s[t]))
            )
            y = y + sigma[p] * d.noise[t, p]
            if d.reduced[t]:
                y = np.where(inside, y, 0)
            # srsRAN's edge values (srsran_conv_same_cf): the line through the two end pilots, continued
            # inwards at +4, +3 before the first and outwards at +3, +4 after the last
            head = [4 * y[1] - 3 * y[0], 3 * y[1] - 2 * y[0]]
            tail = [4 * y[-1] - 3 * y[-2], 5 * y[-1] - 4 * y[-2]]
            ext = np.concatenate([head, y, tail])
            s = np.convolve(ext, SMOOTHING_TAPS[::-1], mode="valid")
            if params.n_subcarriers == N_PILOTS:
                csi[t, p] = s
            else:
                n = np.arange(N_SUBCARRIERS)
                re = np.interp(n, pil, s.real)
                im = np.interp(n, pil, s.imag)
                # np.interp holds the end values; srsLTE extrapolates linearly
                lo, hi = n < pil[0], n > pil[-1]
                slope_lo, slope_hi = (s[1] - s[0]) / 3, (s[-1] - s[-2]) / 3
                out = re + 1j * im
                out[lo] = s[0] + slope_lo * (n[lo] - pil[0])
                out[hi] = s[-1] + slope_hi * (n[hi] - pil[-1])
                csi[t, p] = out
            ys.append(y)
            ss.append(s)
        metrics[t] = metrics_rows(np.array(ys), np.array(ss), d.tti[t], d.cfo[t])
    return csi, metrics
