"""A room's measured statistics: what a room README and ``opencsi rooms`` report.

For a channel twin (any model) over its room's survey area, antenna at the configured height:

* ``delay_spread_ns`` / ``k_factor_db``: median per port over random positions (from the model's paths;
  a model without paths: the delay spread of the power delay profile of its 1200-subcarrier response,
  no K-factor);
* ``fingerprint_rho``: mean amplitude-fingerprint correlation (each port's mean level removed) at 1, 2, 5
  and 10 cm in random directions, the noise-free pilot amplitudes;
* ``band_power_range_db`` / ``small_scale_sd_db`` per port: the survey area is cut into patches of
  :data:`PATCH_M`; a patch's mean band power (dB, mean over the pilots) is the large-scale level, the
  standard deviation of the band power inside a patch the small-scale spread. The range is the 5-95 %
  spread of the patch levels (how much position the smooth levels carry), the spread the median over
  patches;
* ``positions_without_path`` / ``patch_points_without_path``: sampled points no path reaches (Sionna RT
  inside a solid obstacle: it does not refract), left out of the statistics above;
* ``centroid_median_cm``: the no-information baseline (every point predicted at the centroid) on the
  paper's grid (8 lines of 5 m, 50 cm apart, 1 cm steps) from the survey area's corner.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np

from opencsi.twin.channel import lte
from opencsi.twin.channel.geometry import centroid_errors_m, survey_grid
from opencsi.twin.channel.paths import delay_spread_s, k_factor_db

#: side of the square patches that separate large-scale level from small-scale spread: several
#: wavelengths (14.07 cm at 2.13 GHz) so a patch averages the fading
PATCH_M = 0.5
DISTANCES_CM = (1, 2, 5, 10)


def fingerprint_correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[L]`` Pearson correlation of amplitude fingerprints ``[L, ports, K]``, each port's mean removed."""
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - b.mean(axis=-1, keepdims=True)
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    return (a * b).sum(axis=1) / np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))


def _pdp_delay_spread_ns(h: np.ndarray, df_hz: float) -> np.ndarray:
    """``[L, P]`` RMS delay spread of the power delay profile of ``[L, P, K]`` frequency responses."""
    p = np.abs(np.fft.ifft(h, axis=-1)) ** 2
    tau = np.arange(h.shape[-1]) / (h.shape[-1] * df_hz)
    w = p / p.sum(axis=-1, keepdims=True)
    mean = (w * tau).sum(-1)
    return np.sqrt(np.maximum((w * tau**2).sum(-1) - mean**2, 0)) * 1e9


#: positions per model call: any for a model whose response at a position does not depend on the others
#: (the image-source engine). Sionna RT's path solver finds a few fewer paths per receiver the more receivers
#: one call traces (measured on the default room: 660 paths and 22.8 ns delay spread at a position traced
#: with 7 others, 669 and 23.0 ns alone; at most 362 paths a position with 255 others), so its statistics
#: are measured in the batches ``opencsi generate`` traces (``--chunk-locations``, default 8)
BATCH = {"SionnaRtModel": 8}


def room_statistics(
    twin, *, n_positions: int = 200, per_patch: int = 12, seed: int = 1, batch: int | None = None
) -> dict:
    """The statistics of the module's doc for a :class:`opencsi.twin.channel.twin.ChannelTwin`.

    ``batch``: positions per model call (default :data:`BATCH` of the model, else 256); the values do
    not depend on it for a model whose response at a position does not depend on the others'.
    """
    room = twin.room
    lo, hi = room.survey_min_m, room.survey_max_m
    rng = np.random.default_rng(seed)
    margin = np.minimum(0.2, (hi - lo) / 4)
    pos = rng.uniform(lo + margin, hi - margin, (n_positions, 2))
    model_name = type(twin.model).__name__
    step = int(batch or BATCH.get(model_name, 256))

    def pilots(p: np.ndarray) -> np.ndarray:
        return np.concatenate([twin.pilot_channel(p[i : i + step]) for i in range(0, len(p), step)])

    out: dict = {"room": room.name, "model": model_name, "positions": n_positions, "per_patch": per_patch}
    out.update(_delay_statistics(twin, pos, step))
    out.update(_fingerprint_statistics(pos, rng, pilots))
    out.update(_patch_statistics(lo, hi, rng, per_patch, twin.model.n_ports, pilots))
    grid = survey_grid(room)
    out["centroid_median_cm"] = float(np.median(centroid_errors_m(grid)) * 100)
    out["grid_inside_obstacles"] = int(
        sum(
            ob.contains(np.c_[grid, np.full(len(grid), twin.cfg.antenna_offset_m[2])]).sum()
            for ob in room.obstacles
        )
    )
    return out


def _delay_statistics(twin, pos: np.ndarray, step: int) -> dict:
    """Median RMS delay spread (ns) and K-factor (dB, for a path model) per port over ``pos``."""
    n_ports = twin.model.n_ports
    n_positions = len(pos)
    if not hasattr(twin.model, "paths"):
        h = np.concatenate([twin.full_channel(pos[i : i + step]) for i in range(0, n_positions, step)])
        with np.errstate(invalid="ignore"):
            ds_ns = _pdp_delay_spread_ns(h, lte.SUBCARRIER_SPACING_HZ)
        return {"delay_spread_ns": np.nanmedian(ds_ns, axis=0).tolist(), "k_factor_db": None}
    ds, kf = [], []
    for i in range(0, n_positions, step):
        paths = twin.paths(pos[i : i + step])
        with np.errstate(divide="ignore", invalid="ignore"):  # a position no path reaches: NaN
            ds.append([delay_spread_s(paths, p) for p in range(n_ports)])
            kf.append([k_factor_db(paths, p) for p in range(n_ports)])
    return {
        "delay_spread_ns": [
            float(np.nanmedian(np.concatenate([d[p] for d in ds])) * 1e9) for p in range(n_ports)
        ],
        "k_factor_db": [float(np.nanmedian(np.concatenate([k[p] for k in kf]))) for p in range(n_ports)],
    }


def _fingerprint_statistics(
    pos: np.ndarray, rng: np.random.Generator, pilots: Callable[[np.ndarray], np.ndarray]
) -> dict:
    """Fingerprint correlation a step of each of :data:`DISTANCES_CM` away; positions no path reaches."""
    n_positions = len(pos)
    ang = rng.uniform(0, 2 * np.pi, n_positions)
    u = np.c_[np.cos(ang), np.sin(ang)]
    a0 = np.abs(pilots(pos))
    out: dict = {}
    # a position no path reaches (inside a solid obstacle for Sionna RT, which does not refract) has no
    # fingerprint, delay spread or level: left out of every statistic, and counted
    out["positions_without_path"] = int((a0.reshape(len(a0), -1).max(axis=1) == 0).sum())
    with np.errstate(divide="ignore", invalid="ignore"):
        out["fingerprint_rho"] = {
            str(d): float(np.nanmean(fingerprint_correlation(a0, np.abs(pilots(pos + d / 100 * u)))))
            for d in DISTANCES_CM
        }
    return out


def _patch_statistics(
    lo: np.ndarray,
    hi: np.ndarray,
    rng: np.random.Generator,
    per_patch: int,
    n_ports: int,
    pilots: Callable[[np.ndarray], np.ndarray],
) -> dict:
    """Band power spread across :data:`PATCH_M` patches and the small-scale spread within them (dB)."""
    out: dict = {}
    nx = max(1, int(np.floor((hi[0] - lo[0]) / PATCH_M)))
    ny = max(1, int(np.floor((hi[1] - lo[1]) / PATCH_M)))
    cx = lo[0] + PATCH_M * (np.arange(nx) + 0.5)
    cy = lo[1] + PATCH_M * (np.arange(ny) + 0.5)
    centres = np.stack(np.meshgrid(cx, cy), axis=-1).reshape(-1, 2)
    offs = rng.uniform(-PATCH_M / 2 + 0.01, PATCH_M / 2 - 0.01, (len(centres), per_patch, 2))
    pts = (centres[:, None] + offs).reshape(-1, 2)
    power = np.mean(np.abs(pilots(pts)) ** 2, axis=-1)
    out["patch_points_without_path"] = int((power.max(axis=1) == 0).sum())
    with np.errstate(divide="ignore"):
        band_db = 10 * np.log10(np.where(power > 0, power, np.nan)).reshape(len(centres), per_patch, n_ports)
    with warnings.catch_warnings():  # a patch no path reaches at all: NaN, left out as its points are
        warnings.simplefilter("ignore", RuntimeWarning)
        level = np.nanmean(band_db, axis=1)  # [patches, ports]
        out["band_power_range_db"] = (
            np.nanpercentile(level, 95, axis=0) - np.nanpercentile(level, 5, axis=0)
        ).tolist()
        out["small_scale_sd_db"] = np.nanmedian(np.nanstd(band_db, axis=1), axis=0).tolist()
    return out


def format_statistics(s: dict) -> str:
    """A Markdown table of :func:`room_statistics`, one row per port."""
    rho = ", ".join(f"{d} cm {s['fingerprint_rho'][str(d)]:.2f}" for d in DISTANCES_CM)
    lines = [
        "| port | delay spread (ns) | K-factor (dB) | band-power range 5-95 % (dB) "
        "| small-scale spread (dB) |",
        "|---|---|---|---|---|",
    ]
    for p in range(len(s["delay_spread_ns"])):
        k = "—" if s["k_factor_db"] is None else f"{s['k_factor_db'][p]:.1f}"
        lines.append(
            f"| {p} | {s['delay_spread_ns'][p]:.1f} | {k} | {s['band_power_range_db'][p]:.1f} | "
            f"{s['small_scale_sd_db'][p]:.2f} |"
        )
    lines.append("")
    lines.append(
        f"Amplitude-fingerprint correlation: {rho}. Centroid baseline on the paper grid: median "
        f"{s['centroid_median_cm']:.0f} cm."
    )
    return "\n".join(lines)


def format_engines(by_engine: dict[str, dict]) -> str:
    """A Markdown table of :func:`room_statistics` of several engines side by side: one row per statistic
    (ports 0-3 joined by ``/``), one column per engine."""
    engines = list(by_engine)

    def ports(key: str, fmt: str):
        return [
            "—" if by_engine[e].get(key) is None else " / ".join(format(v, fmt) for v in by_engine[e][key])
            for e in engines
        ]

    rows = [
        ("delay spread, ports 0-3 (ns)", ports("delay_spread_ns", ".1f")),
        ("K-factor, ports 0-3 (dB)", ports("k_factor_db", ".1f")),
        ("band-power range 5-95 %, ports 0-3 (dB)", ports("band_power_range_db", ".1f")),
        ("small-scale spread, ports 0-3 (dB)", ports("small_scale_sd_db", ".2f")),
        (
            "fingerprint correlation at " + " / ".join(f"{d}" for d in DISTANCES_CM) + " cm",
            [
                " / ".join(f"{by_engine[e]['fingerprint_rho'][str(d)]:.2f}" for d in DISTANCES_CM)
                for e in engines
            ],
        ),
        (
            "centroid baseline, paper grid (cm)",
            [f"{by_engine[e]['centroid_median_cm']:.0f}" for e in engines],
        ),
        (
            "random positions / points per patch",
            [f"{by_engine[e]['positions']} / {by_engine[e].get('per_patch', 12)}" for e in engines],
        ),
    ]
    missed = {
        e: (by_engine[e].get("positions_without_path", 0), by_engine[e].get("patch_points_without_path", 0))
        for e in engines
    }
    if any(sum(m) for m in missed.values()):
        rows.append(("points no path reaches: random / patch", [f"{a} / {b}" for a, b in missed.values()]))
    lines = ["| statistic | " + " | ".join(engines) + " |", "|---" * (len(engines) + 1) + "|"]
    lines += [f"| {name} | " + " | ".join(cells) + " |" for name, cells in rows]
    return "\n".join(lines)
