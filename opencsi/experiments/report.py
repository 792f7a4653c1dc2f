"""Aggregates of an experiment's results: per group and method, spread over seeds and dispositions,
bootstrap intervals over test locations, paired comparisons, and the markdown tables.

Each plain method's per-location error is the mean over the location's test snapshots of the
per-snapshot error (the paper's metric grouped by location); ``<method>+avg`` is the error of the
location's mean prediction. Pooled statistics first average a location's error over the seeds, then pool
the locations of every split (disposition) of the group; the bootstrap resamples those locations.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from opencsi.core import stats
from opencsi.experiments.verdict import Pooled, honest_paired, judge_group, learned_map, pooled, vs_centroid
from opencsi.localization.metrics import summarize

BASELINES = ("centroid", "random-input")
REFERENCE_METHOD = "paper-cnn"
N_BOOT = 2000


def _group_key(g: str) -> tuple[int, float, str]:
    try:
        return (0, float(g), g)
    except ValueError:
        return (1, 0.0, g)


def _variants(method: str) -> list[tuple[str, str]]:
    if method == "centroid":
        return [(method, "error_m")]
    return [(method, "error_m"), (f"{method}+avg", "error_avg_m")]


def summarize_group(results: list[dict[str, Any]], seed: int = 0) -> dict[str, Any]:
    """Statistics of one group's results (all methods)."""
    by_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        by_method[r["method"]].append(r)
    rows: dict[str, Any] = {}
    pools: dict[str, Pooled] = {}
    rng = np.random.default_rng(seed)
    for m, runs in sorted(by_method.items()):
        for name, key in _variants(m):
            per_run = [summarize(np.asarray(r["test"][key])) for r in runs]
            medians = np.array([p["median_m"] for p in per_run])
            pools[name] = pl = pooled(runs, key)
            d = pl.design()
            s = summarize(pl.error_m)
            lo, hi = stats.median_ci(pl.error_m, d if d.enough else pl.design_by_location(), rng, N_BOOT)
            row = {
                **s,
                "median_ci_m": [lo, hi],
                "runs": len(runs),
                "run_median_mean_m": float(medians.mean()),
                "run_median_std_m": float(medians.std()),
                "splits": sorted({r["split"] for r in runs}),
                "n_units": d.n_units,
                "unit": stats.unit_name(d.kind, 1),
                "interval_unit": stats.unit_name(d.kind if d.enough else "location", 1),
            }
            if key == "error_m":
                snap = [r["snapshot_errors"]["median_m"] for r in runs]
                row["snapshot_median_mean_m"] = float(np.mean(snap))
                hist = [r["history"] for r in runs if r.get("history")]
                if hist:
                    row["best_epoch_mean"] = float(np.mean([h["best_epoch"] for h in hist]))
            rows[name] = row
    comparisons: dict[str, Any] = {}
    for ref in (REFERENCE_METHOD, "centroid"):
        if ref not in pools:
            continue
        for name, pl in pools.items():
            if name == ref or pl.keys != pools[ref].keys:
                continue
            comparisons[f"{name} vs {ref}"] = (
                vs_centroid(pl, pools[ref])
                if ref == "centroid"
                else honest_paired(pl, pools[ref], rng, N_BOOT)
            )
    any_pool = next(iter(pools.values()), None)
    d = any_pool.design() if any_pool else stats.design([])
    out = {
        "methods": rows,
        "comparisons": comparisons,
        "unit": stats.unit_name(d.kind, 1),
        "n_units": d.n_units,
        "design": d.describe(),
        "too_few": d.too_few(),
        "intervals_over": stats.unit_name(d.kind if d.enough else "location", 2),
    }
    judge_group(results, out, _variants, seed=seed + 1)
    return out


def summarize_experiment(results: list[dict[str, Any]], experiment: str) -> dict[str, Any]:
    """Per group summaries, plus a pooled ``ALL`` group for experiments whose groups are places (holes,
    lines) rather than a varied quantity (spacing, buffer)."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        groups[r["group"]].append(r)
    out: dict[str, Any] = {"experiment": experiment, "groups": {}}
    for g in sorted(groups, key=_group_key):
        out["groups"][g] = summarize_group(groups[g])
    if experiment in ("holes", "line-out") and len(groups) > 1:
        out["groups"]["ALL"] = summarize_group(results)
    last = out["groups"].get("ALL") or out["groups"][sorted(groups, key=_group_key)[0]]
    cands = {
        k: v["median_m"]
        for k, v in last["methods"].items()
        if k.split("+")[0] not in BASELINES and not k.startswith(REFERENCE_METHOD) and v.get("learned", True)
    }
    if cands:
        out["best_method"] = min(cands, key=cands.get)
    out["learned"] = learned_map(out)
    out["warnings"] = experiment_warnings(out)
    return out


def group_label(experiment: str, group: str) -> str:
    """How a warning names a group: ``buffer b = 10 cm``, ``spacing 5 cm``, ``holes hole-1``,
    ``line-out line-3``, ``holes (pooled)``, ``random-tp``."""
    if group == "ALL":
        return f"{experiment} (pooled)"
    if experiment in ("buffer", "spacing"):
        try:
            cm = f"{100 * float(group):g} cm"
        except ValueError:
            return f"{experiment} {group}"
        return f"buffer b = {cm}" if experiment == "buffer" else f"spacing {cm}"
    if experiment == "random-tp" and group == "all":
        return "random-tp"
    return f"{experiment} {group}"


def experiment_warnings(summary: dict[str, Any]) -> list[str]:
    """One line per method that did not learn in a group and per seed warning, each naming the experiment
    and group (``buffer b = 10 cm: paper-cnn did not learn: ...``): what the console prints and the
    reports show."""
    exp = summary["experiment"]
    out = []
    for g, gs in summary["groups"].items():
        label = group_label(exp, g)
        for name, row in sorted(gs["methods"].items()):
            if "+" in name or name in BASELINES[:1] or row.get("learned") is not False:
                continue
            why = "; ".join((row.get("verdict") or {}).get("why_not") or [])
            out.append(f"{label}: {name} did not learn" + (f" ({why})" if why else ""))
        out += [f"{label}: {w}" for w in gs.get("warnings", [])]
    return out


def _cm(x: float) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.1f}"


def _learned(name: str, row: dict[str, Any]) -> str:
    """The "learned" cell: yes, **no**, or ref for the centroid (the verdict's reference)."""
    if "learned" not in row:
        return ""
    if name.split("+")[0] == "centroid":
        return "ref"
    return "yes" if row["learned"] else "**no**"


def write_markdown(summary: dict[str, Any]) -> str:
    """The summary as markdown tables (errors in cm)."""
    lines = [f"# {summary['experiment']}", ""]
    run = summary.get("run", {})
    if run:
        lines += [
            f"scale `{run.get('scale')}`, seeds {run.get('seeds')}, snapshots/location "
            f"{run.get('snapshots_per_location')}, features `{run.get('features')}` "
            f"(sha256 {str(run.get('features_sha256'))[:12]}), code {run.get('code_version')}, "
            f"{run.get('tasks')} tasks in {run.get('wall_s', 0):.0f} s",
            "",
        ]
    if summary.get("best_method"):
        lines += [
            f"best non-paper method that learned (pooled median, last group): **{summary['best_method']}**",
            "",
        ]
    not_learned = sorted(k for k, v in summary.get("learned", {}).items() if not v and k != "centroid")
    if not_learned:
        lines += [
            "**did not learn** (not better than the centroid beyond doubt, or collapsed): "
            + ", ".join(not_learned),
            "",
        ]
    if summary.get("warnings"):
        lines += ["**warnings**:", "", *[f"- {w}" for w in summary["warnings"]], ""]
    for g, gs in summary["groups"].items():
        lines += [
            f"## group {g}",
            "",
            f"Rests on {gs.get('design', '?')}; intervals resample "
            f"{gs.get('intervals_over', 'test locations')} (docs/methods.md, Statistics)."
            + (f" {gs['too_few']}." if gs.get("too_few") else ""),
            "",
            "| method | learned | median cm [95% CI] | mean cm | p90 cm | runs | "
            "median over runs cm (±std) | seed range cm | Δ median vs paper-cnn cm [95% CI] | p (Wilcoxon) |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        ms = gs["methods"]
        for name in sorted(ms, key=lambda k: ms[k]["median_m"]):
            r = ms[name]
            c = gs["comparisons"].get(f"{name} vs {REFERENCE_METHOD}")
            cmp = f"{_cm(c['diff_median_m'])} [{_cm(c['ci_low_m'])}, {_cm(c['ci_high_m'])}]" if c else ""
            # with too few units a p over single locations would claim what they cannot
            p = f"{c['wilcoxon_p']:.2g}" if c and not gs.get("too_few") else ""
            lines.append(
                f"| {name} | {_learned(name, r)} | {_cm(r['median_m'])} [{_cm(r['median_ci_m'][0])}, "
                f"{_cm(r['median_ci_m'][1])}] | {_cm(r['mean_m'])} | {_cm(r['p90_m'])} | {r['runs']} | "
                f"{_cm(r['run_median_mean_m'])} ± {_cm(r['run_median_std_m'])} | "
                f"{_cm(r.get('seed_range_m'))} | {cmp} | {p} |"
            )
        lines.append("")
        why = [
            f"- {name}: {'; '.join(ms[name]['verdict']['why_not'])}"
            for name in sorted(ms)
            if ms[name].get("learned") is False and name != "centroid" and ms[name].get("verdict")
        ]
        if why:
            lines += ["did not learn:", "", *why, ""]
        if gs.get("warnings"):
            lines += ["**seed warnings**:", "", *[f"- {w}" for w in gs["warnings"]], ""]
    return "\n".join(lines)
