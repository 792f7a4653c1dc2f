"""The demo's report: survey, CSI, pipeline, the error table, CDFs and the error map, in one page."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from opencsi.plots.pages import Figure, Section, Table, write_report

METHOD_NOTES = {
    "centroid": "baseline: predicts the centre of the training locations",
    "random-input": "baseline: the paper's CNN trained on random inputs (the paper's baseline)",
    "paper-cnn": "the paper's CNN (conv 39x1 -> 100, 1x1 -> 1000, FC 4000 -> 400 -> 2)",
    "knn": "k nearest neighbours on sanitised features (amplitude, inter-port phase differences)",
}


def _cm(x: float | None) -> float | str:
    return "–" if x is None or not math.isfinite(x) else 100.0 * x


def _headline(summary: dict[str, Any]) -> dict[str, Any]:
    return summary["groups"].get("ALL") or next(iter(summary["groups"].values()))


def _learned_cell(name: str, row: dict[str, Any]) -> str:
    if "learned" not in row:
        return ""
    if name.split("+")[0] == "centroid":
        return "reference"
    return "yes" if row["learned"] else "NO: did not learn"


def error_table(summary: dict[str, Any]) -> Table:
    """One row per method of the experiment's headline group: rank (methods that learned only), whether it
    learned, median [CI], mean, p90 in cm, seed range, Δ vs paper CNN. Rows that did not learn come last,
    unranked."""
    group = _headline(summary)
    ms, cmp = group["methods"], group["comparisons"]
    rows = []
    order = sorted(ms, key=lambda k: (not ms[k].get("learned", True), ms[k]["median_m"]))
    rank = 0
    for name in order:
        r = ms[name]
        c = cmp.get(f"{name} vs paper-cnn")
        delta = (
            f"{100 * c['diff_median_m']:.1f} [{100 * c['ci_low_m']:.1f}, {100 * c['ci_high_m']:.1f}]"
            if c
            else ""
        )
        ranked = r.get("learned", True)
        rank += ranked
        rows.append(
            [
                rank if ranked else "–",
                name,
                _learned_cell(name, r),
                _cm(r["median_m"]),
                f"[{100 * r['median_ci_m'][0]:.1f}, {100 * r['median_ci_m'][1]:.1f}]",
                _cm(r["mean_m"]),
                _cm(r["p90_m"]),
                r["runs"],
                _cm(r.get("seed_range_m")),
                delta,
            ]
        )
    return Table(
        [
            "rank",
            "method",
            "learned",
            "median cm",
            "95% CI (bootstrap over test locations)",
            "mean cm",
            "p90 cm",
            "runs",
            "seed range cm",
            "Δ median vs paper-cnn cm [95% CI]",
        ],
        rows,
        caption="Errors per test location (snapshots of a location averaged), test set of a "
        "location-disjoint random-TP split. Only methods that learned (better than the centroid with a "
        "paired interval below zero, predictions not collapsed onto the centre) are ranked.",
    )


def verdict_text(summary: dict[str, Any]) -> str:
    """What the report says about the methods that did not learn and about seeds that disagree."""
    group = _headline(summary)
    ms = group["methods"]
    bad = [k for k in ms if ms[k].get("learned") is False and k.split("+")[0] != "centroid"]
    base = sorted({k.split("+")[0] for k in bad})
    parts = []
    for m in base:
        why = "; ".join(ms[m]["verdict"]["why_not"]) if m in ms and ms[m].get("verdict") else ""
        expected = " (expected: it sees no information)" if m == "random-input" else ""
        parts.append(f"{m} did not learn on this map{expected}: {why}.")
    if parts:
        parts.append("These rows are listed without a rank.")
    for w in group.get("warnings", []):
        parts.append(f"Seeds: {w}.")
    return " ".join(parts)


def warnings_text(summary: dict[str, Any]) -> str:
    """The experiment's warnings exactly as the console printed them, each naming its experiment and
    group (``buffer b = 10 cm: paper-cnn did not learn (...)``); empty when there are none."""
    ws = summary.get("warnings") or []
    return "\n".join(f"warning: {w}" for w in ws)


def _buffer_cm(group: str) -> str:
    """A buffer group's name (its distance in metres) in cm."""
    try:
        return f"{100 * float(group):g}"
    except ValueError:
        return group


def buffer_table(summary: dict[str, Any]) -> Table:
    """Median error (cm) per method (rows) and buffer distance (columns)."""
    groups = list(summary["groups"])
    methods = sorted({m for g in groups for m in summary["groups"][g]["methods"] if not m.endswith("+avg")})

    def cell(g: str, m: str) -> float | str:
        row = summary["groups"][g]["methods"].get(m, {})
        v = _cm(row.get("median_m"))
        if row.get("learned") is False and m != "centroid" and isinstance(v, float):
            return f"{v:.1f} (did not learn)"
        return v

    rows = [[m] + [cell(g, m) for g in groups] for m in methods]
    return Table(
        ["method"] + [f"median cm, b = {_buffer_cm(g)} cm" for g in groups],
        rows,
        caption="Median error per test location against the buffer distance b; '(did not learn)': not "
        "better than the centroid beyond doubt at that distance, or predictions collapsed onto the centre.",
    )


def build_report(
    out: Path, info: dict[str, Any], summary: dict[str, Any], figures: dict[str, list[tuple[Path, str]]]
) -> tuple[Path, Path]:
    """Write the demo's report page under ``out``: the run, the survey, the CSI, the pipeline, the errors."""
    sections = [
        _overview_section(info),
        _survey_section(out, info["survey"]),
        Section(
            "CSI as recorded",
            "Raw amplitude and phase across subcarriers, as the paper's figures show them.",
            figures=[Figure(p, c) for p, c in figures.get("csi", [])],
        ),
        Section(
            "Preprocessing",
            "What the file reader repaired or dropped, then what each step of the paper's pipeline dropped.",
            code="\n".join(info["convert"]) + "\n\n" + "\n".join(info["preprocess"]),
            figures=[Figure(p, c) for p, c in figures.get("pipeline", [])],
        ),
        _random_tp_section(out, summary["random-tp"]),
    ]
    buf = summary.get("buffer")
    if buf:
        sections.append(
            Section(
                "Localization: distance buffer (honest)",
                "The same test blocks, with every training location closer than b to a test location "
                "removed: what is left is extrapolation, the error a new place would see.",
                code=warnings_text(buf),
                tables=[buffer_table(buf)],
                figures=_experiment_figures(out, "buffer"),
            )
        )
    prov = {k: info[k] for k in ("code_version", "seed", "config_source", "size")}
    prov["config"] = info["config"]
    return write_report(out, "OpenCSI Twin — demo report", sections, provenance=prov)


def _overview_section(info: dict[str, Any]) -> Section:
    """The report's first section: what the run did, with the wall time of each stage."""
    cfg = info["config"]
    times = info["stage_times_s"]
    survey = info["survey"]
    n_lines = len(cfg["floor"]["lines"])
    return Section(
        "What this is",
        f"The OpenCSI mission run end to end in the twin: a PyBullet Thymio followed {n_lines} taped lines "
        f"and stopped every {100 * cfg['survey']['step_m']:.0f} cm by dead reckoning "
        f"({survey['stops']} stops, {survey['simulated_s']:.0f} s of simulated time); at each stop the "
        f"channel twin recorded {cfg['survey']['subframes_per_stop']} subframes of 4-port LTE CSI as the "
        "modified srsLTE writes them. "
        "The files were converted into one HDF5 store, run through the paper's preprocessing into 39 x 4 x 2 "
        "images, and localized by the paper's CNN, our methods and the baselines on a split by location "
        "(test locations are never seen in training).",
        tables=[
            Table(
                ["stage", "wall time s"],
                [[k, v] for k, v in times.items()] + [["total", sum(times.values())]],
                caption="Wall time per stage on this machine.",
            )
        ],
    )


def _survey_section(out: Path, survey: dict[str, Any]) -> Section:
    """The survey section: each line's odometry error at its last stop and the survey figure."""
    errs = survey.get("line_end_error_cm", {})
    return Section(
        "Survey",
        "The floor, the tape, the true path of the point between the ground sensors, the recorded stops.",
        tables=[
            Table(
                ["line", "odometry error at its last stop cm"],
                [[k, v] for k, v in sorted(errs.items()) if v == v],
            )
        ]
        if errs
        else [],
        figures=[Figure(out / "map" / "survey.png", "survey: tape, true path, stops")]
        if (out / "map" / "survey.png").exists()
        else [],
    )


def _experiment_figures(out: Path, experiment: str) -> list[Figure]:
    """The figures an experiment of the demo drew, under ``localize/<experiment>/plots``."""
    plots = out / "localize" / experiment / "plots"
    return [Figure(p, f"{experiment}: {p.stem.replace('_', ' ')}") for p in sorted(plots.glob("*.png"))]


def _random_tp_section(out: Path, rtp: dict[str, Any]) -> Section:
    """The section of the paper's random-test-points split: the verdict, the error table, the figures."""
    notes = "; ".join(f"{k}: {v}" for k, v in METHOD_NOTES.items())
    return Section(
        "Localization: random test points",
        "The paper's split: 10 % of the locations are test and validation points, the rest train; on a "
        "map this small at least 20 test and 20 validation locations, so that an interval can tell a "
        "method from the centroid. On a fine grid this is interpolation between neighbours, which is "
        "why kNN is nearly exact here. "
        f"Best of our methods that learned: {rtp.get('best_method') or 'n/a'}. {verdict_text(rtp)} "
        f"{notes}.",
        code=warnings_text(rtp),
        tables=[error_table(rtp)],
        figures=_experiment_figures(out, "random-tp"),
    )
