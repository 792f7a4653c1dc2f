"""A spatially consistent synthetic radio map, straight to features, for tests and method comparison.

Not the channel twin (that is ``twin/channel``); a small stand-in with the properties that
matter to localization, built from docs/reference.md §3, §4:

- two ceiling "Dots" 1 m apart, two antenna ports each (docs/reference.md §1: 4 ports, 2 per Dot);
- spherical waves from the ports, direct plus ``n_scatterers`` fixed point scatterers (Rician K 7 dB, §4)
  with a complex gain
  per (scatterer, port): ``H_p(f_k; r) = sum_i a_{p,i}(r) exp(-j 2 pi (f_c + f_k) tau_i(r))`` with f_c in
  the exponent (§4), so the field decorrelates over about lambda/2 = 7 cm and has a 1/d large-scale trend;
- per snapshot a random common phase phi0 and a timing offset tau0 (``exp(j(phi0 - 2 pi f_k tau0))``,
  §3), fixed per-port phase offsets, and complex Gaussian noise at ``snr_db`` per resource element;
- then the paper's phase sanitisation (§1 step 4): unwrap along the points, fit a line to port 0's phase
  and subtract it from all four ports. Output features ``[N, 2, 39, 4]``: amplitude (linear) and phase.

Grid: ``n_lines`` straight lines ``line_spacing_m`` apart along x, ``n_points`` stops ``step_m`` apart.
"""

from __future__ import annotations

import argparse

import numpy as np

from opencsi._version import code_version
from opencsi.localization.data import FeatureSet, save_features

#: EARFCN 203 downlink carrier (docs/reference.md, "LTE downlink and srsLTE's channel estimate").
CARRIER_HZ = 2130.3e6
SPEED_OF_LIGHT_M_S = 299_792_458.0
#: the 39 feature points: 400 pilots every 3rd subcarrier of 15 kHz (45 kHz apart), averaged over 11 and
#: every 10th kept (docs/reference.md §1.3 steps 1 and 6) -> 39 points 450 kHz apart, centred on the carrier.
POINT_SPACING_HZ = 10 * 3 * 15e3
POINT_OFFSETS_HZ = (np.arange(39) - 19) * POINT_SPACING_HZ


def grid_positions(
    n_lines: int,
    n_points: int,
    step_m: float,
    line_spacing_m: float = 0.5,
    origin_m: tuple[float, float] = (0.5, 0.5),
) -> np.ndarray:
    """Stop positions float64 ``[n_lines * n_points, 2]`` (x, y) metres, line by line, ids in that order."""
    xs = origin_m[0] + step_m * np.arange(n_points)
    ys = origin_m[1] + line_spacing_m * np.arange(n_lines)
    yy, xx = np.meshgrid(ys, xs, indexing="ij")
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


def channel_response(
    position_m: np.ndarray,
    rng: np.random.Generator,
    n_scatterers: int = 24,
    room_m: tuple[float, float, float] = (6.0, 5.5, 3.0),
    rx_height_m: float = 0.1,
    k_factor_db: float = 7.0,
) -> np.ndarray:
    """Noise-free CFR complex128 ``[L, 4, 39]`` at each position (the room is drawn from ``rng``).

    Args:
        position_m: float ``[L, 2]`` receiver (x, y), metres; the receiver is ``rx_height_m`` above floor.
        rng: draws the scatterers' positions and gains.
        n_scatterers: fixed point scatterers in the room.
        room_m: room size (x, y, z) metres; the Dots hang from the ceiling at its centre, 1 m apart.
        k_factor_db: Rician K factor: the scattered paths' total power over the map is scaled to the direct
            paths' power divided by K (docs/reference.md §4: K = 7 +- 4 dB, InH LOS).
    """
    pos = np.asarray(position_m, dtype=np.float64)
    rx = np.concatenate([pos, np.full((pos.shape[0], 1), rx_height_m)], axis=1)  # [L, 3]
    cx, cy, cz = room_m[0] / 2, room_m[1] / 2, room_m[2] - 0.05
    dots = np.array([[cx - 0.5, cy, cz], [cx + 0.5, cy, cz]])
    ports = dots[[0, 0, 1, 1]]  # ports 0, 1 on Dot A; 2, 3 on Dot B
    scat = rng.uniform([0, 0, 0], room_m, size=(n_scatterers, 3))
    gain = (rng.normal(size=(4, n_scatterers)) + 1j * rng.normal(size=(4, n_scatterers))) / np.sqrt(2)
    freqs = CARRIER_HZ + POINT_OFFSETS_HZ  # [39]
    k = 2j * np.pi * freqs / SPEED_OF_LIGHT_M_S  # [39]
    d_direct = np.linalg.norm(rx[:, None, :] - ports[None, :, :], axis=-1)  # [L, 4]
    h = np.exp(-k[None, None, :] * d_direct[..., None]) / d_direct[..., None]  # [L, 4, 39]
    d_ps = np.linalg.norm(ports[:, None, :] - scat[None, :, :], axis=-1)  # [4, S]
    d_sr = np.linalg.norm(rx[:, None, :] - scat[None, :, :], axis=-1)  # [L, S]
    hs = np.zeros_like(h)
    for s in range(n_scatterers):
        d = d_ps[None, :, s] + d_sr[:, None, s]  # [L, 4]
        a = gain[None, :, s] / (d_ps[None, :, s] * d_sr[:, None, s])
        hs += a[..., None] * np.exp(-k[None, None, :] * d[..., None])
    k_lin = 10 ** (k_factor_db / 10)
    hs *= np.sqrt((np.abs(h) ** 2).mean() / max((np.abs(hs) ** 2).mean(), 1e-30) / k_lin)
    h = h + hs
    return h


def sanitise_phase(h: np.ndarray) -> np.ndarray:
    """The paper's phase step: unwrap along points, subtract a line fitted to port 0 from all ports.

    Args:
        h: complex ``[N, 4, 39]``.
    Returns:
        float64 ``[N, 4, 39]`` phase, rad.
    """
    ph = np.unwrap(np.angle(h), axis=-1)
    t = np.arange(h.shape[-1], dtype=np.float64)
    t0 = t - t.mean()
    p0 = ph[:, 0, :]
    slope = (p0 * t0).sum(-1) / (t0 * t0).sum()
    icpt = p0.mean(-1)
    return ph - (icpt[:, None] + slope[:, None] * t0[None, :])[:, None, :]


def synthetic_feature_set(
    n_lines: int = 4,
    n_points: int = 100,
    step_m: float = 0.01,
    snapshots: int = 10,
    line_spacing_m: float = 0.5,
    snr_db: float = 25.0,
    timing_jitter_s: float = 50e-9,
    k_factor_db: float = 7.0,
    seed: int = 0,
) -> FeatureSet:
    """A synthetic radio map as a :class:`FeatureSet` (see the module docstring for the model).

    Args:
        n_lines, n_points, step_m, line_spacing_m: the survey grid (paper: 8, 500, 0.01, 0.5).
        snapshots: snapshots per location (paper: about 366).
        snr_db: per resource element, relative to a location's mean power over ports (docs/reference.md §4:
            20-35 dB in practice).
        timing_jitter_s: the per-snapshot timing offset tau0 is uniform in +- this.
        k_factor_db: Rician K of the field (see :func:`channel_response`).
        seed: everything random (room, offsets, noise) comes from ``numpy.random.default_rng(seed)``.
    """
    rng = np.random.default_rng(seed)
    pos = grid_positions(n_lines, n_points, step_m, line_spacing_m)
    h0 = channel_response(pos, rng, k_factor_db=k_factor_db)  # [L, 4, 39]
    n_loc = pos.shape[0]
    h = _noisy_snapshots(h0, rng, snapshots, snr_db, timing_jitter_s)
    feats = np.stack([np.abs(h), sanitise_phase(h)], axis=1)  # [N, 2, 4, 39]
    feats = np.ascontiguousarray(feats.transpose(0, 1, 3, 2), dtype=np.float32)  # [N, 2, 39, 4]
    loc = np.repeat(np.arange(n_loc, dtype=np.int64), snapshots)
    snap = np.tile(np.arange(snapshots, dtype=np.int64), n_loc)
    position = np.repeat(pos, snapshots, axis=0)
    prov = {
        "generator": "opencsi.localization.synthetic",
        "seed": seed,
        "n_lines": n_lines,
        "n_points": n_points,
        "step_m": step_m,
        "snapshots": snapshots,
        "line_spacing_m": line_spacing_m,
        "snr_db": snr_db,
        "timing_jitter_s": timing_jitter_s,
        "k_factor_db": k_factor_db,
        "code_version": code_version(),
    }
    return FeatureSet(
        features=feats,
        position_m=position,
        location_id=loc,
        snapshot_id=snap,
        provenance=prov,
        true_position_m=position.copy(),
    )


def _noisy_snapshots(
    h0: np.ndarray, rng: np.random.Generator, snapshots: int, snr_db: float, timing_jitter_s: float
) -> np.ndarray:
    """``[L * snapshots, 4, 39]`` snapshots of the field ``h0``: port phases, per-snapshot phase and timing
    offsets, complex Gaussian noise at ``snr_db``."""
    port_phase = rng.uniform(0, 2 * np.pi, size=4)
    rows = h0.shape[0] * snapshots
    h = np.repeat(h0, snapshots, axis=0) * np.exp(1j * port_phase)[None, :, None]
    phi0 = rng.uniform(0, 2 * np.pi, size=rows)
    tau0 = rng.uniform(-timing_jitter_s, timing_jitter_s, size=rows)
    h = h * np.exp(
        1j * (phi0[:, None, None] - 2 * np.pi * POINT_OFFSETS_HZ[None, None, :] * tau0[:, None, None])
    )
    power = (np.abs(h) ** 2).mean(axis=(1, 2), keepdims=True)
    sigma = np.sqrt(power / 10 ** (snr_db / 10) / 2)
    return h + sigma * (rng.normal(size=h.shape) + 1j * rng.normal(size=h.shape))


def main(argv: list[str] | None = None) -> int:
    """``python -m opencsi.localization.synthetic OUT.h5 [--lines 8 --points 500 --step-m 0.01 ...]``"""
    p = argparse.ArgumentParser(description="write a synthetic features.h5 (spherical-wave field)")
    p.add_argument("out")
    p.add_argument("--lines", type=int, default=4)
    p.add_argument("--points", type=int, default=100)
    p.add_argument("--step-m", type=float, default=0.01)
    p.add_argument("--snapshots", type=int, default=10)
    p.add_argument("--snr-db", type=float, default=25.0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    fs = synthetic_feature_set(a.lines, a.points, a.step_m, a.snapshots, snr_db=a.snr_db, seed=a.seed)
    save_features(a.out, fs)
    print(f"wrote {len(fs)} snapshots of {len(fs.locations())} locations to {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
