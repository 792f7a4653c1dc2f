"""``python -m studies.thymio_vicon``: the calibration report quoted in ``assets/thymio/README.md``."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from studies.thymio_vicon.ground import fit_ground_model
from studies.thymio_vicon.inertia import compare_inertia
from studies.thymio_vicon.odometry import endpoint_error, fit_odometry, hold_out, simulate_odometry
from studies.thymio_vicon.recordings import SAMPLE_PERIOD_S, default_data_dir, load_run


def report(data_dir: Path | None = None, seed: int = 0) -> str:
    """The calibration report (text) quoted in ``assets/thymio/README.md``."""
    gf = fit_ground_model(data_dir)
    of = fit_odometry(data_dir)
    p = gf.params
    lines = [
        "Ground sensor model vs the real Thymio (Vicon replay, leave-one-run-out):",
        f"  map in the Vicon frame: offset ({gf.registration.offset_m[0] * 1000:.1f}, "
        f"{gf.registration.offset_m[1] * 1000:.1f}) mm, "
        f"rotation {np.degrees(gf.registration.rotation_rad):.2f} deg; "
        f"sensors as the data see them at x {gf.registration.sensor_x_m * 1000:.1f} mm, "
        f"y +-{gf.registration.sensor_y_m * 1000:.1f} mm (REFERENCE: 72, 11.5)",
        f"  fitted: centre {p.centre:.3f}, slope {p.slope:.2f}, gain L/R {p.gain[0]:.0f}/{p.gain[1]:.0f}, "
        f"offset L/R {p.offset[0]:.0f}/{p.offset[1]:.0f}, spatial sd {p.spatial_sd_m * 1000:.1f} mm, "
        f"noise sd (one-colour patches) {p.noise_sd:.1f}",
        "  run                      lag[s]  RMSE(fit,LOO)  corr   RMSE(Enki params)  sd(trace)",
    ]
    for name in gf.rmse_loo:
        lines.append(
            f"  {name:24s} {gf.registration.lags_samples[name] * SAMPLE_PERIOD_S:+6.2f}  "
            f"{gf.rmse_loo[name]:13.1f}  "
            f"{gf.corr_loo[name]:.3f}  {gf.rmse_enki[name]:17.1f}  {gf.level_std[name]:9.1f}"
        )
    rm = np.array(list(gf.rmse_loo.values()))
    lines.append(
        f"  median RMSE {np.median(rm):.1f} delta units "
        f"({np.median(rm) / np.median(list(gf.level_std.values())):.2f} of the traces' sd)"
    )
    lines += [
        "",
        "Odometry (wheel-speed measurement model fitted to the robot's own odometry):",
        f"  k_s {of.k_s:.4f} (odometry {100 * (1 - of.k_s):.2f} % short), k_yaw {of.k_yaw:.4f}, "
        f"drift {np.degrees(of.k_drift_rad_per_m):.2f} deg/m "
        f"(wheel imbalance {100 * of.wheel_imbalance:+.2f} %); "
        f"travel noise {of.travel_noise_sd_m * 1000:.3f} mm per wheel per 0.1 s "
        f"= {of.speed_noise_sd_units:.1f} units white noise on 100 Hz speeds",
        "  run                      path[m]  real: short[%] end[cm] head[deg]   twin (median of 20): "
        "short[%] end[cm] head[deg]",
    ]
    rng = np.random.default_rng(seed)
    data_dir = Path(data_dir) if data_dir is not None else default_data_dir()
    for name, real in of.real.items():
        gt = load_run(data_dir, name).gt
        sims = [endpoint_error(gt, simulate_odometry(gt, of, rng)) for _ in range(20)]
        med = [
            float(np.median([getattr(s, f) for s in sims]))
            for f in ("shortfall_pct", "endpoint_m", "heading_deg")
        ]
        lines.append(
            f"  {name:24s} {real.path_m:7.3f}  {real.shortfall_pct:14.2f} {real.endpoint_m * 100:7.1f} "
            f"{real.heading_deg:9.1f}   {med[0]:28.2f} {med[1] * 100:7.1f} {med[2]:9.1f}"
        )
    full, held = hold_out(data_dir)
    lines += [
        "",
        "Spins (turn scrub and slip on the measured rotation; fitted on four runs, scored on the fifth):",
        f"  fitted on all five: turn gain {full.turn_gain:.2f} at >= {full.turn_gain_rate_rad_s:.1f} rad/s, "
        f"slip sd {full.turn_slip_sd:.2f}, correlation {full.turn_slip_corr_rad:.2f} rad, "
        f"forward {full.turn_slip_forward_m_per_rad * 1000:.0f} mm/rad",
        "  held out                 fit on the other four (gain, rate, sd, fwd)   real end[cm]  90% band"
        "      real head[deg]  90% band       straight-run model's end band",
    ]
    for h in held:
        f = h.fit
        lines.append(
            f"  {h.run:24s} {f.turn_gain:.2f} {f.turn_gain_rate_rad_s:.1f} {f.turn_slip_sd:.2f} "
            f"{f.turn_slip_forward_m_per_rad * 1000:3.0f}{'':24s} {h.real.endpoint_m * 100:5.1f}  "
            f"{h.endpoint_band_m[0] * 100:5.1f}-{h.endpoint_band_m[1] * 100:5.1f} "
            f"{'in ' if h.endpoint_inside else 'OUT'}   {h.real.heading_deg:5.1f}  "
            f"{h.heading_band_deg[0]:5.1f}-{h.heading_band_deg[1]:5.1f} "
            f"{'in ' if h.heading_inside else 'OUT'}   "
            f"{h.endpoint_band_no_slip_m[0] * 100:5.1f}-{h.endpoint_band_no_slip_m[1] * 100:5.1f}"
        )
    lines += [
        "",
        "URDF inertia flag: the twin driven through each run's true wheel motion, inertia from the shapes / "
        "from the URDF:",
        "  run                      end off Vicon [cm] shapes / URDF   "
        "the two apart: end, max [mm], heading [deg]",
    ]
    for r in compare_inertia(data_dir):
        lines.append(
            f"  {r.run:24s} {r.end_off_vicon_m[0] * 100:5.1f} / {r.end_off_vicon_m[1] * 100:5.1f}"
            f"{'':22s}{r.end_apart_m * 1000:5.2f}, {r.max_apart_m * 1000:5.2f}, {r.heading_apart_deg:5.2f}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    logging.basicConfig(level=logging.INFO)
    print(report())
