"""Plot a survey: the floor, the tape, the true path and the recorded stops (from a radio map folder)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from opencsi.formats.radiomap import RadioMapFolder


def plot_survey(map_dir: Path | str, out_png: Path | str, *, dpi: int = 120) -> Path:
    """Draw the survey in ``map_dir`` (its manifest's floor and stop logs) to ``out_png``; returns the path.

    Tape polylines in grey at their width, the true positions of the stops (where the twin knew them) as
    a line, the recorded (odometric) positions as dots coloured by location id.
    """
    import matplotlib  # heavy: only a command that draws pays for it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = RadioMapFolder.open(map_dir)
    manifest = folder.manifest()
    floor = (manifest.get("config") or {}).get("floor", {})
    locs = folder.locations()
    stops = manifest.get("stops", {})
    # the canvas follows the floor's shape; the axes are filled by the data (the limits grow, not the margins)
    width_in = 8.0
    height_in = _canvas_height_in(width_in, floor, locs, stops)
    fig, ax = plt.subplots(figsize=(width_in, height_in), layout="constrained")
    _draw_tape(ax, floor)
    _draw_true_paths(ax, stops)
    if locs:
        ids = np.array(list(locs.keys()))
        xy = np.array(list(locs.values()), dtype=float)
        sc = ax.scatter(xy[:, 0], xy[:, 1], c=ids, s=10, cmap="viridis", label="recorded stops", zorder=3)
        fig.colorbar(sc, ax=ax, label="location id")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")
    planned = manifest.get("planned_stops", "?")
    ax.set_title(f"{Path(map_dir).name}: {len(locs)} of {planned} stops")
    # below the x label, in a row of its own that the layout makes room for
    fig.legend(loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    ax.grid(alpha=0.3)
    out = Path(out_png)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _canvas_height_in(width_in: float, floor: dict, locs: dict, stops: dict) -> float:
    """The figure's height (inches) for the extent of the tape, the recorded stops and the true path."""
    xy_cm = [np.asarray(line["points"], dtype=float) * 100.0 for line in floor.get("lines", [])]
    xy_cm += [np.asarray(list(locs.values()), dtype=float).reshape(-1, 2)]
    xy_cm += [np.asarray(v["true_position_cm"], dtype=float).reshape(-1, 2)
              for v in stops.values() if v.get("true_position_cm") is not None]  # fmt: skip
    pts = np.concatenate(xy_cm) if xy_cm else np.zeros((1, 2))
    span_x, span_y = max(float(np.ptp(pts[:, 0])), 1.0), max(float(np.ptp(pts[:, 1])), 1.0)
    return float(np.clip((width_in - 1.8) * span_y / span_x, 2.0, 8.0)) + 1.6


def _draw_tape(ax: Any, floor: dict) -> None:
    """The floor's tape polylines, grey, at their width (cm axes)."""
    width_m = float(floor.get("tape_width_m", 0.019))
    for i, line in enumerate(floor.get("lines", [])):
        pts = np.asarray(line["points"], dtype=float) * 100.0
        ax.plot(
            pts[:, 0],
            pts[:, 1],
            color="0.2",
            lw=max(width_m * 100 * 2.0, 1.0),
            alpha=0.35,
            solid_capstyle="butt",
            label="tape" if i == 0 else None,
        )


def _draw_true_paths(ax: Any, stops: dict) -> None:
    """The true positions of the stops, one green line per taped line (where the twin knew them)."""
    per_line: dict[int, list] = {}
    for _, v in sorted(stops.items(), key=lambda kv: int(kv[0])):
        if v.get("true_position_cm") is not None:
            per_line.setdefault(int(v.get("line", 0)), []).append(v["true_position_cm"])
    for n, (_, pts) in enumerate(sorted(per_line.items())):
        true = np.asarray(pts, dtype=float).reshape(-1, 2)
        ax.plot(
            true[:, 0], true[:, 1], color="tab:green", lw=1.0, label="true path (twin)" if n == 0 else None
        )
