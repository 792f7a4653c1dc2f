"""Odometry: the robot's own odometry against Vicon (:func:`fit_odometry`), and the fitted measurement model
replayed over the true trajectories (:func:`simulate_odometry`), its endpoint errors beside the real
robot's (:func:`endpoint_error`).

Spins (:func:`fit_spins`, :func:`hold_out`): what the straight runs cannot show. While the robot turns,
the wheels slip and scrub, so the rotation the wheel speeds report is the true rotation times ``1 + s``,
where ``s`` is a slip that persists through a spin and changes as the robot turns on: an
Ornstein-Uhlenbeck process over the turned angle (sd ``turn_slip_sd``, correlation angle
``turn_slip_corr_rad``: after turning that far the slip has half-forgotten itself, ``exp(-1)``), and the
forward travel reads ``turn_slip_forward_m_per_rad`` metres per radian turned times ``s / sd`` off. The
parameters are chosen on a grid by the likelihood of the real runs' endpoint and heading errors under the
replay's simulated ones (log-normal, each run and measure), fitted on four runs and scored on the fifth
(the real endpoint against the replay's 90 % band).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from opencsi.core.thymio import GEOMETRY
from studies.thymio_vicon.recordings import RUNS, SAMPLE_PERIOD_S, default_data_dir, load_run

#: axle track assumed when splitting pose increments into wheel travel (the Thymio's, twin.toml [geometry])
AXLE_TRACK_M = GEOMETRY.axle_track_m


def wheel_travel_m(pose: np.ndarray, axle_track_m: float = AXLE_TRACK_M) -> np.ndarray:
    """Per-increment wheel travel ``[n-1, 2]`` (left, right) in metres from a pose track ``[n, 3]``.

    The forward component of each increment (projected on the mean heading) plus or minus half the
    heading change times the track.
    """
    d = np.diff(pose[:, :2], axis=0)
    yaw_mid = pose[:-1, 2] + 0.5 * np.diff(pose[:, 2])
    ds = d[:, 0] * np.cos(yaw_mid) + d[:, 1] * np.sin(yaw_mid)
    dth = np.diff(pose[:, 2])
    return np.column_stack([ds - 0.5 * axle_track_m * dth, ds + 0.5 * axle_track_m * dth])


def integrate_wheels(
    start: np.ndarray, travel_m: np.ndarray, axle_track_m: float = AXLE_TRACK_M
) -> np.ndarray:
    """Dead reckoning (midpoint rule) from ``start`` ``[3]`` over wheel travel ``[n, 2]`` -> ``[n+1, 3]``."""
    ds = travel_m.mean(axis=1)
    dth = (travel_m[:, 1] - travel_m[:, 0]) / axle_track_m
    yaw = start[2] + np.concatenate([[0.0], np.cumsum(dth)])
    mid = yaw[:-1] + 0.5 * dth
    x = start[0] + np.concatenate([[0.0], np.cumsum(ds * np.cos(mid))])
    y = start[1] + np.concatenate([[0.0], np.cumsum(ds * np.sin(mid))])
    return np.column_stack([x, y, yaw])


def align_to_start(track: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Move a pose track ``[n, 3]`` rigidly so that its first pose equals ``start`` ``[3]``."""
    rot = start[2] - track[0, 2]
    c, s = np.cos(rot), np.sin(rot)
    d = track[:, :2] - track[0, :2]
    xy = np.column_stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1]]) + start[:2]
    return np.column_stack([xy, track[:, 2] + rot])


@dataclass(frozen=True)
class EndpointError:
    """Odometry against truth at the end of a run."""

    path_m: float  #: true path length
    shortfall_pct: float  #: (true path - odometric path) / true path, in percent (positive = short)
    endpoint_m: float  #: distance between the odometric and the true end position
    heading_deg: float  #: |odometric - true| end heading


def endpoint_error(gt: np.ndarray, odom: np.ndarray) -> EndpointError:
    """Compare an odometric track with the true one, both ``[n, 3]``, after aligning the starts."""
    od = align_to_start(odom, gt[0])
    path_gt = float(np.sum(np.hypot(*np.diff(gt[:, :2], axis=0).T)))
    path_od = float(np.sum(np.hypot(*np.diff(od[:, :2], axis=0).T)))
    return EndpointError(
        path_gt,
        100.0 * (path_gt - path_od) / path_gt,
        float(np.hypot(*(od[-1, :2] - gt[-1, :2]))),
        float(np.degrees(abs(od[-1, 2] - gt[-1, 2]))),
    )


@dataclass(frozen=True)
class OdometryFit:
    """Result of :func:`fit_odometry`: the robot's odometry increments against Vicon's.

    Increment model (per 0.1 s sample): ``ds_odo = k_s ds_true + e_s`` and
    ``dyaw_odo = k_yaw dyaw_true + k_drift ds_true + e_yaw``. In the twin's wheel terms: both measured wheel
    speeds scale by ``k_s``; the right one reads ``1 + wheel_imbalance`` times the left (a heading drift
    per metre); the odometry's axle-track constant is ``k_s / k_yaw`` times the true one; and the random
    errors are white noise on the 100 Hz measured speeds.

    Attributes:
        k_s, k_yaw, k_drift_rad_per_m: the fitted increment model.
        wheel_imbalance: right/left measured-speed ratio minus 1 (``k_drift * track / k_s``).
        travel_noise_sd_m: per-wheel random travel error per 0.1 s implied by the speed noise.
        speed_noise_sd_units: the same as white noise on 100 Hz measured speeds, in Thymio speed units.
        real: per run, the real robot's endpoint error.
    """

    k_s: float
    k_yaw: float
    k_drift_rad_per_m: float
    wheel_imbalance: float
    travel_noise_sd_m: float
    speed_noise_sd_units: float
    real: dict[str, EndpointError]
    #: the slip in turns (see the module): sd of ``s``, its correlation angle, the forward error per radian
    turn_slip_sd: float = 0.0
    turn_slip_corr_rad: float = math.pi / 2
    turn_slip_forward_m_per_rad: float = 0.0
    #: the rotation the wheels report at a yaw rate of ``turn_gain_rate_rad_s`` and above, per true
    #: rotation (1 - g of it lost to scrub); below that rate the loss falls linearly to none
    turn_gain: float = 1.0
    turn_gain_rate_rad_s: float = 0.5


def _increments(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.diff(pose[:, :2], axis=0)
    yaw_mid = pose[:-1, 2] + 0.5 * np.diff(pose[:, 2])
    return d[:, 0] * np.cos(yaw_mid) + d[:, 1] * np.sin(yaw_mid), np.diff(pose[:, 2])


def fit_odometry(
    data_dir: Path | None = None,
    runs: tuple[str, ...] = RUNS,
    speed_scale_m_s_per_unit: float = 0.332e-3,
    motor_rate_hz: float = 100.0,
    axle_track_m: float = AXLE_TRACK_M,
    noise_grid_units: tuple[float, ...] = (0.0, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0),
    n_sim: int = 20,
    seed: int = 0,
) -> OdometryFit:
    """Fit the increment model of :class:`OdometryFit` to the robot's own odometry against Vicon.

    ``k_s`` as the ratio of summed forward travel over the straight runs; the drift per metre from the
    straight runs (their summed heading error over their travel); ``k_yaw`` by least squares over all
    increments after the drift. The speed noise is the value on
    ``noise_grid_units`` whose simulated endpoint and heading errors (median of ``n_sim``) best match the
    real ones in log ratio: the per-increment residuals are dominated by the two logs' timing jitter and
    would overstate it many times.
    """
    data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
    loaded = [load_run(data_dir, n) for n in runs]
    inc = [(_increments(r.gt), _increments(r.odom)) for r in loaded]
    ds_t = np.concatenate([g[0] for g, _ in inc])
    # ratios of sums over the straight runs (the survey's motion; spins make ds noise): the logs' timing
    # jitter makes per-increment regressions through the origin biased
    straight = [i for i, r in enumerate(loaded) if r.name.startswith("forward")] or list(range(len(loaded)))
    k_s = float(sum(inc[i][1][0].sum() for i in straight) / sum(inc[i][0][0].sum() for i in straight))
    s_ds = np.concatenate([inc[i][0][0] for i in straight])
    s_err = np.concatenate([inc[i][1][1] - inc[i][0][1] for i in straight])
    k_drift = float(np.sum(s_err) / np.sum(s_ds))
    dy_t = np.concatenate([g[1] for g, _ in inc])
    dy_o = np.concatenate([o[1] for _, o in inc]) - k_drift * ds_t
    k_yaw = float(np.dot(dy_o, dy_t) / np.dot(dy_t, dy_t))
    imbalance = k_drift * axle_track_m / k_s
    real = {r.name: endpoint_error(r.gt, r.odom) for r in loaded}

    best = None
    for sd in noise_grid_units:
        fit = OdometryFit(k_s, k_yaw, k_drift, imbalance, 0.0, sd, real)
        rng = np.random.default_rng(seed)
        cost = 0.0
        for r in loaded:
            sims = [
                endpoint_error(
                    r.gt,
                    simulate_odometry(r.gt, fit, rng, speed_scale_m_s_per_unit, motor_rate_hz, axle_track_m),
                )
                for _ in range(n_sim)
            ]
            for f in ("endpoint_m", "heading_deg"):
                sim_med = float(np.median([getattr(x, f) for x in sims]))
                cost += np.log((sim_med + 1e-3) / (getattr(real[r.name], f) + 1e-3)) ** 2
        if best is None or cost < best[0]:
            best = (cost, sd)
    sd = best[1]
    travel_sd = sd * np.sqrt(motor_rate_hz * SAMPLE_PERIOD_S) * speed_scale_m_s_per_unit / motor_rate_hz
    return OdometryFit(k_s, k_yaw, k_drift, imbalance, float(travel_sd), float(sd), real)


def simulate_odometry(
    gt: np.ndarray,
    fit: OdometryFit,
    rng: np.random.Generator,
    speed_scale_m_s_per_unit: float = 0.332e-3,
    motor_rate_hz: float = 100.0,
    axle_track_m: float = AXLE_TRACK_M,
) -> np.ndarray:
    """The twin's odometry model over a true track -> odometric poses ``[n, 3]`` at the track's samples.

    Measured wheel speed = ``k_s * (1 -+ imbalance/2) *`` true + white noise at 100 Hz, with the rotation
    seen ``1 + s`` times the true one and the forward travel off by the slip's forward term in turns (the
    module; nothing without ``turn_slip_sd``), integrated with an axle-track constant ``k_s / k_yaw``
    times the true one.
    """
    true = wheel_travel_m(gt, axle_track_m)
    n_sub = int(round(motor_rate_hz * SAMPLE_PERIOD_S))
    noise = rng.normal(0.0, fit.speed_noise_sd_units, size=(len(true), n_sub, 2)).sum(axis=1)
    gain = fit.k_s * np.array([1.0 - fit.wheel_imbalance / 2, 1.0 + fit.wheel_imbalance / 2])
    if fit.turn_slip_sd > 0.0 or fit.turn_gain != 1.0:
        mean = true.mean(axis=1)
        half = 0.5 * (true[:, 1] - true[:, 0])
        turned = np.abs(2.0 * half / axle_track_m)
        gain_t = turn_gain_at(turned / SAMPLE_PERIOD_S, fit.turn_gain, fit.turn_gain_rate_rad_s)
        slip = np.zeros(len(true))
        fwd = mean
        if fit.turn_slip_sd > 0.0:
            slip = turn_slip(turned, fit.turn_slip_sd, fit.turn_slip_corr_rad, rng.normal(size=len(true)))
            fwd = mean + fit.turn_slip_forward_m_per_rad * turned * slip / fit.turn_slip_sd
        h = half * gain_t * (1.0 + slip)
        true = np.column_stack([fwd - h, fwd + h])
    meas = true * gain + noise * speed_scale_m_s_per_unit / motor_rate_hz
    return integrate_wheels(gt[0], meas, axle_track_m * fit.k_s / fit.k_yaw)


def turn_gain_at(rate_rad_s, gain: float, full_rate_rad_s: float):
    """The rotation the wheels report per true rotation at yaw rates ``rate_rad_s`` (``>= 0``): ``gain``
    at ``full_rate_rad_s`` and above, falling linearly to 1 at rest (a float or an array)."""
    return 1.0 - (1.0 - gain) * np.minimum(np.asarray(rate_rad_s) / full_rate_rad_s, 1.0)


def turn_slip(turned_rad: np.ndarray, sd: float, corr_rad: float, eps: np.ndarray) -> np.ndarray:
    """The slip ``s`` after each increment: an Ornstein-Uhlenbeck process over the turned angle, started
    at 0, ``s_k = a_k s_(k-1) + sqrt(1 - a_k^2) sd eps_k`` with ``a_k = exp(-|turned_k| / corr_rad)`` (the
    exact discretisation: the same process whatever the increments)."""
    out = np.empty(len(turned_rad))
    s = 0.0
    for k, (dth, e) in enumerate(zip(turned_rad.tolist(), eps.tolist(), strict=True)):
        a = math.exp(-dth / corr_rad)
        s = a * s + math.sqrt(max(1.0 - a * a, 0.0)) * sd * e
        out[k] = s
    return out


#: the spin model's grid (:func:`fit_spins`): the slip's sd, correlation angle and forward error per
#: radian, with the odometry's yaw gain ``k_yaw`` 1 (the twin's odometry integrates with the true track;
#: fitted freely on all five runs it comes out 1.0 too, and with four runs it trades against the slip)
SPIN_GRID = {
    "k_yaw": (1.0,),
    "turn_gain": (0.85, 0.88, 0.91, 0.94),
    "turn_gain_rate_rad_s": (0.3, 0.6, 1.0),
    "turn_slip_sd": (0.02, 0.05, 0.1, 0.2),
    "turn_slip_corr_rad": (math.pi,),
    "turn_slip_forward_m_per_rad": (0.0, 0.01),
}
#: the replay's two measures of a run's odometry
MEASURES = ("endpoint_m", "heading_deg")


def _replays(gt, fit, n_sim, seed) -> list[EndpointError]:
    rng = np.random.default_rng(seed)
    return [endpoint_error(gt, simulate_odometry(gt, fit, rng)) for _ in range(n_sim)]


def spin_cost(fit: OdometryFit, gts: dict[str, np.ndarray], n_sim: int = 20, seed: int = 0) -> float:
    """The negative log-likelihood of the real runs' endpoint and heading errors under the replay's
    (a log-normal fitted to ``n_sim`` replays per run and measure; 1 mm and 0.001° added before logs)."""
    cost = 0.0
    for name, gt in gts.items():
        sims = _replays(gt, fit, n_sim, seed)
        for f in MEASURES:
            lv = np.log(np.array([getattr(x, f) for x in sims]) + 1e-3)
            mu, sd = float(lv.mean()), float(lv.std()) + 1e-3
            z = (math.log(getattr(fit.real[name], f) + 1e-3) - mu) / sd
            cost += 0.5 * z * z + math.log(sd)
    return cost


def fit_spins(
    base: OdometryFit, gts: dict[str, np.ndarray], grid: dict[str, tuple] = SPIN_GRID, n_sim: int = 20
) -> OdometryFit:
    """``base`` with the spin model's parameters (and ``k_yaw``) of the grid point that best explains the
    runs ``gts`` (:func:`spin_cost`)."""
    keys = list(grid)
    best = None
    for values in itertools.product(*(grid[k] for k in keys)):
        cand = replace(base, **dict(zip(keys, values, strict=True)))
        c = spin_cost(cand, gts, n_sim)
        if best is None or c < best[0]:
            best = (c, cand)
    return best[1]


@dataclass(frozen=True)
class HeldOut:
    """One run scored by the spin model fitted on the other four."""

    run: str
    fit: OdometryFit
    real: EndpointError
    #: the replay's 5th and 95th percentiles of the endpoint error (m) and of the heading error (deg)
    endpoint_band_m: tuple[float, float]
    heading_band_deg: tuple[float, float]
    #: the same band with the straight-run model alone (no slip, the least-squares k_yaw)
    endpoint_band_no_slip_m: tuple[float, float] = field(default=(math.nan, math.nan))

    @property
    def endpoint_inside(self) -> bool:
        return self.endpoint_band_m[0] <= self.real.endpoint_m <= self.endpoint_band_m[1]

    @property
    def heading_inside(self) -> bool:
        return self.heading_band_deg[0] <= self.real.heading_deg <= self.heading_band_deg[1]


def hold_out(
    data_dir: Path | None = None, runs: tuple[str, ...] = RUNS, n_band: int = 200, seed: int = 1
) -> tuple[OdometryFit, list[HeldOut]]:
    """The spin model fitted on all ``runs``, and each run scored by the model fitted on the others: its
    real endpoint and heading errors against the replay's 90 % bands (``n_band`` replays)."""
    data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
    base = fit_odometry(data_dir, runs)
    gts = {n: load_run(data_dir, n).gt for n in runs}
    out = []
    for name in runs:
        fit = fit_spins(base, {n: g for n, g in gts.items() if n != name})
        sims = _replays(gts[name], fit, n_band, seed)
        plain = _replays(gts[name], base, n_band, seed)

        def band(xs, f):
            v = np.array([getattr(x, f) for x in xs])
            return (float(np.percentile(v, 5)), float(np.percentile(v, 95)))

        out.append(
            HeldOut(
                name,
                fit,
                base.real[name],
                band(sims, "endpoint_m"),
                band(sims, "heading_deg"),
                band(plain, "endpoint_m"),
            )
        )
    return fit_spins(base, gts), out
