"""The paper protocol's results (``protocol.npz`` from ``opencsi protocol``) beside the paper's numbers:
tables, statistics-layer intervals and verdicts, and the paper's three figures redrawn from the twin.

Cells: random TP (the 3 dispositions pooled), each hole and the 3 holes pooled, each spacing (its
dispositions pooled). Per cell and method: the models' median errors (over the test locations), their
mean and standard deviation over models (the spread the paper's figures show); the pooled median of the
per-location errors (each location's error averaged over the models of its split) with its bootstrap
interval, and the paired verdict of every learned method against the paper's baseline (random-input)
and the centroid (:func:`verdict`, the one place the statistics layer is called).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core import stats

#: the paper's numbers (docs/reference.md §1.4), metres; the baseline is the CNN on random inputs
PAPER_RANDOM_TP_M = {"paper-cnn": 0.65, "random-input": 1.75, "centroid": 1.78}
#: where the paper's CNN beats the baseline (spacing cm -> beats), and on the holes
PAPER_SPACING_BEATS = {2: True, 5: True, 10: True, 50: False, 100: False, 200: False}
PAPER_HOLES = "better than the baseline (no number given)"
BASELINE = "random-input"
METHOD_ORDER = ("paper-cnn", "inv-cnn", "knn", "random-input", "centroid")


def cells(a: dict[str, np.ndarray]) -> list[tuple[str, np.ndarray]]:
    """(cell name, model mask) in the report's order."""
    exp, split = a["experiment"], a["split"]
    out = [("random TP", exp == "random-tp")]
    holes = sorted(set(split[exp == "holes"].tolist()))
    out += [(h, split == h) for h in holes]
    if holes:
        out.append(("holes pooled", exp == "holes"))
    for cm in PAPER_SPACING_BEATS:
        m = exp == f"spacing:{cm}"
        if m.any():
            out.append((f"spacing {cm} cm", m))
    return out


def model_medians(a: dict[str, np.ndarray], mask: np.ndarray) -> np.ndarray:
    """Each selected model's median per-location error, metres."""
    starts, counts = a["start"][mask], a["count"][mask]
    return np.array([np.median(a["error_m"][s : s + c]) for s, c in zip(starts, counts, strict=True)])


def pooled(a: dict[str, np.ndarray], mask: np.ndarray) -> dict[tuple[str, int], float]:
    """(split, location id) -> the location's error averaged over the selected models of its split."""
    sums: dict[tuple[str, int], list[float]] = {}
    for i in np.flatnonzero(mask):
        s, c, sp = int(a["start"][i]), int(a["count"][i]), str(a["split"][i])
        locs, errs = a["location_id"][s : s + c].tolist(), a["error_m"][s : s + c].tolist()
        for loc, e in zip(locs, errs, strict=True):
            sums.setdefault((sp, loc), []).append(e)
    return {k: float(np.mean(v)) for k, v in sums.items()}


def verdict(err_a_m: np.ndarray, err_b_m: np.ndarray, locations: list[tuple[str, int]]) -> dict[str, Any]:
    """The statistics layer on A against B, paired by test location (strata: the splits): A's median
    with its interval, the paired difference with its interval, and the verdict: ``better`` (the
    interval of A - B below 0), ``worse`` (above 0) or ``not resolved``. The one call into
    :mod:`opencsi.core.stats` of this report."""
    d = stats.design([loc for _, loc in locations], [sp for sp, _ in locations])
    lo, hi = stats.median_ci(err_a_m, d)
    p = stats.paired(err_a_m, err_b_m, d)
    word = "better" if p["ci_high_m"] < 0 else "worse" if p["ci_low_m"] > 0 else "not resolved"
    return {
        "median_m": float(np.median(err_a_m)),
        "ci_m": [lo, hi],
        "diff_m": p["diff_median_m"],
        "diff_ci_m": [p["ci_low_m"], p["ci_high_m"]],
        "wilcoxon_p": p["wilcoxon_p"],
        "verdict": word,
    }


def summarize(a: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per cell and method: models, mean and std of their medians, the pooled verdicts (metres)."""
    out: dict[str, Any] = {}
    for name, cmask in cells(a):
        methods = [m for m in METHOD_ORDER if (cmask & (a["method"] == m)).any()]
        pools = {m: pooled(a, cmask & (a["method"] == m)) for m in methods}
        row: dict[str, Any] = {}
        for m in methods:
            med = model_medians(a, cmask & (a["method"] == m))
            entry: dict[str, Any] = {
                "models": int(med.size),
                "mean_m": float(med.mean()),
                "std_m": float(med.std()),
            }
            for ref in (BASELINE, "centroid"):
                if ref == m or ref not in pools:
                    continue
                keys = sorted(set(pools[m]) & set(pools[ref]))
                ea = np.array([pools[m][k] for k in keys])
                eb = np.array([pools[ref][k] for k in keys])
                entry[f"vs_{ref}"] = verdict(ea, eb, keys)
            if "vs_centroid" not in entry and m == "centroid":
                keys = sorted(pools[m])
                e = np.array([pools[m][k] for k in keys])
                entry["pooled_median_m"] = float(np.median(e))
            row[m] = entry
        out[name] = row
    return out


def _cm(x: float) -> str:
    return f"{100 * x:.1f}"


def paper_value(cell: str, method: str) -> str:
    """The paper's number or claim for a cell, as text."""
    if cell == "random TP":
        v = PAPER_RANDOM_TP_M.get(method)
        return f"{_cm(v)} cm" if v is not None else "–"
    if cell.startswith("spacing") and method == "paper-cnn":
        cm = int(cell.split()[1])
        return "beats the baseline" if PAPER_SPACING_BEATS[cm] else "does not beat the baseline"
    if cell.startswith("hole") and method == "paper-cnn":
        return PAPER_HOLES
    return "–"


def markdown_table(summary: dict[str, Any]) -> str:
    """One row per (cell, method): the twin's numbers, the verdicts, the paper's."""
    lines = [
        "| cell | method | models | median of each model, mean ± sd (cm) "
        "| pooled median [95 % interval] (cm) | against random-input: Δ [interval] (cm), verdict "
        "| against the centroid | the paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for cell, row in summary.items():
        for m, e in row.items():
            own = e.get("vs_centroid") or e.get(f"vs_{BASELINE}")
            pooled_txt = (
                f"{_cm(own['median_m'])} [{_cm(own['ci_m'][0])}, {_cm(own['ci_m'][1])}]"
                if own
                else _cm(e.get("pooled_median_m", float("nan")))
            )
            vs = []
            for ref in (BASELINE, "centroid"):
                v = e.get(f"vs_{ref}")
                vs.append(
                    f"{float(100 * v['diff_m']):+.1f} [{100 * v['diff_ci_m'][0]:+.1f}, "
                    f"{100 * v['diff_ci_m'][1]:+.1f}], {v['verdict']}"
                    if v
                    else "–"
                )
            lines.append(
                f"| {cell} | {m} | {e['models']} | {_cm(e['mean_m'])} ± {_cm(e['std_m'])} | {pooled_txt} "
                f"| {vs[0]} | {vs[1]} | {paper_value(cell, m)} |"
            )
    return "\n".join(lines)


def spacing_claims(summary: dict[str, Any]) -> list[dict[str, Any]]:
    """Per spacing: does the paper CNN beat the baseline on the twin, and did it in the paper?"""
    out = []
    for cm, paper in PAPER_SPACING_BEATS.items():
        e = summary.get(f"spacing {cm} cm", {}).get("paper-cnn", {}).get(f"vs_{BASELINE}")
        if e:
            out.append(
                {
                    "spacing_cm": cm,
                    "paper_beats": paper,
                    "twin": e["verdict"],
                    "agree": (e["verdict"] == "better") == paper,
                }
            )
    return out


def write_json(summary: dict[str, Any], meta: dict[str, Any], path: Path) -> Path:
    path.write_text(
        json.dumps({"meta": meta, "cells": summary, "spacing_claims": spacing_claims(summary)}, indent=1)
    )
    return path
