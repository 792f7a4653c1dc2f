"""Figures of the preprocessing pipeline, as in the OpenCSI paper (section "Data processing").

Two figures from the same snapshots: the phase raw, unwrapped, and after the port-0 line is subtracted;
the amplitude (dB, 20 log10 of the linear amplitude) raw, after the 11-point moving average, and after
keeping every 10th point. The stages are computed with the pipeline's own step functions, so what is
drawn is what the pipeline does; the drop steps are not applied (a figure shows transformations).
matplotlib is used through its object API (no pyplot state, no display needed).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from opencsi.formats.store import RadioMapStore
from opencsi.preprocessing import (
    PAPER,
    Batch,
    PipelineConfig,
    drop_reduced,
    every_third,
    linear_fit,
    moving_average,
    repair,
    subsample,
    unwrap,
)

PORT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def pipeline_stages(
    amplitude: np.ndarray, phase: np.ndarray, cfg: PipelineConfig = PAPER
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The intermediate arrays the figures show.

    Args:
        amplitude, phase: float32 ``[n, 4, S]`` raw (S = 400 or 1200).
    Returns:
        stage name -> (k ``[P]`` subcarrier position, values ``[n, 4, P]``) for ``phase_raw``,
        ``phase_unwrapped``, ``phase_fit``, ``amplitude_raw``, ``amplitude_smoothed``,
        ``amplitude_subsampled`` (amplitudes linear).
    """
    b = Batch(
        np.array(amplitude, np.float32),
        np.array(phase, np.float32),
        np.arange(len(amplitude)),
        np.arange(np.shape(amplitude)[2], dtype=np.float64),
    )
    b = repair(every_third(b, cfg), cfg)
    if "drop_reduced" in cfg.steps:  # show the measurements the pipeline goes on with (all, if none is full)
        full = drop_reduced(dataclasses.replace(b, dropped={}), cfg)
        if len(full):
            b = full
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {
        "phase_raw": (b.k.copy(), b.phase.copy()),
        "amplitude_raw": (b.k.copy(), b.amplitude.copy()),
    }
    b = unwrap(b, cfg)
    out["phase_unwrapped"] = (b.k.copy(), b.phase.copy())
    b = linear_fit(b, cfg)
    out["phase_fit"] = (b.k.copy(), b.phase.copy())
    b = moving_average(b, cfg)
    out["amplitude_smoothed"] = (b.k.copy(), b.amplitude.copy())
    b = subsample(b, cfg)
    out["amplitude_subsampled"] = (b.k.copy(), b.amplitude.copy())
    return out


def _db(x: np.ndarray) -> np.ndarray:
    return 20 * np.log10(np.maximum(x, 1e-12))


def plot_pipeline(
    amplitude: np.ndarray,
    phase: np.ndarray,
    out_dir: str | os.PathLike,
    *,
    cfg: PipelineConfig = PAPER,
    title: str = "",
    ports: tuple[int, ...] = (0, 1, 2, 3),
    dpi: int = 120,
) -> list[Path]:
    """Draw ``pipeline_phase.png`` and ``pipeline_amplitude.png`` into ``out_dir``; returns their paths.

    Args:
        amplitude, phase: float32 ``[n, 4, S]`` raw snapshots (a few from one location reads best).
        title: put above both figures (e.g. the map and location).
        ports: which ports to draw, each in its colour.
    """
    from matplotlib.figure import Figure  # heavy: only a command that draws pays for it

    st = pipeline_stages(amplitude, phase, cfg)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    panels = {
        "phase": [
            ("phase_raw", "raw phase"),
            ("phase_unwrapped", "unwrapped"),
            ("phase_fit", "port-0 line subtracted"),
        ],
        "amplitude": [
            ("amplitude_raw", "raw amplitude"),
            ("amplitude_smoothed", f"moving average ({cfg.ma_window})"),
            ("amplitude_subsampled", f"every {cfg.keep_every}th point"),
        ],
    }
    for kind, stages in panels.items():
        fig = Figure(figsize=(12, 3.6), layout="constrained")
        axes = fig.subplots(1, 3, sharex=True)
        for ax, (key, label) in zip(axes, stages, strict=True):
            k, v = st[key]
            for port in ports:
                y = v[:, port, :].T if kind == "phase" else _db(v[:, port, :]).T
                style = dict(marker=".", ms=3, lw=0.6) if k.shape[0] <= 60 else dict(lw=0.5)
                ax.plot(k, y, color=PORT_COLOURS[port], alpha=0.6, **style)
            ax.set_title(label)
            ax.set_xlabel("subcarrier index")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("phase (rad)" if kind == "phase" else "amplitude (dB)")
        handles = [axes[0].plot([], [], color=PORT_COLOURS[p], label=f"port {p}")[0] for p in ports]
        fig.legend(handles=handles, loc="outside right upper")
        if title:
            fig.suptitle(title)
        p = out_dir / f"pipeline_{kind}.png"
        fig.savefig(p, dpi=dpi)
        paths.append(p)
    return paths


def plot_store_location(
    store_path: str | os.PathLike,
    loc_id: int,
    out_dir: str | os.PathLike,
    *,
    n_snapshots: int = 10,
    cfg: PipelineConfig = PAPER,
) -> list[Path]:
    """:func:`plot_pipeline` of the first ``n_snapshots`` of one location of a raw store."""
    with RadioMapStore.open(store_path) as s:
        if s.stage != "raw":
            raise ValueError(
                f"{store_path}: stage {s.stage!r}; the pipeline figures need raw CSI "
                "(a store from `opencsi convert`)"
            )
        snap = s.location(loc_id)
    a, p = snap.amplitude[:n_snapshots], snap.phase[:n_snapshots]
    pos = snap.position_m[0] if len(snap) else (np.nan, np.nan)
    return plot_pipeline(
        a,
        p,
        out_dir,
        cfg=cfg,
        title=f"{Path(store_path).name}, location {loc_id} at ({pos[0]:.2f}, {pos[1]:.2f}) m, "
        f"{len(a)} snapshots read (the full-band ones drawn)",
    )
