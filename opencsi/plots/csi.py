"""Figures of raw CSI: amplitude and phase across subcarriers for a few subframes, and amplitude maps.

The subframe figure shows the estimates raw, as the paper's figures do: amplitude as ``20 log10 |h|``,
phase wrapped to ``(-pi, pi]`` without any sanitising (the timing slope and the random common phase are
visible). Works for CSI read from any recording (the twin's or the real srsLTE's) and needs only numpy and
matplotlib (imported inside the functions, Agg backend).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from opencsi import registry
from opencsi.formats.store import RadioMapStore
from opencsi.twin.channel.geometry import load_room
from opencsi.twin.channel.twin import ChannelTwin

log = logging.getLogger(__name__)


def _plt():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib  # heavy: only a command that draws pays for it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: Path | str, dpi: int = 120) -> Path:
    """Lay out, write (creating the folder) and close a figure; returns the path."""
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    log.info("wrote %s", out)
    return out


def _amplitude_db(csi: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(csi))


def plot_csi_subframes(
    csi: np.ndarray,
    path: Path | str,
    *,
    subframes: Sequence[int] | None = None,
    tti: np.ndarray | None = None,
    title: str = "",
    phase_rad: np.ndarray | None = None,
    xlabel: str = "subcarrier",
    row_name: str = "subframe",
) -> Path:
    """Amplitude (dB) and raw phase (rad) across subcarriers, one line per subframe, one column per port.

    Args:
        csi: ``[T, 4, n_sc]`` complex estimates of one stop.
        path: the image to write (``.png``, ``.pdf``, ``.svg``).
        subframes: which subframes to draw (default: the first four).
        tti: ``[T]`` TTIs for the legend (default: the subframe index).
        title: the figure title.
        phase_rad: ``[T, 4, n_sc]`` phase to draw as it is (features: sanitised, not wrapped), instead of
            the wrapped angle of ``csi``.
        xlabel, row_name: the x axis and what one line is ("subframe", "snapshot").
    """
    csi = np.asarray(csi)
    if csi.ndim != 3:
        raise ValueError(f"csi must be [n_subframes, n_ports, n_subcarriers], got shape {csi.shape}")
    T, n_ports, n_sc = csi.shape
    chosen = list(range(min(4, T))) if subframes is None else [int(t) for t in subframes]
    plt = _plt()
    fig, axes = plt.subplots(
        2, n_ports, figsize=(3.2 * n_ports, 5.6), sharex=True, squeeze=False, layout="constrained"
    )
    sc = np.arange(n_sc)
    for t in chosen:
        label = f"TTI {int(tti[t])}" if tti is not None else f"{row_name} {t}"
        for p in range(n_ports):
            axes[0, p].plot(sc, _amplitude_db(csi[t, p]), lw=0.8, label=label)
            phase = np.angle(csi[t, p]) if phase_rad is None else phase_rad[t, p]
            axes[1, p].plot(sc, phase, lw=0.6, label=label)
    for p in range(n_ports):
        axes[0, p].set_title(f"port {p}")
        axes[1, p].set_xlabel(xlabel)
        if phase_rad is None:
            axes[1, p].set_ylim(-np.pi, np.pi)
    axes[0, 0].set_ylabel("amplitude (dB)")
    axes[1, 0].set_ylabel("phase (rad)")
    # one legend for all panels, in a row below them: it covers no curve
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="outside lower center", ncol=max(1, len(labels)), fontsize=8, frameon=False
    )
    if title:
        fig.suptitle(title)
    return _save(plt, fig, path)


def plot_amplitude_map(
    positions_m: np.ndarray,
    amplitude_db: np.ndarray,
    path: Path | str,
    *,
    title: str = "",
    dots_m: np.ndarray | None = None,
) -> Path:
    """A map of one amplitude figure per position (for example the mean over subcarriers of one port).

    Args:
        positions_m: ``[L, 2]`` positions in metres.
        amplitude_db: ``[L]`` value to colour each position by, in dB.
        path: the image to write.
        title: the figure title.
        dots_m: ``[n, 2|3]`` Radio Dot positions to mark, or None.
    """
    pos = np.asarray(positions_m, dtype=np.float64)
    val = np.asarray(amplitude_db, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] < 2 or val.shape != (len(pos),):
        raise ValueError(f"positions_m must be [L, 2] and amplitude_db [L], got {pos.shape} and {val.shape}")
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5.5))
    ux, uy = np.unique(pos[:, 0]), np.unique(pos[:, 1])
    if len(ux) * len(uy) == len(pos) and len(ux) > 1 and len(uy) > 1:  # a full grid: draw it as cells
        grid = np.full((len(uy), len(ux)), np.nan)
        grid[np.searchsorted(uy, pos[:, 1]), np.searchsorted(ux, pos[:, 0])] = val
        m = ax.pcolormesh(ux, uy, grid, cmap="viridis", shading="nearest")
    else:
        m = ax.scatter(pos[:, 0], pos[:, 1], c=val, s=6, cmap="viridis", marker="s", linewidths=0)
    fig.colorbar(m, ax=ax, label="amplitude (dB)")
    if dots_m is not None:
        d = np.asarray(dots_m)
        ax.plot(d[:, 0], d[:, 1], "r^", ms=9, label="Radio Dot")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    return _save(plt, fig, path)


def plot_twin_amplitude_map(
    channel,
    path: Path | str,
    *,
    step_m: float = 0.02,
    port: int = 0,
    subcarrier: int | None = None,
    config=None,
) -> Path:
    """The channel twin's noise-free amplitude over its room's survey area.

    Args:
        channel: a ``[channel]`` config section (:class:`opencsi.config.ChannelConfig`).
        path: the image to write.
        config: the whole :class:`opencsi.config.Config` (its file's folder resolves relative room and
            model paths), or None.
        step_m: grid spacing (fading has structure at ~lambda/2 = 7 cm: <= 2 cm shows it, slowly).
        port: which antenna port.
        subcarrier: one pilot subcarrier index (0..399), or None for the mean power over all pilots.
    """
    if config is not None:
        tw = registry.make_channel(config)
    else:
        tw = ChannelTwin(channel, model=registry.make_channel_model(channel))
    lo, hi = tw.room.survey_min_m, tw.room.survey_max_m
    xs = np.arange(lo[0], hi[0] + 1e-9, step_m)
    ys = np.arange(lo[1], hi[1] + 1e-9, step_m)
    xx, yy = np.meshgrid(xs, ys)
    pos = np.c_[xx.ravel(), yy.ravel()]
    vals = np.empty(len(pos))
    for i in range(0, len(pos), 256):
        h = tw.pilot_channel(pos[i : i + 256])[:, port]
        power = np.abs(h) ** 2
        vals[i : i + 256] = 10 * np.log10(power.mean(axis=-1) if subcarrier is None else power[:, subcarrier])
    dots = np.array([d.position_m for d in tw.room.dots])
    what = "mean over pilots" if subcarrier is None else f"pilot {subcarrier}"
    return plot_amplitude_map(
        pos, vals, path, dots_m=dots, title=f"channel twin, port {port}, {what}, room {tw.room.name!r}"
    )


def demo_figures(store_path: Path | str, out_dir: Path | str, config=None) -> list[tuple[Path, str]]:
    """The CSI figures of a surveyed map for the demo report: ``[(png, caption), ...]``.

    Raw amplitude and phase of the first subframes of the map's middle stop, and the map of each stop's
    mean port-0 amplitude (over its full-band subframes) at its recorded position.

    Args:
        store_path: a radio-map store (``opencsi.formats.store``), raw stage.
        out_dir: where the images go.
        config: the run's :class:`opencsi.config.Config` (Dot positions for the map), or None.
    """
    out = Path(out_dir)
    figs: list[tuple[Path, str]] = []
    with RadioMapStore.open(store_path) as store:
        locs = store.locations()
        if len(locs) == 0:
            return figs
        figs.append(_middle_stop_figure(store, locs, out))
        level = _stop_levels_db(store, locs)
        keep = np.isfinite(level)
        if keep.any():
            p = plot_amplitude_map(
                locs.position_m[keep],
                level[keep],
                out / "csi_amplitude_map.png",
                title="mean port-0 amplitude per stop",
                dots_m=_dot_positions(config),
            )
            figs.append(
                (
                    p,
                    "Mean port-0 amplitude (dB) of each stop's full-band subframes at its recorded "
                    "position: the large-scale trend of the map.",
                )
            )
    return figs


def _middle_stop_figure(store: RadioMapStore, locs: Any, out: Path) -> tuple[Path, str]:
    """Raw amplitude and phase of a few subframes of the map's middle stop, one reduced-CRS where any."""
    mid = int(locs.id[len(locs) // 2])
    snaps = store.location(mid)
    csi = snaps.csi()
    full = np.count_nonzero(snaps.amplitude[:, 0] > 0, axis=-1) > 0.5 * csi.shape[-1]
    pick = list(np.flatnonzero(full)[:3]) + list(np.flatnonzero(~full)[:1])
    p = plot_csi_subframes(
        csi,
        out / "csi_subframes.png",
        subframes=sorted(pick),
        tti=snaps.tti,
        title=f"stop {mid}: raw estimates",
    )
    return (
        p,
        f"Raw CSI of stop {mid} as recorded: amplitude (dB) and phase (rad, unsanitised) "
        f"across the {csi.shape[-1]} subcarriers for a few subframes, one with the "
        "reduced-CRS fault (only the central subcarriers valid) where there is one.",
    )


def _stop_levels_db(store: RadioMapStore, locs: Any) -> np.ndarray:
    """``[n_locations]`` mean port-0 amplitude (dB) of each stop's full-band subframes; NaN without any."""
    level = np.full(len(locs), np.nan)
    for i, loc in enumerate(locs.id):
        a = store.location(int(loc)).amplitude[:, 0]  # [n, S]
        ok = np.count_nonzero(a > 0, axis=-1) > 0.5 * a.shape[-1]
        if ok.any():
            level[i] = 20 * np.log10(np.mean(a[ok]))
    return level


def _dot_positions(config: Any) -> np.ndarray | None:
    """``[n_dots, 3]`` Dot positions (m) of the run's channel (its own list, else its room's), or None."""
    if config is None or getattr(config, "channel", None) is None:
        return None
    if config.channel.dots:
        return np.asarray(config.channel.dots, dtype=np.float64)
    return np.array([d.position_m for d in load_room(config.channel.room).dots])
