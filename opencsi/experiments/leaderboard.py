"""A benchmark's leaderboard: the statistics layer's judgement of every (map, split) cell laid out as
tables, error CDFs, a rank plot and tidy CSVs; the comparison of two boards.

Everything that ranks, passes or warns comes from :func:`opencsi.core.stats.judge_cells` (one call over
the board, so that the "learned" verdicts are Holm-corrected over every method and cell; docs/methods.md,
"Statistics"): per-seed errors at the cell's common test locations go in, with positions, lines,
dispositions and seeds (:func:`opencsi.experiments.verdict.cell_data`); blocks from the measured
correlation, intervals, permutation tests, outcomes (learned / not shown / worse than the centroid),
ranks from the resolved and stable pairs, winners and warnings come out. This module only lays them out:
the Δ column is the judgement's test of ``method - reference`` (:func:`opencsi.core.stats.oriented`), so
choosing another reference changes no other number.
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
from opencsi.core.stats import oriented
from opencsi.experiments.verdict import cell_data, pooled
from opencsi.plots.pages import md_escape

#: the default reference of the Δ column, when the board holds it (else the first method)
REFERENCE = "paper-cnn"
#: the verdict's reference: never ranked, a row of its own
CENTROID = "centroid"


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


def _row(m: str, j: dict[str, Any], runs: list[dict[str, Any]], ref: str | None) -> dict[str, Any]:
    """One method's row of a cell: the judgement's numbers, its Δ against ``ref`` (the pair's test,
    oriented ``m - ref``) and the run's timings."""
    v = j["methods"][m]
    role = "reference" if m == CENTROID else v["outcome"]
    d = oriented(j, m, ref) if ref is not None and m != ref else None
    row = {
        **{k: v[k] for k in _METHOD_KEYS},
        "role": role,
        "learned": v["outcome"] == "learned",
        "why_not": [] if m == CENTROID else list(v["why"]),
        "rank": v["rank"] if role != "reference" else None,
        "delta_vs_ref_m": None if d is None else d["diff_median_m"],
        "delta_ci_m": None if d is None else [d["ci_low_m"], d["ci_high_m"]],
        "delta_ci_mc_se_m": None if d is None else d["ci_mc_se_m"],
        "delta_ci_res_cm": None if d is None else d.get("ci_res_cm"),
        "delta_p": None if d is None else d["p"],
        "delta_p_holm": None if d is None else d.get("p_holm"),
        "delta_state": None if d is None else d.get("state"),
        "n_runs": len(runs),
        "fit_s_mean": float(np.mean([r.get("fit_s", np.nan) for r in runs])),
        "predict_s_mean": float(np.mean([r.get("predict_s", np.nan) for r in runs])),
    }
    if ref is not None and m == ref:
        row["delta_vs_ref_m"], row["delta_ci_m"] = 0.0, [0.0, 0.0]
    return row


#: the per-method numbers of a judgement a board row carries as they are
_METHOD_KEYS = (
    "block_mode",
    "median_m",
    "median_ci_m",
    "median_ci_mc_se_m",
    "median_ci_res_cm",
    "mean_m",
    "p90_m",
    "n_locations",
    "block",
    "block_mode",
    "block_m",
    "unit",
    "interval_unit",
    "n_units",
    "n_eff",
    "n_seeds",
    "seeds",
    "seed_medians_m",
    "seed_spread_m",
    "seeded",
    "outcome",
    "range_m",
)


def _layout(j: dict[str, Any], runs_by_method: dict[str, list], methods: list[str], ref: str | None) -> dict:
    """A cell of the board from its judgement: rows in rank order (ranked, then the rest by median, the
    centroid last) and the judgement's cell-level numbers."""
    present = [m for m in methods if m in j["methods"]]
    rows = {m: _row(m, j, runs_by_method[m], ref if ref in j["methods"] else None) for m in present}
    ranked = sorted(
        (m for m in present if rows[m]["rank"] is not None),
        key=lambda m: (rows[m]["rank"], rows[m]["median_m"]),
    )
    rest = sorted(
        (m for m in present if rows[m]["rank"] is None and m != CENTROID), key=lambda m: rows[m]["median_m"]
    )
    keep = (
        "kind",
        "unit",
        "interval_unit",
        "n_units",
        "n_eff",
        "n_needed",
        "n_needed_verdict",
        "design",
        "rankable",
        "undetermined",
        "family",
        "pairs",
        "winner",
        "warnings",
        "n_locations",
        "n_seeds",
        "block",
        "block_m",
        "range_m",
        "correlogram",
    )
    return {
        "methods": rows,
        "order": ranked + rest + ([CENTROID] if CENTROID in rows else []),
        "reference": ref if ref in j["methods"] else None,
        **{k: j[k] for k in keep},
        "too_few": j["undetermined"],
    }


def _cells(results: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, list[dict[str, Any]]]]:
    cells: dict[tuple[str, str], dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        cells[(r["map"], r["benchmark_split"])][r["method"]].append(r)
    return cells


def _method_order(results: list[dict[str, Any]], order: list[str] | None) -> list[str]:
    all_methods = sorted({r["method"] for r in results})
    return [m for m in (order or []) if m in all_methods] + [m for m in all_methods if m not in (order or [])]


def judge_board(
    results: list[dict[str, Any]], methods: list[str], split_order: list[str], block_factor: float = 1.0
) -> dict[tuple[str, str], tuple[dict[str, Any], dict[str, list]]]:
    """Every cell's judgement (:func:`opencsi.core.stats.judge_cells`, the verdicts Holm-corrected over
    every method and cell of the board), with the cell's runs by method, keyed ``(map, split)``."""
    cells = _cells(results)
    keys = sorted(cells, key=lambda k: (k[0], split_order.index(k[1]) if k[1] in split_order else 99, k[1]))
    data = []
    for k in keys:
        by = {m: cells[k][m] for m in methods if m in cells[k]}
        data.append(cell_data(by, k)[0])
    judged = stats.judge_cells(data, block_factor=block_factor)
    return {
        k: (j, {m: cells[k][m] for m in methods if m in cells[k]}) for k, j in zip(keys, judged, strict=True)
    }


def _overall(maps: dict[str, Any], methods: list[str]) -> dict[str, Any]:
    ranks: dict[str, list[int]] = defaultdict(list)
    wins: dict[str, int] = defaultdict(int)
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for mp in maps.values():
        for c in mp["splits"].values():
            for m, row in c["methods"].items():
                if row["rank"] is not None:
                    ranks[m].append(row["rank"])
                counts[m][row["role"]] += 1
            if c["winner"]:
                wins[c["winner"]] += 1
    return {
        m: {
            "role": "reference" if m == CENTROID else "method",
            "mean_rank": float(np.mean(ranks[m])) if ranks[m] else None,
            "wins": int(wins.get(m, 0)),
            "cells": len(ranks[m]),
            "learned": int(counts[m]["learned"]),
            "not_shown": int(counts[m]["not shown"]),
            "worse": int(counts[m]["worse than the centroid"]),
            "not_learned": int(counts[m]["not shown"] + counts[m]["worse than the centroid"]),
        }
        for m in methods
    }


def build_leaderboard(
    results: list[dict[str, Any]],
    run: dict[str, Any],
    order: list[str] | None = None,
    seed: int = 0,
    reference: str | None = None,
    block_factor: float = 1.0,
) -> dict[str, Any]:
    """``{"maps": {MAP: {"splits": {SPLIT: cell}}}, "overall": {METHOD: {...}}, "warnings": [...], "run":
    run}`` from a benchmark's results: each cell the layout of its judgement (see the module docstring;
    ``reference``: the Δ column's, :func:`choose_reference`; ``seed`` is unused: every row has its own
    stream). ``block_factor`` scales every block (the sensitivity check's tests)."""
    del seed
    methods = _method_order(results, order)
    ref = reference if reference is not None else (choose_reference(methods) if methods else None)
    maps: dict[str, Any] = {}
    warnings = []
    for (map_name, sp), (j, by) in judge_board(
        results, methods, run.get("splits") or [], block_factor
    ).items():
        c = _layout(j, by, methods, ref)
        maps.setdefault(map_name, {"splits": {}})["splits"][sp] = c
        where = f"{map_name} · {sp}"
        warnings += [
            f"{where}: {m} {c['methods'][m]['role']} ({'; '.join(c['methods'][m]['why_not'])})"
            for m in c["order"]
            if c["methods"][m]["role"] in ("not shown", "worse than the centroid")
        ]
        warnings += [f"{where}: {w}" for w in c["warnings"]]
    overall = _overall(maps, methods)
    return {
        "maps": maps,
        "overall": overall,
        "reference": ref,
        "warnings": warnings,
        "run": run,
        "stats": stats_notes(),
    }


def stats_notes() -> dict[str, Any]:
    """The statistics' constants a board records (and its notes print)."""
    return {
        "alpha": stats.ALPHA,
        "level": stats.LEVEL,
        "n_boot": stats.N_BOOT,
        "n_perm": stats.N_PERM,
        "rho_max": stats.RHO_MAX,
        "min_block_m": stats.TILE_M,
        "min_seeds": stats.MIN_SEEDS,
        "n_batches": stats.N_BATCHES,
    }


# ------------------------------------------------------------------------------------------ outputs


def _cm(x: float | None, res_cm: float = 0.1) -> str:
    """Metres as cm, to the digit ``res_cm`` (0.1, 1 or 10)."""
    if x is None or not np.isfinite(x):
        return "–"
    if res_cm >= 10:
        return f"{round(100 * x / res_cm) * res_cm:.0f}"
    return f"{100 * x:.{1 if res_cm < 1 else 0}f}"


def _ci(ci: list[float] | None, mc_se_m: float | None = None, res_cm: float | None = None) -> str:
    """An interval printed to the digit a rerun with other streams prints alike (``res_cm``, from
    :func:`stats.interval`; else from its Monte-Carlo error, :func:`stats.resolution_cm`)."""
    if not ci:
        return ""
    if res_cm is not None and np.isfinite(res_cm):
        r = res_cm
    else:
        r = stats.resolution_cm(mc_se_m if mc_se_m is not None else float("nan"))
    return f"[{_cm(ci[0], r)}, {_cm(ci[1], r)}]"


def _p(x: float | None) -> str:
    return "" if x is None or not np.isfinite(x) else f"{x:.2g}"


def header(reference: str | None) -> list[str]:
    return [
        "rank",
        "method",
        "outcome",
        "median cm [95% CI]",
        "mean cm",
        "p90 cm",
        "seeds (spread cm)",
        "units (effective)",
        f"Δ median vs {reference or '–'} cm [95% CI]",
        "p (permutation)",
        "p (Holm)",
        "fit s",
        "predict s",
    ]


def _learned_cell(r: dict[str, Any]) -> str:
    return {"reference": "ref", "learned": "learned", "not shown": "not shown"}.get(r["role"], "worse")


def _rank_cell(r: dict[str, Any], cell: dict[str, Any]) -> str:
    if r["role"] == "reference":
        return "ref"
    if r["rank"] is None:
        return "undetermined" if cell.get("undetermined") else "–"
    unstable = any(
        p["unstable"] or p["state"] == "undetermined"
        for p in cell.get("pairs", [])
        if r.get("_name") in (p["a"], p["b"])
    )
    return f"{r['rank']}" + ("*" if unstable else "")


def _seed_cell(r: dict[str, Any]) -> str:
    if not r.get("seeded"):
        return f"{r['n_seeds']} (deterministic)"
    return f"{r['n_seeds']} ({_cm(r['seed_spread_m'])})"


def _rows(cell: dict[str, Any]) -> list[list[str]]:
    out = []
    ref = cell.get("reference")
    for m in cell["order"]:
        r = {**cell["methods"][m], "_name": m}
        d = (
            ""
            if r["delta_vs_ref_m"] is None or m == ref
            else f"{_cm(r['delta_vs_ref_m'])} {_ci(r['delta_ci_m'], None, r.get('delta_ci_res_cm'))}"
        )
        out.append(
            [
                _rank_cell(r, cell),
                m,
                _learned_cell(r),
                f"{_cm(r['median_m'])} {_ci(r['median_ci_m'], None, r.get('median_ci_res_cm'))}",
                _cm(r["mean_m"]),
                _cm(r["p90_m"]),
                _seed_cell(r),
                f"{r['n_units']} ({r['n_eff']:.1f})",
                d,
                _p(r["delta_p"]) if m != ref else "",
                _p(r["delta_p_holm"]) if m != ref else "",
                f"{r['fit_s_mean']:.1f}",
                f"{r['predict_s_mean']:.2f}",
            ]
        )
    return out


def _note(cell: dict[str, Any], notes: dict[str, Any] | None = None) -> str:
    """What a cell rests on: locations, block, units, effective units, the units and seeds a ranking
    needs, how the intervals and tests are made and their Monte-Carlo error."""
    s = {**stats_notes(), **(notes or {})}
    n_pairs = len(cell.get("pairs") or [])
    mc = [r.get("median_ci_mc_se_m") for r in cell["methods"].values()]
    mc = [x for x in mc if x is not None and np.isfinite(x)]
    rng = [x for x in (cell.get("range_m") or {}).values() if x is not None]
    corr = (
        f"paired differences correlate above {s['rho_max']:g} up to {min(rng):g}–{max(rng):g} m"
        if rng
        else "no positions"
    )
    head = f"**Undetermined**: {cell['undetermined']}. " if cell.get("undetermined") else ""
    return head + (
        f"Rests on {cell['n_locations']} test locations; block: {cell['block']} ({corr}), "
        f"{cell['design']}, {cell['n_eff']:.1f} effective; {cell['n_needed']} units needed for "
        f"{n_pairs} pair(s), {cell.get('n_needed_verdict', '–')} for a verdict; seeds: {cell['n_seeds']} "
        f"(a ranking needs {s['min_seeds']}). Statistic: the difference of medians; intervals: 95 % "
        f"hierarchical bootstrap ({s['n_boot']} resamples of dispositions, {cell['interval_unit']}s and "
        f"seeds; endpoints printed to the digit their Monte-Carlo error allows, at most "
        f"{100 * max(mc, default=0):.2f} cm here); p: permutation of the same difference on units "
        f"({s['n_perm']}+ sign patterns, or exact), Holm over the cell's pairs; outcomes Holm over every "
        f"method and cell. A rank with * has a pair that changes with half or twice the block (unstable) "
        f"or has too few units (undetermined); "
        f"the centroid is the reference."
    )


def _run_line(board: dict[str, Any]) -> str:
    """The board's provenance line: tasks planned, results read (what the board rests on), run now."""
    run = board["run"]
    failed = run.get("tasks_failed") or []
    used = run.get("results_used", run.get("tasks"))
    return (
        f"scale `{run.get('scale')}`, code {run.get('code_version')}, {run.get('tasks')} tasks planned, "
        f"rests on {used} results ({run.get('results_read', 0)} read from earlier runs, "
        f"{run.get('tasks_run')} run now, {len(failed)} failed) in "
        f"{run.get('wall_s', 0):.0f} s on executor {run.get('executor')}; Δ against "
        f"`{board.get('reference')}`; statistics: docs/methods.md, Statistics"
    )


def _overall_table(board: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    head = ["method", "mean rank", "wins", "cells ranked", "learned", "not shown", "worse than the centroid"]
    rows = []
    for m, o in _overall_order(board):
        ref = o["role"] == "reference"
        mr = "ref" if ref else ("–" if o["mean_rank"] is None else f"{o['mean_rank']:.2f}")
        rows.append(
            [
                m,
                mr,
                str(o["wins"]),
                str(o["cells"]),
                *(str(o.get(k, 0)) for k in ("learned", "not_shown", "worse")),
            ]
        )
    return head, rows


def _md_cell(map_name: str, sp: str, cell: dict[str, Any], notes: dict[str, Any] | None) -> list[str]:
    hd = header(cell.get("reference"))
    lines = [
        f"## {md_escape(map_name)} · {md_escape(sp)}",
        "",
        _note(cell, notes),
        "",
        "| " + " | ".join(hd) + " |",
        "|" + "---|" * len(hd),
    ]
    lines += ["| " + " | ".join([r[0], md_escape(r[1]), *r[2:]]) + " |" for r in _rows(cell)]
    why = [
        f"{md_escape(m)} ({cell['methods'][m]['role']}): {'; '.join(cell['methods'][m]['why_not'])}"
        for m in cell["order"]
        if cell["methods"][m]["role"] in ("not shown", "worse than the centroid")
    ]
    if why:
        lines += ["", "not learned:", "", *(f"- {w}" for w in why)]
    if cell["warnings"]:
        lines += ["", *(f"> warning: {w}" for w in cell["warnings"])]
    return [*lines, ""]


def write_markdown(board: dict[str, Any]) -> str:
    failed = board["run"].get("tasks_failed") or []
    lines = ["# Leaderboard", "", _run_line(board), ""]
    if board["overall"]:
        head, rows = _overall_table(board)
        lines += ["## Overall", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join([md_escape(r[0]), *r[1:]]) + " |" for r in rows]
        lines += [
            "",
            "A win: a cell where the method beats every other method in a resolved, stable pair.",
            "",
        ]
    for map_name, mp in board["maps"].items():
        for sp, cell in mp["splits"].items():
            lines += _md_cell(map_name, sp, cell, board.get("stats"))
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
    "outcome",
    "rank",
    "median_m",
    "median_ci_low_m",
    "median_ci_high_m",
    "median_ci_mc_se_m",
    "median_ci_res_cm",
    "mean_m",
    "p90_m",
    "reference",
    "delta_m",
    "delta_ci_low_m",
    "delta_ci_high_m",
    "delta_ci_mc_se_m",
    "delta_ci_res_cm",
    "p",
    "p_holm",
    "delta_state",
    "n_locations",
    "block",
    "block_m",
    "n_units",
    "n_eff",
    "n_needed",
    "unit",
    "interval_unit",
    "n_seeds",
    "seed_spread_m",
    "seed_medians_m",
    "rankable",
    "undetermined",
    "unstable_pairs",
]


def _csv_row(map_name: str, sp: str, cell: dict[str, Any], m: str) -> dict[str, Any]:
    r = cell["methods"][m]
    ci = r["delta_ci_m"] or [None, None]
    unstable = [
        p["b"] if p["a"] == m else p["a"] for p in cell["pairs"] if p["unstable"] and m in (p["a"], p["b"])
    ]
    return {
        "map": map_name,
        "split": sp,
        "method": m,
        **{
            k: r[k] for k in ("role", "learned", "outcome", "rank", "median_m", "median_ci_mc_se_m", "mean_m")
        },
        "median_ci_low_m": r["median_ci_m"][0],
        "median_ci_high_m": r["median_ci_m"][1],
        "p90_m": r["p90_m"],
        "reference": cell.get("reference"),
        "delta_m": r["delta_vs_ref_m"],
        "delta_ci_low_m": ci[0],
        "delta_ci_high_m": ci[1],
        "delta_ci_mc_se_m": r["delta_ci_mc_se_m"],
        "delta_ci_res_cm": r["delta_ci_res_cm"],
        "median_ci_res_cm": r["median_ci_res_cm"],
        "p": r["delta_p"],
        "p_holm": r["delta_p_holm"],
        **{k: r[k] for k in ("delta_state", "n_locations", "block", "block_mode", "block_m", "n_units")},
        "n_eff": r["n_eff"],
        "unit": r["unit"],
        "n_needed": cell["n_needed"],
        "interval_unit": r["interval_unit"],
        "n_seeds": r["n_seeds"],
        "seed_spread_m": r["seed_spread_m"],
        "seed_medians_m": " ".join(f"{x:.4f}" for x in r["seed_medians_m"]),
        "rankable": cell["rankable"],
        "undetermined": cell.get("undetermined"),
        "unstable_pairs": " ".join(sorted(unstable)),
    }


def leaderboard_rows(board: dict[str, Any]) -> list[dict[str, Any]]:
    """One tidy row per (map, split, method): the columns of :data:`LEADERBOARD_CSV`."""
    return [
        _csv_row(map_name, sp, cell, m)
        for map_name, mp in board["maps"].items()
        for sp, cell in mp["splits"].items()
        for m in cell["order"]
    ]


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
                label=m + ("" if role == "learned" else f" ({role})"),
                color=colour.get(m),
                lw=2 if m == cell.get("reference") else 1,
                ls="--" if role != "learned" else "-",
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


def _html_table(head: list[str], rows: list[list[str]]) -> str:
    e = html.escape
    return (
        "<table><tr>"
        + "".join(f"<th>{e(h)}</th>" for h in head)
        + "</tr>"
        + "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows)
        + "</table>"
    )


def _html_cell(map_name: str, sp: str, cell: dict[str, Any], board: dict[str, Any], figures) -> list[str]:
    e = html.escape
    parts = [f"<h2>{e(map_name)} · {e(sp)}</h2><p class='note'>{e(_note(cell, board.get('stats')))}</p>"]
    parts.append(_html_table(header(cell.get("reference")), _rows(cell)))
    for m in cell["order"]:
        r = cell["methods"][m]
        if r["role"] in ("not shown", "worse than the centroid"):
            parts.append(f"<p class='note'>{e(r['role'])}: {e(m)}: {e('; '.join(r['why_not']))}</p>")
    parts += [f"<p class='warn'>warning: {e(w)}</p>" for w in cell["warnings"]]
    fig = figures.get("cdf", {}).get((map_name, sp))
    return parts + ([_img(fig)] if fig else [])


def write_html(board: dict[str, Any], figures: dict[str, Any]) -> str:
    """A self-contained page (figures inlined, no scripts)."""
    e = html.escape
    failed = board["run"].get("tasks_failed") or []
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>Leaderboard</title><style>",
        "body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;"
        "margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}td:nth-child(2),"
        "th:nth-child(2){text-align:left}.note{color:#444}.warn{color:#a40}</style></head><body>",
        "<h1>Leaderboard</h1>",
        f"<p class='note'>{e(_run_line(board))}</p>",
    ]
    if board["overall"]:
        parts += ["<h2>Overall</h2>", _html_table(*_overall_table(board))]
        if figures.get("ranks"):
            parts.append(_img(figures["ranks"]))
    for map_name, mp in board["maps"].items():
        for sp, cell in mp["splits"].items():
            parts += _html_cell(map_name, sp, cell, board, figures)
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
    write_errors(results, out, board=board)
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


def _index_errors(rows: list[dict[str, Any]] | None) -> dict[tuple, dict[tuple, dict[int, dict[str, Any]]]]:
    """``(map, split, method) -> {(split hash, location id): {seed: row}}`` of an ``errors.csv``."""
    acc: dict[tuple, dict[tuple, dict[int, dict[str, Any]]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows or []:
        acc[(r["map"], r["split"], r["method"])][(r["split_hash"], r["location_id"])][int(r["seed"])] = r
    return acc


def _per_seed(by_loc: dict[tuple, dict[int, dict[str, Any]]], keys: list[tuple]) -> np.ndarray:
    """``[S, L]`` errors at ``keys`` by seed (a seed missing at a location: the mean of the others)."""
    seeds = sorted({s for k in keys for s in by_loc[k]})
    e = np.array([[by_loc[k][s]["error_m"] if s in by_loc[k] else np.nan for k in keys] for s in seeds])
    fill = np.nanmean(e, axis=0)
    return np.where(np.isfinite(e), e, fill[None, :])


def _change(cell_key: tuple, ia_m, ib_m, kind: str | None) -> stats.Change | None:
    keys = sorted(set(ia_m) & set(ib_m))
    if not keys:
        return None
    first = [next(iter(ia_m[k].values())) for k in keys]
    return stats.Change(
        key=cell_key,
        kind=kind or stats_kind(first[0]["unit"]),
        before_m=_per_seed(ia_m, keys),
        after_m=_per_seed(ib_m, keys),
        positions_m=np.array([[x["x_m"], x["y_m"]] for x in first], dtype=np.float64),
        region=np.array([x["split_name"] for x in first], dtype=str),
        disposition=np.array([x["disposition"] for x in first], dtype=np.int64),
        seeded=len({s for k in keys for s in ia_m[k]}) > 1 or len({s for k in keys for s in ib_m[k]}) > 1,
    )


def _compare_rows(a, b, name_a, name_b, ia, ib) -> tuple[list[dict[str, Any]], list[str]]:
    """The rows both boards hold (each with its :class:`~opencsi.core.stats.Change` or None) and the
    lines for what only one holds."""
    table, only = [], []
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
            shared = sorted(set(ma) & set(mb))
            ra_, rb_ = stats.ranks_among(sa[s], shared), stats.ranks_among(sb[s], shared)
            for meth in [*sa[s]["order"], *(x for x in sb[s]["order"] if x not in ma)]:
                if meth not in shared:
                    only.append(f"{m} · {s} · {meth} only in {name_a if meth in ma else name_b}")
                    continue
                ch = _change(
                    (m, s, meth), ia.get((m, s, meth), {}), ib.get((m, s, meth), {}), sa[s].get("kind")
                )
                table.append(
                    {
                        "map": m,
                        "split": s,
                        "method": meth,
                        "a": ma[meth],
                        "b": mb[meth],
                        "change": ch,
                        "rank": f"{ra_[meth] or '–'} → {rb_[meth] or '–'}",
                        "test": None,
                        "why": "",
                    }
                )
    return table, only


def compare(
    a: dict[str, Any],
    b: dict[str, Any],
    name_a: str = "A",
    name_b: str = "B",
    errors_a: list[dict[str, Any]] | None = None,
    errors_b: list[dict[str, Any]] | None = None,
    seed: int = 0,
) -> str:
    """Markdown: for every (map, split, method) both boards hold, the two medians and the change ``B - A``
    over the test locations both rest on (the same split hash and location id, from the boards'
    ``errors.csv`` rows ``errors_a`` / ``errors_b``), judged by
    :func:`opencsi.core.stats.judge_changes` (the board's statistic, blocks, sensitivity and gates, Holm
    over every row compared). Where the boards share no split hash it says that it cannot pair. Ranks
    are recomputed over the methods both boards hold, from each board's resolved pairs."""
    del seed
    table, only = _compare_rows(a, b, name_a, name_b, _index_errors(errors_a), _index_errors(errors_b))
    tested = [r for r in table if r["change"] is not None]
    for r, t in zip(tested, stats.judge_changes([r["change"] for r in tested]), strict=True):
        r["test"] = t
        r["why"] = t["why"]
    for r in table:
        if r["change"] is None:
            r["why"] = "cannot pair: no shared split hash and test location" + (
                "" if errors_a and errors_b else " (no errors.csv beside a board)"
            )
    return _compare_markdown(table, only, name_a, name_b)


def _compare_markdown(table, only, name_a: str, name_b: str) -> str:
    lines = [
        f"# {name_a} vs {name_b}",
        "",
        "Paired on the test locations both boards rest on (same map, split hash, method, location); the "
        "difference of medians, its hierarchical interval and permutation test over blocks from the "
        "data (half and twice checked), Holm over the rows compared; ranks over the methods both hold.",
        "",
        "| map | split | method | A median cm [CI] | B median cm [CI] | B − A cm [95% CI] | p (Holm) | "
        "resolved | rank A → B | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table:
        c = r["test"]
        diff = (
            f"{_cm(c['diff_median_m'])} {_ci([c['ci_low_m'], c['ci_high_m']], None, c.get('ci_res_cm'))}"
            if c
            else _cm(r["b"]["median_m"] - r["a"]["median_m"])
        )
        a_med = (
            f"{_cm(r['a']['median_m'])} {_ci(r['a']['median_ci_m'], None, r['a'].get('median_ci_res_cm'))}"
        )
        b_med = (
            f"{_cm(r['b']['median_m'])} {_ci(r['b']['median_ci_m'], None, r['b'].get('median_ci_res_cm'))}"
        )
        ok = "yes" if c and c["resolved"] else ("unstable" if c and c["unstable"] else "no")
        lines.append(
            f"| {r['map']} | {r['split']} | {r['method']} | {a_med} | {b_med} | {diff} | "
            f"{_p(c['p_holm']) if c else ''} | {ok} | {r['rank']} | {r['why']} |"
        )
    if only:
        lines += ["", *(f"- {o}" for o in only)]
    return "\n".join(lines) + "\n"


def stats_kind(unit_label: str) -> str:
    """The unit kind of an ``errors.csv`` unit label (for its name in messages)."""
    if "/tile" in unit_label:
        return "tile"
    if "/line@" in unit_label:
        return "buffer"
    if unit_label.startswith("hole"):
        return "holes"
    if unit_label.startswith("line-out"):
        return "line-out"
    return "location"
