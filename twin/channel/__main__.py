"""Print the channel twin's physics figures: ``python -m opencsi.twin.channel [--config FILE] [--positions
N]``.

Delay spread and K-factor over random survey positions, the amplitude-fingerprint correlation against
distance (each port's mean level removed, averaged over position pairs in random directions), and the
fault rates of a recording. The same quantities the tests in ``tests/unit/test_channel_physics.py`` check.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from opencsi.config import load_config
from opencsi.twin.channel.paths import delay_spread_s, k_factor_db
from opencsi.twin.channel.twin import ChannelTwin


def fingerprint_correlation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``[L]`` Pearson correlation of amplitude fingerprints ``[L, ports, K]``, each port's mean removed."""
    a = a - a.mean(axis=-1, keepdims=True)
    b = b - b.mean(axis=-1, keepdims=True)
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    return (a * b).sum(axis=1) / np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m opencsi.twin.channel", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="an opencsi TOML file (default: the built-in defaults)")
    ap.add_argument("--positions", type=int, default=200, help="random survey positions (default 200)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the positions drawn")
    a = ap.parse_args(argv)

    cfg = load_config(a.config).channel
    tw = ChannelTwin(cfg)
    lo, hi = tw.room.survey_min_m, tw.room.survey_max_m
    rng = np.random.default_rng(a.seed)
    n = a.positions
    pos = np.c_[rng.uniform(lo[0] + 0.2, hi[0] - 0.2, n), rng.uniform(lo[1] + 0.2, hi[1] - 0.2, n)]
    paths = tw.paths(pos)
    print(f"room {tw.room.name!r} ({tw.room.source}), order {cfg.max_reflection_order}, {n} positions")
    for port in range(tw.room.n_ports):
        ds = delay_spread_s(paths, port) * 1e9
        k = k_factor_db(paths, port)
        print(
            f"  port {port}: delay spread median {np.median(ds):5.1f} ns (5-95 %: {np.percentile(ds, 5):.1f}"
            f"-{np.percentile(ds, 95):.1f}), K median {np.median(k):4.1f} dB (5-95 %: "
            f"{np.percentile(k, 5):.1f}-{np.percentile(k, 95):.1f})"
        )
    ang = rng.uniform(0, 2 * np.pi, n)
    u = np.c_[np.cos(ang), np.sin(ang)]
    a0 = np.abs(tw.pilot_channel(pos))
    print("  amplitude-fingerprint correlation against distance (mean over pairs):")
    for d_cm in (0.5, 1, 2, 3, 5, 7, 10, 14, 20, 30, 50, 100):
        rho = fingerprint_correlation(a0, np.abs(tw.pilot_channel(pos + d_cm / 100 * u)))
        print(f"    {d_cm:5.1f} cm: {rho.mean():6.3f}  (median {np.median(rho):6.3f})")
    chunk = tw.simulate(pos[:1], np.arange(1), 1000)
    print(
        f"  reduced-CRS subframes: {chunk.reduced.mean():.3f} of 1000 (configured "
        f"{cfg.reduced_crs_fraction if cfg.reduced_crs else 0.0})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
