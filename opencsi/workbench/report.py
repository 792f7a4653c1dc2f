"""The workbench's report: trajectories over the tape, cross-track error against distance, sensor traces,
and the followers side by side (``report.html``, one self-contained file, and ``report.md``).

Built from what ``opencsi follow`` wrote: the task results (metrics) and the trajectory CSVs.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.plots.pages import Figure, Section, Table, write_report
from opencsi.workbench.drive import COLUMNS

#: most lines drawn in one figure (a suite has about 15)
MAX_PANELS = 16


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _load(path: str) -> np.ndarray:
    data = np.genfromtxt(path, delimiter=",", skip_header=1)
    return data.reshape(-1, len(COLUMNS))


def _panels(results: list[dict[str, Any]]) -> list[tuple[str, str, int]]:
    """(floor, line name, line index) of every line driven, in order."""
    seen: dict[tuple[str, str], int] = {}
    for r in results:
        for i, m in enumerate(r["lines"]):
            seen.setdefault((r["floor"], m["line"]), i)
    return [(f, n, i) for (f, n), i in seen.items()][:MAX_PANELS]


def _traj_files(results: list[dict[str, Any]]) -> dict[tuple[str, str, str], str]:
    """(label, floor, line) -> trajectory CSV."""
    out = {}
    for r in results:
        csvs = [f for f in r["files"] if f.endswith(".csv")]
        for m, f in zip(r["lines"], csvs, strict=False):
            out[(r["label"], r["floor"], m["line"])] = f
    return out


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 4)
    return math.ceil(n / cols), cols


def figures(
    results: list[dict[str, Any]], floors: dict[str, Any], sensor_x_m: float, out: Path
) -> list[Figure]:
    """The report's figures as PNGs under ``out/figures``. ``floors``: floor name -> its FloorConfig."""
    plt = _plt()
    panels = _panels(results)
    files = _traj_files(results)
    labels = list(dict.fromkeys(r["label"] for r in results))
    colours = {lab: f"C{i % 10}" for i, lab in enumerate(labels)}
    figs = []
    rows, cols = _grid(len(panels))
    # 1. trajectories over the tape
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3.6 * rows), squeeze=False)
    for ax, (floor, name, idx) in zip(axes.flat, panels, strict=False):
        fc = floors.get(floor)
        if fc is not None:
            for li, line in enumerate(fc.lines):
                p = np.asarray(line.points)
                w = (line.width_m or fc.tape_width_m) * 1000
                ax.plot(
                    p[:, 0],
                    p[:, 1],
                    color="0.2" if li == idx else "0.6",
                    lw=max(w / 4, 1.5),
                    alpha=0.35,
                    solid_capstyle="butt",
                )
        for lab in labels:
            f = files.get((lab, floor, name))
            if f is None:
                continue
            t = _load(f)
            ok = np.isfinite(t[:, 1])
            sx = t[ok, 1] + sensor_x_m * np.cos(t[ok, 3])
            sy = t[ok, 2] + sensor_x_m * np.sin(t[ok, 3])
            ax.plot(sx, sy, color=colours[lab], lw=1.0, label=lab)
        ax.set_title(f"{floor} / {name}", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    _suptitle(fig, "Sensor point (between the ground sensors, true pose) over the tape")
    figs.append(
        _save(
            plt,
            fig,
            out / "figures" / "trajectories.png",
            "trajectory of the point between the ground sensors over the tape, per follower",
        )
    )
    # 2. cross-track error against distance
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False)
    for ax, (floor, name, _) in zip(axes.flat, panels, strict=False):
        for lab in labels:
            f = files.get((lab, floor, name))
            if f is None:
                continue
            t = _load(f)
            ax.plot(t[:, 11], 1000 * t[:, 12], color=colours[lab], lw=0.9, label=lab)
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_title(f"{floor} / {name}", fontsize=9)
        ax.set_xlabel("along the tape (m)", fontsize=7)
        ax.set_ylabel("cross-track (mm, + left)", fontsize=7)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7)
    figs.append(_save(plt, fig, out / "figures" / "cross_track.png", "cross-track error against distance"))
    # 3. sensor traces of the first line, one row per follower
    if panels:
        floor, name, _ = panels[0]
        fig, axes = plt.subplots(len(labels), 1, figsize=(10, 2.2 * len(labels)), squeeze=False, sharex=True)
        for ax, lab in zip(axes[:, 0], labels, strict=True):
            f = files.get((lab, floor, name))
            if f is not None:
                t = _load(f)
                ax.plot(t[:, 0], t[:, 7], lw=0.8, label="left ground")
                ax.plot(t[:, 0], t[:, 8], lw=0.8, label="right ground")
                ax2 = ax.twinx()
                ax2.plot(
                    t[:, 0], t[:, 9] - t[:, 10], color="k", lw=0.6, alpha=0.6, label="left - right target"
                )
                ax2.set_ylabel("target diff", fontsize=7)
            ax.set_ylabel(f"{lab}\nprox.ground.delta", fontsize=7)
            ax.legend(fontsize=7, loc="upper right")
        axes[-1, 0].set_xlabel("time (s)")
        _suptitle(fig, f"Ground sensor readings and steering on {floor} / {name}")
        figs.append(_save(plt, fig, out / "figures" / "sensors.png", f"sensor traces on {floor} / {name}"))
    return figs


#: a title's font size (points) and the width of its average character (ems): what wraps it to the figure
TITLE_PT = 11.0
CHAR_EM = 0.55


def _suptitle(fig, text: str) -> None:
    """The figure's title, wrapped to the figure's width (a one-panel figure is 4 inches wide: a long
    title on one line ran off both sides)."""
    import textwrap

    width_pt = fig.get_figwidth() * 72.0
    fig.suptitle(textwrap.fill(text, max(int(width_pt / (CHAR_EM * TITLE_PT)), 20)), fontsize=TITLE_PT)


def _save(plt, fig, path: Path, caption: str) -> Figure:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Figure(path, caption)


def _mm(v: Any) -> Any:
    return "-" if v is None else round(1000 * v, 1)


def tables(
    results: list[dict[str, Any]], verdicts: dict[tuple[str, str], tuple[bool, list[str]]]
) -> list[Table]:
    """The followers side by side: a summary per follower, a line-by-line table, the suite's verdicts."""
    labels = list(dict.fromkeys(r["label"] for r in results))
    by = {(r["label"], r["floor"]): r for r in results}
    floors = list(dict.fromkeys(r["floor"] for r in results))
    out = []
    rows = []
    for lab in labels:
        rs = [r for r in results if r["label"] == lab]
        lines = [m for r in rs for m in r["lines"]]
        ct = [m["cross_track_rms_m"] for m in lines if m["cross_track_rms_m"] is not None]
        rows.append(
            [
                lab,
                f"{sum(m['completed'] for m in lines)} / {len(lines)}",
                _mm(float(np.sqrt(np.mean(np.square(ct))))) if ct else "-",
                _mm(max((m["cross_track_max_m"] or 0) for m in lines)) if lines else "-",
                sum(m["lost_line_events"] for m in lines),
                round(sum(m["distance_m"] for m in lines), 2),
            ]
        )
    out.append(
        Table(
            [
                "follower",
                "lines completed",
                "cross-track RMS (mm)",
                "max (mm)",
                "lost-line events",
                "distance (m)",
            ],
            rows,
            "All lines, every follower",
            "{:.1f}",
        )
    )
    rows = []
    for floor in floors:
        row: list[Any] = [floor]
        for lab in labels:
            r = by.get((lab, floor))
            s = r["summary"] if r else {}
            mark = ""
            if (lab, floor) in verdicts:
                mark = "pass " if verdicts[(lab, floor)][0] else "FAIL "
            row.append(
                f"{mark}{_mm(s.get('cross_track_rms_m'))} / {_mm(s.get('cross_track_max_m'))}"
                + ("" if s.get("completed") else " (not completed)")
            )
        rows.append(row)
    out.append(
        Table(
            ["floor", *labels],
            rows,
            "Cross-track RMS / max (mm) per floor and follower"
            + ("; pass/FAIL against the suite's criteria" if verdicts else ""),
        )
    )
    return out


def write(
    out: Path,
    results: list[dict[str, Any]],
    floors: dict[str, Any],
    sensor_x_m: float,
    verdicts: dict[tuple[str, str], tuple[bool, list[str]]],
    provenance: dict[str, Any],
    text: str = "",
) -> tuple[Path, Path]:
    """Write ``out/report.md`` and ``out/report.html``."""
    sections = [
        Section("Followers side by side", text, tables=tables(results, verdicts)),
        Section(
            "Trajectories, cross-track error and sensors",
            "Cross-track error: the point between the ground sensors to the tape's centreline, from the "
            "twin's true pose (+ left of the tape).",
            figures=figures(results, floors, sensor_x_m, out),
        ),
    ]
    fails = [(lab, fl, why) for (lab, fl), (ok, why) in verdicts.items() if not ok]
    if fails:
        sections.append(
            Section(
                "Why floors failed", code="\n".join(f"{lab} on {fl}: {'; '.join(w)}" for lab, fl, w in fails)
            )
        )
    return write_report(out, "Line followers", sections, provenance)
