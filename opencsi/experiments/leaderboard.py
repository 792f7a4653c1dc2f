"""A benchmark's leaderboard: per map and split, each method's errors with intervals over the split's
independent units, a "learned" verdict, paired comparisons of every pair of methods that learned,
partial-order ranks; error CDFs, a rank plot, tidy CSVs; comparison of two boards.

Statistics (:mod:`opencsi.core.stats`, docs/methods.md "Statistics"): a method's error at a location is
the mean of its snapshots' errors, averaged over the seeds; the locations of every split of a cell (the
three holes, the held-out lines, the dispositions) are pooled. Intervals and tests resample the split
kind's *units* (a held-out line, a hole, a 50 cm tile, a test block), stratified by disposition, never
single locations. Each method gets the verdict of :mod:`opencsi.experiments.verdict` (the function
``opencsi experiment`` uses): one that did not learn is listed without a rank and never wins, and the
centroid is the reference row. The methods that learned are compared pair by pair (paired block
bootstrap of the median difference, Wilcoxon signed-rank on per-unit differences, Holm-corrected over
the cell's pairs); ranks are the partial order of the resolved pairs, and every warning comes from those
tests. A cell with fewer than :data:`~opencsi.core.stats.MIN_UNITS` units ranks nothing.
"""

from __future__ import annotations

import base64
import csv
import html
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.core import stats
from opencsi.core.atomic import atomic_open, atomic_path, atomic_write_json, atomic_write_text
from opencsi.experiments.verdict import Pooled, honest_paired, judge_group, pooled, vs_centroid
from opencsi.localization.metrics import summarize
from opencsi.plots.pages import md_escape

#: the default reference of the Δ column, when the board holds it (else the first method)
REFERENCE = "paper-cnn"
#: the verdict's reference: never ranked, a row of its own
CENTROID = "centroid"
N_BOOT = 2000


def choose_reference(methods: list[str], reference: str | None = None) -> str | None:
    """The Δ column's reference: ``reference`` when given (it must be one of ``methods``), else
    paper-cnn when present, else the first method that is not the centroid."""
    if reference is not None:
        if reference not in methods:
            from opencsi.errors import ConfigError

            raise ConfigError(
                f"--reference {reference!r}: not a method of this run; known: {', '.join(methods)}"
            )
        return reference
    if REFERENCE in methods:
        return REFERENCE
    return next((m for m in methods if m != CENTROID), methods[0] if methods else None)


def _delta(
    m: str, ref: str, pools: dict[str, Pooled], pairs: dict[frozenset, dict[str, Any]], rankable: bool, rng
) -> dict[str, Any]:
    """``m - ref``: the cell's Holm-corrected pair where both are in it (a rankable cell), else a paired
    comparison of its own (no Holm p)."""
    pair = pairs.get(frozenset((m, ref))) if rankable else None
    if pair is None:
        c = honest_paired(pools[m], pools[ref], rng, N_BOOT)
        return {
            "diff_m": c["diff_median_m"],
            "ci_m": [c["ci_low_m"], c["ci_high_m"]],
            "p": c["wilcoxon_p"],
            "p_holm": None,
            "interval_unit": c["interval_unit"],
        }
    sign = 1.0 if pair["a"] == m else -1.0
    lo, hi = pair["ci_low_m"], pair["ci_high_m"]
    return {
        "diff_m": sign * pair["diff_median_m"],
        "ci_m": [lo, hi] if sign > 0 else [-hi, -lo],
        "p": pair["wilcoxon_p"],
        "p_holm": pair["p_holm"],
        "interval_unit": pair.get("interval_unit"),
    }


def _cell(
    runs_by_method: dict[str, list[dict[str, Any]]],
    methods: list[str],
    reference: str | None,
    seed: int,
) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    methods = [m for m in methods if m in runs_by_method]
    pools = {m: pooled(runs_by_method[m]) for m in methods}
    # the verdict: the same function as `opencsi experiment`, against the centroid
    group: dict[str, Any] = {"methods": {m: {} for m in methods}, "comparisons": {}}
    if CENTROID in pools:
        for m in methods:
            if m != CENTROID:
                group["comparisons"][f"{m} vs {CENTROID}"] = vs_centroid(pools[m], pools[CENTROID])
    judge_group(
        [r for m in methods for r in runs_by_method[m]], group, lambda m: [(m, "error_m")], seed=seed + 1
    )
    verdict = group["methods"]
    family = [m for m in methods if m != CENTROID and verdict[m].get("learned")]
    common = sorted(set.intersection(*(set(pools[m].keys) for m in family))) if family else []
    anchor = pools[family[0]] if family else next(iter(pools.values()))
    d = anchor.design(common if family else None)
    cmp = stats.compare_all({m: pools[m].take(common) for m in family}, d, seed=seed + 2, n_boot=N_BOOT)
    for p in cmp["pairs"]:
        p["interval_unit"] = stats.unit_name(d.kind, 1)
    by_pair = {frozenset((p["a"], p["b"])): p for p in cmp["pairs"]}
    ref = reference if reference in pools else None
    rows: dict[str, Any] = {}
    for m in methods:
        pl, runs = pools[m], runs_by_method[m]
        dm = pl.design()
        s = summarize(pl.error_m)
        lo, hi = stats.median_ci(pl.error_m, dm if dm.enough else pl.design_by_location(), rng, N_BOOT)
        v = verdict[m]
        role = "reference" if m == CENTROID else ("ranked" if v.get("learned") else "not learned")
        row = {
            "role": role,
            "learned": bool(v.get("learned")),
            "why_not": [] if m == CENTROID else list((v.get("verdict") or {}).get("why_not") or []),
            "median_m": s["median_m"],
            "median_ci_m": [lo, hi],
            "interval_unit": stats.unit_name(dm.kind if dm.enough else "location", 1),
            "mean_m": s["mean_m"],
            "p90_m": s["p90_m"],
            "rank": cmp["ranks"].get(m) if role == "ranked" else None,
            "delta_vs_ref_m": None,
            "delta_ci_m": None,
            "delta_wilcoxon_p": None,
            "delta_p_holm": None,
            "n_locations": len(pl.keys),
            "n_units": dm.n_units,
            "n_seeds": len({r["seed"] for r in runs}),
            "n_runs": len(runs),
            "seed_range_m": v.get("seed_range_m"),
            "verdict": v.get("verdict"),
            "fit_s_mean": float(np.mean([r.get("fit_s", np.nan) for r in runs])),
            "predict_s_mean": float(np.mean([r.get("predict_s", np.nan) for r in runs])),
        }
        if ref is not None and m == ref:
            row["delta_vs_ref_m"], row["delta_ci_m"] = 0.0, [0.0, 0.0]
        elif ref is not None:
            dl = _delta(m, ref, pools, by_pair, cmp["rankable"], rng)
            row["delta_vs_ref_m"], row["delta_ci_m"] = dl["diff_m"], dl["ci_m"]
            # a p over single locations would claim what the units cannot: none where they are too few
            row["delta_wilcoxon_p"] = dl["p"] if cmp["rankable"] else None
            row["delta_p_holm"] = dl["p_holm"]
        rows[m] = row
    ranked = sorted((m for m in family), key=lambda m: (rows[m]["rank"] or 0, rows[m]["median_m"]))
    rest = sorted(
        (m for m in methods if m not in family and m != CENTROID), key=lambda m: rows[m]["median_m"]
    )
    order = ranked + rest + ([CENTROID] if CENTROID in rows else [])
    return {
        "methods": rows,
        "order": order,
        "reference": ref,
        "unit": stats.unit_name(d.kind, 1),
        "n_units": d.n_units,
        "design": d.describe(),
        "rankable": cmp["rankable"],
        "too_few": cmp["too_few"],
        "family": family,
        "pairs": cmp["pairs"],
        "winner": _winner(family, cmp),
        "warnings": pair_warnings(cmp, len(family)),
        "seed_notes": list(group.get("warnings") or []),
        "n_locations": max((r["n_locations"] for r in rows.values()), default=0),
        "n_seeds": max((r["n_seeds"] for r in rows.values()), default=0),
    }


def _winner(family: list[str], cmp: dict[str, Any]) -> str | None:
    """The method that beats every other method that learned in a resolved pair (none with fewer than two
    such methods, or in a cell that cannot rank)."""
    if not cmp["rankable"] or len(family) < 2:
        return None
    for m in family:
        if all(p["resolved"] and p["better"] == m for p in cmp["pairs"] if m in (p["a"], p["b"])):
            return m
    return None


def pair_warnings(cmp: dict[str, Any], n_family: int) -> list[str]:
    """The cell's warnings, every one from the Holm-corrected paired tests: too few units to rank, or a
    pair of methods that learned whose difference is not resolved."""
    if cmp["too_few"]:
        return [cmp["too_few"]]
    out = []
    ranks = cmp["ranks"]
    n = len(cmp["pairs"])
    for p in cmp["pairs"]:
        if p["resolved"]:
            continue
        a, b = p["a"], p["b"]
        share = ranks[a] == ranks[b]
        out.append(
            f"{a} and {b}: not resolved by the paired test (Δ median {a} − {b} {_cm(p['diff_median_m'])} cm "
            f"{_ci([p['ci_low_m'], p['ci_high_m']])}, Wilcoxon p = {p['wilcoxon_p']:.2g}, Holm p = "
            f"{p['p_holm']:.2g} over {n} pair{'s' if n > 1 else ''} on {p['n_units']} units)"
            + (
                f": they share rank {ranks[a]}"
                if share
                else f": ranked {ranks[a]} and {ranks[b]} only through the other methods"
            )
        )
    return out


def build_leaderboard(
    results: list[dict[str, Any]],
    run: dict[str, Any],
    order: list[str] | None = None,
    seed: int = 0,
    reference: str | None = None,
) -> dict[str, Any]:
    """``{"maps": {MAP: {"splits": {SPLIT: cell}}}, "overall": {METHOD: {"mean_rank", "wins", "cells",
    "not_learned", "role"}}, "warnings": [...], "run": run}`` from a benchmark's results (see the module
    docstring; ``reference``: the Δ column's, :func:`choose_reference`)."""
    cells: dict[str, dict[str, dict[str, list]]] = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in results:
        cells[r["map"]][r["benchmark_split"]][r["method"]].append(r)
    all_methods = sorted({r["method"] for r in results})
    methods = [m for m in (order or []) if m in all_methods] + [
        m for m in all_methods if m not in (order or [])
    ]
    # a reference the caller chose stays, even where its tasks failed (its cells then show no Δ)
    ref = reference if reference is not None else (choose_reference(methods) if methods else None)
    maps: dict[str, Any] = {}
    ranks: dict[str, list[int]] = defaultdict(list)
    wins: dict[str, int] = defaultdict(int)
    not_learned: dict[str, int] = defaultdict(int)
    warnings = []
    split_order = run.get("splits") or []
    for map_name in sorted(cells):
        splits = {}
        for sp in sorted(
            cells[map_name], key=lambda s: (split_order.index(s) if s in split_order else 99, s)
        ):
            c = _cell(dict(cells[map_name][sp]), methods, ref, seed)
            splits[sp] = c
            for m, row in c["methods"].items():
                if row["rank"] is not None:
                    ranks[m].append(row["rank"])
                if row["role"] == "not learned":
                    not_learned[m] += 1
            if c["winner"]:
                wins[c["winner"]] += 1
            where = f"{map_name} · {sp}"
            warnings += [
                f"{where}: {m} did not learn ({'; '.join(c['methods'][m]['why_not'])})"
                for m in c["order"]
                if c["methods"][m]["role"] == "not learned"
            ]
            warnings += [f"{where}: {w}" for w in c["warnings"]]
        maps[map_name] = {"splits": splits}
    overall = {
        m: {
            "role": "reference" if m == CENTROID else "method",
            "mean_rank": float(np.mean(ranks[m])) if ranks[m] else None,
            "wins": int(wins.get(m, 0)),
            "cells": len(ranks[m]),
            "not_learned": int(not_learned.get(m, 0)),
        }
        for m in methods
    }
    return {"maps": maps, "overall": overall, "reference": ref, "warnings": warnings, "run": run}


# ------------------------------------------------------------------------------------------ outputs


def _cm(x: float | None) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.1f}"


def _ci(ci: list[float] | None) -> str:
    return "" if not ci else f"[{_cm(ci[0])}, {_cm(ci[1])}]"


def _p(x: float | None) -> str:
    return "" if x is None or not np.isfinite(x) else f"{x:.2g}"


def header(reference: str | None) -> list[str]:
    return [
        "rank",
        "method",
        "learned",
        "median cm [95% CI]",
        "mean cm",
        "p90 cm",
        f"Δ median vs {reference or '–'} cm [95% CI]",
        "p (Wilcoxon)",
        "p (Holm)",
        "fit s",
        "predict s",
    ]


def _learned_cell(r: dict[str, Any]) -> str:
    return {"reference": "ref", "ranked": "yes", "not learned": "no"}[r["role"]]


def _rank_cell(r: dict[str, Any]) -> str:
    if r["role"] == "reference":
        return "ref"
    return "–" if r["rank"] is None else str(r["rank"])


def _rows(cell: dict[str, Any]) -> list[list[str]]:
    out = []
    ref = cell.get("reference")
    for m in cell["order"]:
        r = cell["methods"][m]
        d = (
            ""
            if r["delta_vs_ref_m"] is None or m == ref
            else f"{_cm(r['delta_vs_ref_m'])} {_ci(r['delta_ci_m'])}"
        )
        out.append(
            [
                _rank_cell(r),
                m,
                _learned_cell(r),
                f"{_cm(r['median_m'])} {_ci(r['median_ci_m'])}",
                _cm(r["mean_m"]),
                _cm(r["p90_m"]),
                d,
                _p(r["delta_wilcoxon_p"]) if m != ref else "",
                _p(r["delta_p_holm"]) if m != ref else "",
                f"{r['fit_s_mean']:.1f}",
                f"{r['predict_s_mean']:.2f}",
            ]
        )
    return out


def _note(cell: dict[str, Any]) -> str:
    n_pairs = len(cell.get("pairs") or [])
    over = "units" if cell["rankable"] else "test locations (too few units: not for ranking)"
    return (
        f"Rests on {cell['n_locations']} test locations in {cell['design']} (unit: {cell['unit']}; pooled "
        f"over the split's dispositions) and {cell['n_seeds']} seed(s). Intervals: 95 % bootstrap over "
        f"{over}; "
        f"p: Wilcoxon signed-rank on per-unit differences, Holm-corrected over the {n_pairs} pair(s) of the "
        f"methods that learned. Methods that did not learn are listed without a rank; the centroid is the "
        f"reference."
    )


def write_markdown(board: dict[str, Any]) -> str:
    run = board["run"]
    failed = run.get("tasks_failed") or []
    lines = [
        "# Leaderboard",
        "",
        f"scale `{run.get('scale')}`, code {run.get('code_version')}, {run.get('tasks')} tasks "
        f"({run.get('tasks_run')} run now, {len(failed)} failed) in "
        f"{run.get('wall_s', 0):.0f} s on executor {run.get('executor')}; Δ against "
        f"`{board.get('reference')}`; statistics: docs/methods.md, Statistics",
        "",
    ]
    if board["overall"]:
        lines += [
            "## Overall",
            "",
            "| method | mean rank | wins | cells ranked | cells not learned |",
            "|---|---|---|---|---|",
        ]
        for m, o in _overall_order(board):
            mr = (
                "ref"
                if o["role"] == "reference"
                else ("–" if o["mean_rank"] is None else f"{o['mean_rank']:.2f}")
            )
            lines.append(f"| {md_escape(m)} | {mr} | {o['wins']} | {o['cells']} | {o['not_learned']} |")
        lines += [
            "",
            "A win: a cell where the method beats every other method that learned in a resolved pair.",
            "",
        ]
    for map_name, mp in board["maps"].items():
        for sp, cell in mp["splits"].items():
            hd = header(cell.get("reference"))
            lines += [
                f"## {md_escape(map_name)} · {md_escape(sp)}",
                "",
                _note(cell),
                "",
                "| " + " | ".join(hd) + " |",
                "|" + "---|" * len(hd),
            ]
            lines += ["| " + " | ".join([r[0], md_escape(r[1]), *r[2:]]) + " |" for r in _rows(cell)]
            why = [
                f"{md_escape(m)}: {'; '.join(cell['methods'][m]['why_not'])}"
                for m in cell["order"]
                if cell["methods"][m]["role"] == "not learned"
            ]
            if why:
                lines += ["", "did not learn:", "", *(f"- {w}" for w in why)]
            if cell["warnings"]:
                lines += ["", *(f"> warning: {w}" for w in cell["warnings"])]
            lines.append("")
    if failed:
        lines += ["## Failed tasks", ""]
        lines += [f"- failed: {md_escape(f['method'])} ({f['task_id']}): {f['error']}" for f in failed]
    return "\n".join(lines) + "\n"


def _overall_order(board: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    def key(kv):
        o = kv[1]
        return (o["role"] == "reference", o["mean_rank"] is None, o["mean_rank"] or 0.0, -o["wins"], kv[0])

    return sorted(board["overall"].items(), key=key)


LEADERBOARD_CSV = [
    "map",
    "split",
    "method",
    "role",
    "learned",
    "rank",
    "median_m",
    "median_ci_low_m",
    "median_ci_high_m",
    "mean_m",
    "p90_m",
    "reference",
    "delta_m",
    "delta_ci_low_m",
    "delta_ci_high_m",
    "wilcoxon_p",
    "p_holm",
    "n_locations",
    "n_units",
    "unit",
    "n_seeds",
    "rankable",
]


def leaderboard_rows(board: dict[str, Any]) -> list[dict[str, Any]]:
    """One tidy row per (map, split, method): the columns of :data:`LEADERBOARD_CSV`."""
    out = []
    for map_name, mp in board["maps"].items():
        for sp, cell in mp["splits"].items():
            for m in cell["order"]:
                r = cell["methods"][m]
                ci = r["delta_ci_m"] or [None, None]
                out.append(
                    {
                        "map": map_name,
                        "split": sp,
                        "method": m,
                        "role": r["role"],
                        "learned": r["learned"],
                        "rank": r["rank"],
                        "median_m": r["median_m"],
                        "median_ci_low_m": r["median_ci_m"][0],
                        "median_ci_high_m": r["median_ci_m"][1],
                        "mean_m": r["mean_m"],
                        "p90_m": r["p90_m"],
                        "reference": cell.get("reference"),
                        "delta_m": r["delta_vs_ref_m"],
                        "delta_ci_low_m": ci[0],
                        "delta_ci_high_m": ci[1],
                        "wilcoxon_p": r["delta_wilcoxon_p"],
                        "p_holm": r["delta_p_holm"],
                        "n_locations": r["n_locations"],
                        "n_units": cell["n_units"],
                        "unit": cell["unit"],
                        "n_seeds": r["n_seeds"],
                        "rankable": cell["rankable"],
                    }
                )
    return out


def write_csv(rows: list[dict[str, Any]], columns: list[str], path: Path) -> Path:
    """``rows`` as CSV (None as an empty field)."""
    with atomic_open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    return path


def _colours(board: dict[str, Any]) -> dict[str, Any]:
    """One colour per method, the same in every figure (:mod:`opencsi.plots.palette`)."""
    from opencsi.plots.palette import method_colours

    return method_colours(board["overall"])


def plot_cdfs(results: list[dict[str, Any]], board: dict[str, Any], out: Path) -> list[Path]:
    """One error CDF figure per (map, split): seed-averaged per-location errors of every method."""
    from opencsi.plots.localization import _plt

    plt = _plt()
    by: dict[tuple[str, str], dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        by[(r["map"], r["benchmark_split"])][r["method"]].append(r)
    paths = []
    out.mkdir(parents=True, exist_ok=True)
    colour = _colours(board)
    for (map_name, sp), runs in sorted(by.items()):
        fig, ax = plt.subplots(figsize=(6, 4))
        cell = board["maps"][map_name]["splits"][sp]
        for m in cell["order"]:
            e = np.sort(pooled(runs[m]).error_m) * 100
            role = cell["methods"][m]["role"]
            ax.plot(
                e,
                np.arange(1, len(e) + 1) / len(e),
                label=m
                + {"ranked": "", "not learned": " (did not learn)", "reference": " (reference)"}[role],
                color=colour.get(m),
                lw=2 if m == cell.get("reference") else 1,
                ls="--" if role != "ranked" else "-",
            )
        ax.set_xlabel("error per test location, cm")
        ax.set_ylabel("fraction of test locations")
        ax.set_title(f"{map_name} · {sp}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        p = out / f"cdf_{map_name}_{sp.replace(':', '_')}.png"
        fig.tight_layout()
        with atomic_path(p) as tmp:
            fig.savefig(tmp, dpi=90, format="png")
        plt.close(fig)
        paths.append(p)
    return paths


def plot_ranks(board: dict[str, Any], path: Path) -> Path:
    """Each method's rank in every (map, split) cell it is ranked in, one line per method."""
    from opencsi.plots.localization import _plt

    plt = _plt()
    cells = [(m, s) for m, mp in board["maps"].items() for s in mp["splits"]]
    fig, ax = plt.subplots(figsize=(max(5, 0.9 * len(cells) + 2), 4.5))
    colour = _colours(board)
    for method, o in board["overall"].items():
        if o["role"] == "reference":
            continue
        ys = [board["maps"][m]["splits"][s]["methods"].get(method, {}).get("rank") for m, s in cells]
        ys = [np.nan if y is None else y for y in ys]
        lw = 2 if method == board.get("reference") else 1
        ax.plot(range(len(cells)), ys, marker="o", label=method, color=colour[method], lw=lw)
    ax.set_xticks(range(len(cells)), [f"{m}\n{s}" for m, s in cells], fontsize=7)
    ax.invert_yaxis()
    ax.set_ylabel("rank (1 + methods that beat it, paired tests)")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=2, loc="upper left", bbox_to_anchor=(1, 1))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def write_html(board: dict[str, Any], figures: dict[str, Any]) -> str:
    """A self-contained page (figures inlined, no scripts)."""
    e = html.escape
    run = board["run"]
    failed = run.get("tasks_failed") or []
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>Leaderboard</title><style>",
        "body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;"
        "margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}td:nth-child(2),"
        "th:nth-child(2){text-align:left}.note{color:#444}.warn{color:#a40}</style></head><body>",
        "<h1>Leaderboard</h1>",
        f"<p class='note'>scale {e(str(run.get('scale')))}, code {e(str(run.get('code_version')))}, "
        f"{run.get('tasks')} tasks ({run.get('tasks_run')} run now, {len(failed)} failed) in "
        f"{run.get('wall_s', 0):.0f} s, executor {e(str(run.get('executor')))}; Δ against "
        f"{e(str(board.get('reference')))}</p>",
    ]
    if board["overall"]:
        parts.append(
            "<h2>Overall</h2><table><tr><th>method</th><th>mean rank</th><th>wins</th><th>cells ranked</th>"
            "<th>cells not learned</th></tr>"
        )
        for m, o in _overall_order(board):
            mr = (
                "ref"
                if o["role"] == "reference"
                else ("–" if o["mean_rank"] is None else f"{o['mean_rank']:.2f}")
            )
            parts.append(
                f"<tr><td>{e(m)}</td><td>{mr}</td><td>{o['wins']}</td><td>{o['cells']}</td>"
                f"<td>{o['not_learned']}</td></tr>"
            )
        parts.append("</table>")
        if figures.get("ranks"):
            parts.append(_img(figures["ranks"]))
    for map_name, mp in board["maps"].items():
        for sp, cell in mp["splits"].items():
            parts.append(f"<h2>{e(map_name)} · {e(sp)}</h2><p class='note'>{e(_note(cell))}</p><table><tr>")
            parts.append("".join(f"<th>{e(h)}</th>" for h in header(cell.get("reference"))) + "</tr>")
            for r in _rows(cell):
                parts.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>")
            parts.append("</table>")
            parts += [
                f"<p class='note'>did not learn: {e(m)}: {e('; '.join(cell['methods'][m]['why_not']))}</p>"
                for m in cell["order"]
                if cell["methods"][m]["role"] == "not learned"
            ]
            parts += [f"<p class='warn'>warning: {e(w)}</p>" for w in cell["warnings"]]
            fig = figures.get("cdf", {}).get((map_name, sp))
            if fig:
                parts.append(_img(fig))
    if failed:
        parts.append("<h2>Failed tasks</h2><ul>")
        parts += [f"<li>failed: {e(f['method'])} ({e(f['task_id'])}): {e(f['error'])}</li>" for f in failed]
        parts.append("</ul>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write_outputs(
    board: dict[str, Any], results: list[dict[str, Any]], out: Path, plots: bool = True
) -> None:
    """``out/leaderboard.{json,md,html,csv}``, ``out/errors.csv`` (:mod:`opencsi.experiments.tables`) and
    ``out/plots/`` (CDFs, ranks)."""
    from opencsi.experiments.tables import write_errors

    out = Path(out)
    atomic_write_json(out / "leaderboard.json", board)
    atomic_write_text(out / "leaderboard.md", write_markdown(board))
    write_csv(leaderboard_rows(board), LEADERBOARD_CSV, out / "leaderboard.csv")
    write_errors(results, out)
    figures: dict[str, Any] = {"cdf": {}}
    if plots and results:
        for p in plot_cdfs(results, board, out / "plots"):
            figures["cdf"][_cell_of(p, board)] = p
        figures["ranks"] = plot_ranks(board, out / "plots" / "ranks.png")
    atomic_write_text(out / "leaderboard.html", write_html(board, figures))


def _cell_of(path: Path, board: dict[str, Any]) -> tuple[str, str]:
    for m, mp in board["maps"].items():
        for s in mp["splits"]:
            if path.name == f"cdf_{m}_{s.replace(':', '_')}.png":
                return (m, s)
    return ("", "")


# ------------------------------------------------------------------------------------------ compare


def load_leaderboard(path: str | Path) -> dict[str, Any]:
    from opencsi.errors import FormatError

    p = Path(path)
    try:
        board = json.loads(p.read_text())
    except FileNotFoundError:
        raise FormatError(f"{p}: no such file") from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"{p}: not JSON (line {exc.lineno}: {exc.msg})") from None
    except UnicodeDecodeError as exc:
        raise FormatError(f"{p}: not a text file (byte {exc.start} is not UTF-8)") from None
    if not isinstance(board, dict) or "maps" not in board:
        raise FormatError(f"{p}: not a leaderboard (no 'maps' key)")
    return board


def _shared_ranks(cell: dict[str, Any], shared: set[str]) -> dict[str, int | None]:
    """Partial-order ranks of the cell's methods restricted to ``shared`` (its resolved pairs among them)."""
    fam = [m for m in cell.get("family", []) if m in shared]
    if not cell.get("rankable"):
        return dict.fromkeys(shared)
    pairs = [p for p in cell.get("pairs", []) if p["a"] in fam and p["b"] in fam]
    out: dict[str, int | None] = dict.fromkeys(shared)
    out.update(stats.partial_ranks(fam, pairs))
    return out


def compare(
    a: dict[str, Any],
    b: dict[str, Any],
    name_a: str = "A",
    name_b: str = "B",
    errors_a: list[dict[str, Any]] | None = None,
    errors_b: list[dict[str, Any]] | None = None,
    seed: int = 0,
) -> str:
    """Markdown: for every (map, split, method) both boards hold, the two medians and the paired change
    ``B - A`` over the test locations both rest on (the same split hash and location id, from the boards'
    ``errors.csv`` rows ``errors_a`` / ``errors_b``): a paired block bootstrap interval over the split's
    units and a Wilcoxon p, Holm-corrected over every row compared; "resolved" only where Holm and the
    interval agree. Where the boards share no split hash (another room, another split) it says that it
    cannot pair. Ranks are recomputed over the methods both boards hold, from each board's resolved pairs.
    """

    def index(rows):
        acc: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
        for r in rows or []:
            acc[(r["map"], r["split"], r["method"], r["split_hash"], r["location_id"])].append(r)
        return acc

    ia, ib = index(errors_a), index(errors_b)
    table, only, tests = [], [], []
    rng = np.random.default_rng(seed)
    for m in sorted(set(a["maps"]) | set(b["maps"])):
        if m not in a["maps"] or m not in b["maps"]:
            only.append(f"map {m} only in {name_a if m in a['maps'] else name_b}")
            continue
        sa, sb = a["maps"][m]["splits"], b["maps"][m]["splits"]
        for s in [*sa, *(x for x in sb if x not in sa)]:
            if s not in sa or s not in sb:
                only.append(f"{m} · {s} only in {name_a if s in sa else name_b}")
                continue
            ma, mb = sa[s]["methods"], sb[s]["methods"]
            shared = set(ma) & set(mb)
            ra_, rb_ = _shared_ranks(sa[s], shared), _shared_ranks(sb[s], shared)
            for meth in [*sa[s]["order"], *(x for x in sb[s]["order"] if x not in ma)]:
                if meth not in shared:
                    only.append(f"{m} · {s} · {meth} only in {name_a if meth in ma else name_b}")
                    continue
                ra, rb = ma[meth], mb[meth]
                keys = sorted(k[3:] for k in ia if k[:3] == (m, s, meth) and (m, s, meth, *k[3:]) in ib)
                row = {
                    "map": m,
                    "split": s,
                    "method": meth,
                    "a": ra,
                    "b": rb,
                    "rank": f"{ra_[meth] or '–'} → {rb_[meth] or '–'}",
                    "test": None,
                    "why": "",
                }
                if not keys:
                    row["why"] = "cannot pair: no shared split hash and test location" + (
                        "" if errors_a and errors_b else " (no errors.csv beside a board)"
                    )
                else:
                    ea = np.array([np.mean([x["error_m"] for x in ia[(m, s, meth, *k)]]) for k in keys])
                    eb = np.array([np.mean([x["error_m"] for x in ib[(m, s, meth, *k)]]) for k in keys])
                    first = [ia[(m, s, meth, *k)][0] for k in keys]
                    d = stats.design(
                        [x["unit"] for x in first],
                        [x["disposition"] for x in first],
                        kind=stats_kind(first[0]["unit"]),
                    )
                    c = stats.paired(eb, ea, d, rng)
                    c["design"] = d
                    row["test"] = c
                    tests.append(row)
                table.append(row)
    adj = stats.holm([r["test"]["wilcoxon_p"] for r in tests])
    for r, q in zip(tests, adj, strict=True):
        c = r["test"]
        c["p_holm"] = float(q)
        excl = c["ci_high_m"] < 0 or c["ci_low_m"] > 0
        if not c["design"].enough:
            r["why"] = f"too few units ({c['design'].describe()})"
        c["resolved"] = bool(c["design"].enough and q < stats.ALPHA and excl)
    lines = [
        f"# {name_a} vs {name_b}",
        "",
        "Paired on the test locations both boards rest on (same map, split hash, method, location); "
        "intervals over the split's units, Holm over the rows compared; ranks over the methods both hold.",
        "",
        "| map | split | method | A median cm [CI] | B median cm [CI] | B − A cm [95% CI] | p (Holm) | "
        "resolved | rank A → B | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        c = r["test"]
        diff = (
            f"{_cm(c['diff_median_m'])} {_ci([c['ci_low_m'], c['ci_high_m']])}"
            if c
            else _cm(r["b"]["median_m"] - r["a"]["median_m"])
        )
        a_med = f"{_cm(r['a']['median_m'])} {_ci(r['a']['median_ci_m'])}"
        b_med = f"{_cm(r['b']['median_m'])} {_ci(r['b']['median_ci_m'])}"
        ok = "yes" if c and c["resolved"] else "no"
        p_h = _p(c["p_holm"]) if c else ""
        lines.append(
            f"| {r['map']} | {r['split']} | {r['method']} | {a_med} | {b_med} | {diff} | {p_h} | {ok} | "
            f"{r['rank']} | {r['why']} |"
        )
    if only:
        lines += ["", *(f"- {o}" for o in only)]
    return "\n".join(lines) + "\n"


def stats_kind(unit_label: str) -> str:
    """The unit kind of an ``errors.csv`` unit label (for its name in messages)."""
    if "/tile" in unit_label:
        return "random-tp"
    if "/line@" in unit_label:
        return "buffer"
    if unit_label.startswith("hole"):
        return "holes"
    if unit_label.startswith("line-out"):
        return "line-out"
    return "location"
