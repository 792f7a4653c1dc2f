"""Aggregates of an experiment's results: per group and method the statistics layer's judgement
(:func:`opencsi.core.stats.judge_cells`, one call over the groups), spread over seeds, and the markdown
tables.

Each plain method's per-location error is the mean over the location's test snapshots of the
per-snapshot error (the paper's metric grouped by location); ``<method>+avg`` is the error of the
location's mean prediction. Intervals, tests, outcomes and warnings are those of docs/methods.md,
"Statistics": blocks from the data, a hierarchical bootstrap over dispositions, units and seeds, the
permutation test of the same difference of medians, Holm over every pair and every verdict.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import numpy as np

from opencsi.core import stats
from opencsi.core.stats import oriented
from opencsi.experiments.verdict import cell_data, learned_map

BASELINES = ("centroid", "random-input")
REFERENCE_METHOD = "paper-cnn"


def _group_key(g: str) -> tuple[int, float, str]:
    try:
        return (0, float(g), g)
    except ValueError:
        return (1, 0.0, g)


def _variants(method: str) -> list[tuple[str, str]]:
    if method == "centroid":
        return [(method, "error_m")]
    return [(method, "error_m"), (f"{method}+avg", "error_avg_m")]


def _group_cell(results: list[dict[str, Any]], key: tuple[str, ...]):
    """The layer's input for one group: every method and its ``+avg`` row (the mean prediction)."""
    by_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        by_method[r["method"]].append(r)
    key_err = {name: k for m in sorted(by_method) for name, k in _variants(m)}
    return by_method, cell_data(by_method, key, key_err)


def _group_row(
    name: str, v: dict[str, Any], runs: list[dict[str, Any]], key: str, evidence
) -> dict[str, Any]:
    medians = np.array([float(np.median(r["test"][key])) for r in runs])
    row = {
        **{k: v[k] for k in ("median_m", "median_ci_m", "median_ci_mc_se_m", "median_ci_res_cm", "mean_m")},
        **{k: v[k] for k in ("p90_m", "n_units")},
        **{k: v[k] for k in ("unit", "interval_unit", "block", "n_eff", "n_seeds", "seed_spread_m", "rank")},
        "outcome": v["outcome"],
        "runs": len(runs),
        "run_median_mean_m": float(medians.mean()),
        "run_median_std_m": float(medians.std()),
        "seed_range_m": v["seed_spread_m"],
        "splits": sorted({r["split"] for r in runs}),
        "learned": v["outcome"] == "learned",
        "verdict": {
            **evidence,
            "why_not": list(v["why"]),
            "outcome": v["outcome"],
            "vs_centroid": v.get("vs_reference"),
            "p_holm": v.get("p_holm"),
        },
    }
    if key == "error_m":
        row["snapshot_median_mean_m"] = float(np.mean([r["snapshot_errors"]["median_m"] for r in runs]))
        hist = [r["history"] for r in runs if r.get("history")]
        if hist:
            row["best_epoch_mean"] = float(np.mean([h["best_epoch"] for h in hist]))
    return row


def _comparisons(j: dict[str, Any]) -> dict[str, Any]:
    """``"A vs B"`` for every row against paper-cnn and the centroid (the layer's tests, oriented)."""
    out = {}
    for ref in (REFERENCE_METHOD, "centroid"):
        if ref not in j["methods"]:
            continue
        for name in j["methods"]:
            t = oriented(j, name, ref) if name != ref else None
            if t is not None:
                out[f"{name} vs {ref}"] = t
    return out


def _group_summary(j: dict[str, Any], by_method, evidence) -> dict[str, Any]:
    rows = {}
    for name, v in j["methods"].items():
        key = "error_avg_m" if name.endswith("+avg") else "error_m"
        rows[name] = _group_row(name, v, by_method[name.split("+")[0]], key, evidence[name])
    return {
        "methods": rows,
        "comparisons": _comparisons(j),
        "unit": j["unit"],
        "n_units": j["n_units"],
        "n_eff": j["n_eff"],
        "block": j["block"],
        "design": j["design"],
        "too_few": j["undetermined"],
        "intervals_over": unit_name_plural(j["interval_unit"]),
        "warnings": list(j["warnings"]),
        "pairs": j["pairs"],
        "rankable": j["rankable"],
    }


def unit_name_plural(one: str) -> str:
    return one + ("es" if one.endswith("h") else "s")


def summarize_groups(groups: dict[str, list[dict[str, Any]]], experiment: str) -> dict[str, dict[str, Any]]:
    """Each group's statistics, by one call of :func:`opencsi.core.stats.judge_cells` over all groups
    (their verdicts Holm-corrected together)."""
    prepared = {g: _group_cell(rs, (experiment, g)) for g, rs in groups.items()}
    judged = stats.judge_cells([p[1][0] for p in prepared.values()])
    return {
        g: _group_summary(j, by, cd[2]) for (g, (by, cd)), j in zip(prepared.items(), judged, strict=True)
    }


def summarize_group(results: list[dict[str, Any]], seed: int = 0) -> dict[str, Any]:
    """Statistics of one group's results (all methods; ``seed`` unused: each row has its own stream)."""
    del seed
    return summarize_groups({"all": results}, "group")["all"]


def summarize_experiment(results: list[dict[str, Any]], experiment: str) -> dict[str, Any]:
    """Per group summaries, plus a pooled ``ALL`` group for experiments whose groups are places (holes,
    lines) rather than a varied quantity (spacing, buffer)."""
    groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        groups[r["group"]].append(r)
    ordered = {g: groups[g] for g in sorted(groups, key=_group_key)}
    if experiment in ("holes", "line-out") and len(groups) > 1:
        ordered["ALL"] = results
    out: dict[str, Any] = {"experiment": experiment, "groups": summarize_groups(ordered, experiment)}
    last = out["groups"].get("ALL") or out["groups"][next(iter(ordered))]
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
            outcome = row.get("outcome", "not shown")
            out.append(f"{label}: {name} did not learn ({outcome}" + (f": {why})" if why else ")"))
        out += [f"{label}: {w}" for w in gs.get("warnings", [])]
    return out


def _cm(x: float) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.1f}"


def _ci(lo: float, hi: float, res_cm: float | None) -> str:
    """An interval to the digit a rerun with other streams prints alike (:func:`stats.interval`)."""
    r = res_cm if res_cm is not None and np.isfinite(res_cm) else 0.1
    digits = 1 if r < 1 else 0
    scale = 10 if r >= 10 else 1

    def one(x: float) -> str:
        return (
            "–" if x is None or not np.isfinite(x) else f"{round(100 * x / scale, digits) * scale:.{digits}f}"
        )

    return f"[{one(lo)}, {one(hi)}]"


def _learned(name: str, row: dict[str, Any]) -> str:
    """The "learned" cell: yes, **no**, or ref for the centroid (the verdict's reference)."""
    if "learned" not in row:
        return ""
    if name.split("+")[0] == "centroid":
        return "ref"
    return "yes" if row["learned"] else f"**{row.get('outcome', 'no')}**"


def _group_markdown(g: str, gs: dict[str, Any]) -> list[str]:
    """One group's table, what it rests on, the methods not learned and the warnings."""
    lines: list[str] = []
    lines += [
        f"## group {g}",
        "",
        f"Rests on {gs.get('design', '?')} ({gs.get('block', '?')}, {gs.get('n_eff', float('nan')):.1f} "
        f"effective); intervals: hierarchical bootstrap of dispositions, "
        f"{gs.get('intervals_over', 'units')} and seeds; p: permutation of the difference of medians on "
        f"units, Holm over every pair (docs/methods.md, Statistics)."
        + (f" {gs['too_few']}." if gs.get("too_few") else ""),
        "",
        "| method | learned | median cm [95% CI] | mean cm | p90 cm | runs | "
        "median over runs cm (±std) | seed range cm | Δ median vs paper-cnn cm [95% CI] | p (Holm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    ms = gs["methods"]
    for name in sorted(ms, key=lambda k: ms[k]["median_m"]):
        r = ms[name]
        c = gs["comparisons"].get(f"{name} vs {REFERENCE_METHOD}")
        cmp = (
            f"{_cm(c['diff_median_m'])} {_ci(c['ci_low_m'], c['ci_high_m'], c.get('ci_res_cm'))}" if c else ""
        )
        # with too few units a p over single locations would claim what they cannot
        p = f"{c['p_holm']:.2g}" if c and c.get("p_holm") is not None and not gs.get("too_few") else ""
        lines.append(
            f"| {name} | {_learned(name, r)} | {_cm(r['median_m'])} "
            f"{_ci(*r['median_ci_m'], r.get('median_ci_res_cm'))} | {_cm(r['mean_m'])} | "
            f"{_cm(r['p90_m'])} | {r['runs']} | "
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
        lines += ["**warnings**:", "", *[f"- {w}" for w in gs["warnings"]], ""]
    return lines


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
        lines += _group_markdown(g, gs)
    return "\n".join(lines)
