"""The workbench's report: trajectories over the tape, cross-track error against distance, sensor traces,
and the followers side by side (``report.html``, one self-contained file, and ``report.md``).

Built from what ``opencsi follow`` wrote: the task results (metrics) and the trajectory CSVs.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core import stats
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
    labels = list(dict.fromkeys(r["label"] for r in results))
    fig_set = _FigureSet(
        plt, panels, _traj_files(results), labels, {lab: f"C{i % 10}" for i, lab in enumerate(labels)}, out
    )
    figs = [_trajectories_figure(fig_set, floors, sensor_x_m), _cross_track_figure(fig_set)]
    if panels:
        figs.append(_sensors_figure(fig_set))
    return figs


@dataclasses.dataclass(frozen=True)
class _FigureSet:
    """What every figure of a report draws from: pyplot, the (floor, line, index) panels, the
    trajectory files by (follower, floor, line), the followers with their colours, the output folder."""

    plt: Any
    panels: list[tuple[str, str, int]]
    files: dict[tuple[str, str, str], Path]
    labels: list[str]
    colours: dict[str, str]
    out: Path

    @property
    def grid(self) -> tuple[int, int]:
        return _grid(len(self.panels))


def _trajectories_figure(fs: _FigureSet, floors: dict[str, Any], sensor_x_m: float) -> Figure:
    """1. The point between the ground sensors (true pose) over the tape, a panel per line."""
    plt, panels, files, labels, colours, out = fs.plt, fs.panels, fs.files, fs.labels, fs.colours, fs.out
    rows, cols = fs.grid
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
    return _save(
        plt,
        fig,
        out / "figures" / "trajectories.png",
        "trajectory of the point between the ground sensors over the tape, per follower",
    )


def _cross_track_figure(fs: _FigureSet) -> Figure:
    """2. Cross-track error against distance along the tape, a panel per line."""
    plt, panels, files, labels, colours, out = fs.plt, fs.panels, fs.files, fs.labels, fs.colours, fs.out
    rows, cols = fs.grid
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
    return _save(plt, fig, out / "figures" / "cross_track.png", "cross-track error against distance")


def _sensors_figure(fs: _FigureSet) -> Figure:
    """3. Sensor traces and steering on the first line, one row per follower."""
    plt, files, labels, out = fs.plt, fs.files, fs.labels, fs.out
    floor, name, _ = fs.panels[0]
    fig, axes = plt.subplots(len(labels), 1, figsize=(10, 2.2 * len(labels)), squeeze=False, sharex=True)
    for ax, lab in zip(axes[:, 0], labels, strict=True):
        f = files.get((lab, floor, name))
        if f is not None:
            t = _load(f)
            ax.plot(t[:, 0], t[:, 7], lw=0.8, label="left ground")
            ax.plot(t[:, 0], t[:, 8], lw=0.8, label="right ground")
            ax2 = ax.twinx()
            ax2.plot(t[:, 0], t[:, 9] - t[:, 10], color="k", lw=0.6, alpha=0.6, label="left - right target")
            ax2.set_ylabel("target diff", fontsize=7)
        ax.set_ylabel(f"{lab}\nprox.ground.delta", fontsize=7)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("time (s)")
    _suptitle(fig, f"Ground sensor readings and steering on {floor} / {name}")
    return _save(plt, fig, out / "figures" / "sensors.png", f"sensor traces on {floor} / {name}")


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


def _numbers(s: dict[str, Any]) -> str:
    """One floor's numbers: RMS / max mm, and what went wrong (the follower's error, unfinished lines)."""
    text = f"{_mm(s.get('cross_track_rms_m'))} / {_mm(s.get('cross_track_max_m'))}"
    if s.get("error"):
        return f"{text} (error: {s['error']})"
    return text + ("" if s.get("completed") else " (not completed)")


def _floor_cell(runs: list[dict[str, Any]], verdict: tuple[bool, list[str]] | None) -> str:
    """One follower on one floor over its seeds: FAIL on a verdict that fails or a follower's error; with
    several seeds, the pass count, the RMS spread over the seeds, and each failing seed's own numbers."""
    failing = [r for r in runs if r["summary"].get("error")]
    ok = (verdict[0] if verdict else True) and not failing
    mark = "" if verdict is None and not failing else ("pass " if ok else "FAIL ")
    if len(runs) == 1:
        return mark + _numbers(runs[0]["summary"])
    if verdict is not None and not verdict[0]:
        bad = {w.split(":")[0] for w in verdict[1] if w.startswith("seed ")}
        failing += [r for r in runs if f"seed {r.get('seed')}" in bad and r not in failing]
    spread = stats.seed_spread([r["summary"].get("cross_track_rms_m") for r in runs])
    n_ok = len(runs) - len(failing)
    text = f"{mark}{n_ok}/{len(runs)} seeds, RMS {_mm(spread['min'])}–{_mm(spread['max'])} mm over seeds"
    if failing:
        text += "; " + "; ".join(f"seed {r.get('seed')}: {_numbers(r['summary'])}" for r in failing)
    return text


def _summary_rows(labels: list[str], results: list[dict[str, Any]]) -> list[list[Any]]:
    rows = []
    for lab in labels:
        rs = [r for r in results if r["label"] == lab]
        lines = [m for r in rs for m in r["lines"]]
        ct = [m["cross_track_rms_m"] for m in lines if m["cross_track_rms_m"] is not None]
        errors = sum(bool(r["summary"].get("error")) for r in rs)
        rms = _mm(float(np.sqrt(np.mean(np.square(ct))))) if ct else "-"
        rows.append(
            [
                lab,
                f"{sum(m['completed'] for m in lines)} / {len(lines)}",
                f"{rms} (before the error)" if errors else rms,
                _mm(max((m["cross_track_max_m"] or 0) for m in lines)) if lines else "-",
                sum(m["lost_line_events"] for m in lines),
                round(sum(m["distance_m"] for m in lines), 2),
                f"FAIL: {errors} floor(s) raised" if errors else "none",
            ]
        )
    return rows


def tables(
    results: list[dict[str, Any]],
    verdicts: dict[tuple[str, str], tuple[bool, list[str]]],
    all_results: list[dict[str, Any]] | None = None,
) -> list[Table]:
    """The followers side by side: a summary per follower (first seed), and per floor each follower's
    verdict over every seed in ``all_results`` (default ``results``): a follower's error is a FAIL with its
    message; several seeds show the pass count, the RMS spread and the failing seeds' own numbers."""
    every = all_results or results
    labels = list(dict.fromkeys(r["label"] for r in results))
    floors = list(dict.fromkeys(r["floor"] for r in results))
    head = [
        "follower",
        "lines completed",
        "cross-track RMS (mm)",
        "max (mm)",
        "lost-line events",
        "distance (m)",
        "errors",
    ]
    out = [Table(head, _summary_rows(labels, results), "All lines, every follower (first seed)", "{:.1f}")]
    rows = []
    for floor in floors:
        row: list[Any] = [floor]
        for lab in labels:
            runs = [r for r in every if (r["label"], r["floor"]) == (lab, floor)]
            row.append(_floor_cell(runs, verdicts.get((lab, floor))) if runs else "")
        rows.append(row)
    n = len({r.get("seed") for r in every})
    caption = "Cross-track RMS / max (mm) per floor and follower" + (f" over {n} seeds" if n > 1 else "")
    out.append(
        Table(
            ["floor", *labels],
            rows,
            caption + ("; pass/FAIL against the suite's criteria" if verdicts else ""),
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
    all_results: list[dict[str, Any]] | None = None,
) -> tuple[Path, Path]:
    """Write ``out/report.md`` and ``out/report.html`` (``all_results``: every seed's, for the verdicts)."""
    sections = [
        Section("Followers side by side", text, tables=tables(results, verdicts, all_results)),
        Section(
            "Trajectories, cross-track error and sensors",
            "Cross-track error: the point between the ground sensors to the tape's centreline, from the "
            "twin's true pose (+ left of the tape).",
            figures=figures(results, floors, sensor_x_m, out),
        ),
    ]
    errors = [r for r in (all_results or results) if r["summary"].get("error")]
    if errors:
        sections.append(
            Section(
                "Follower errors (FAIL)",
                code="\n".join(
                    f"FAIL {r['label']} on {r['floor']}"
                    + (f" (seed {r.get('seed')})" if r.get("seed") is not None else "")
                    + f": {r['summary']['error']}"
                    for r in errors
                ),
            )
        )
    fails = [(lab, fl, why) for (lab, fl), (ok, why) in verdicts.items() if not ok]
    if fails:
        sections.append(
            Section(
                "Why floors failed", code="\n".join(f"{lab} on {fl}: {'; '.join(w)}" for lab, fl, w in fails)
            )
        )
    return write_report(out, "Line followers", sections, provenance)
