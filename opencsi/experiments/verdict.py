"""Did a method learn? The verdict of every method row, and a warning when seeds disagree.

A method *learned* on a group of splits when all three hold (each is recorded as evidence):

1. **It beats the centroid beyond doubt**: the paired bootstrap interval (over the same test locations,
   docs/reference.md, "Evaluation practice") of ``median(method) - median(centroid)`` lies below zero.
   The interval resamples the split kind's independent units (:func:`opencsi.core.stats.units_for`: a
   held-out line, a hole, a 50 cm tile, a test block) where there are at least
   :data:`~opencsi.core.stats.MIN_UNITS` of them; with fewer (one held-out line, one hole) it resamples
   test locations and the evidence says so (``interval_unit``): a verdict about learning at all, not a
   ranking, which such a cell never gives.
2. **Its predictions spread**: the RMS distance of its per-location mean predictions from their mean is at
   least :data:`MIN_SPREAD_RATIO` of the same spread of the true test positions. A network that collapsed
   onto the centre (as the paper's random-input baseline does) predicts with a ratio near zero.
3. **For networks, validation says so too**: the validation loss at the restored epoch is below the loss
   of predicting the training centroid on the same validation targets.

Each run (split and seed) gets the same verdict on its own test locations; a method row learned only when
the pooled test passes *and* at least half of its runs learned. The centroid is the reference and never
"learned". Seeds: per split, the range (max - min) of the run medians over seeds; the largest over the
group's splits is the row's ``seed_range_m``. When that range of either side of a comparison exceeds the
difference of their medians, the group carries a warning: the ranking of the two is not settled.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any

import numpy as np

from opencsi.core import stats

#: smallest ratio of prediction spread to test-position spread that counts as "not collapsed" (a project
#: choice: the random-input baseline gives ~0.05 on the twin maps, methods that learned 0.7-1.0)
MIN_SPREAD_RATIO = 0.25
REFERENCE = "centroid"
N_BOOT = 2000
#: the bootstrap seed of every comparison against the centroid (see :func:`vs_centroid`)
VERDICT_SEED = 20_240_601


@dataclass(frozen=True)
class Pooled:
    """A method's seed-averaged error per test location, pooled over the splits of a group or cell.

    Attributes:
        keys: ``(split name, location id)`` per location, sorted.
        error_m: ``[L]`` the error averaged over the seeds, metres.
        true_m: ``[L, 2]`` true positions (NaN where a result does not carry them), metres.
        pred_m: ``[L, 2]`` the mean prediction averaged over the seeds (NaN where not carried), metres.
        disposition: ``[L]`` the disposition of each location's split.
        kind: the split kind (the results' ``experiment``).
    """

    keys: list[tuple[str, int]]
    error_m: np.ndarray
    true_m: np.ndarray
    pred_m: np.ndarray
    disposition: np.ndarray
    kind: str

    def take(self, keys: list[tuple[str, int]]) -> np.ndarray:
        """The errors at ``keys`` (each must be in :attr:`keys`)."""
        at = {k: i for i, k in enumerate(self.keys)}
        return self.error_m[[at[k] for k in keys]]

    def design(self, keys: list[tuple[str, int]] | None = None) -> stats.Design:
        """The resampling design of ``keys`` (default all): units by the split kind, strata by
        disposition; every location its own unit where positions are missing."""
        keys = self.keys if keys is None else keys
        at = {k: i for i, k in enumerate(self.keys)}
        idx = np.array([at[k] for k in keys], dtype=np.int64)
        pos = self.true_m[idx] if len(idx) else np.zeros((0, 2))
        split = [k[0] for k in keys]
        kind = unit_kind(self.kind, pos)
        units = stats.units_for(kind, pos, split)
        return stats.design(units, self.disposition[idx] if len(idx) else [], kind=kind)

    def design_by_location(self) -> stats.Design:
        """Every location its own unit (the fallback where the kind's units are too few)."""
        return stats.design(np.arange(len(self.keys)), kind="location")


def unit_kind(kind: str, positions_m: np.ndarray) -> str:
    """The resampling unit kind for a split kind: its own where :mod:`opencsi.core.stats` knows it,
    spatial tiles for any other (a plug-in split protocol), every location its own unit only where
    positions are missing."""
    if not np.isfinite(np.asarray(positions_m, dtype=np.float64)).all():
        return "location"
    return kind if kind in stats.UNIT_NAMES else "tile"


def pooled(runs: list[dict[str, Any]], key: str = "error_m") -> Pooled:
    """Seed-averaged per-location errors of one method's runs (see :class:`Pooled`)."""
    acc: dict[tuple[str, int], list[float]] = defaultdict(list)
    pos: dict[tuple[str, int], Any] = {}
    pred: dict[tuple[str, int], list[Any]] = defaultdict(list)
    disp: dict[str, int] = {}
    for r in runs:
        t = r["test"]
        true = t.get("true_m") or [None] * len(t["location_id"])
        pm = t.get("pred_mean_m") or [None] * len(t["location_id"])
        disp[r["split"]] = int(r.get("disposition") or 0)
        for lid, e, tr, p in zip(t["location_id"], t[key], true, pm, strict=True):
            k = (r["split"], int(lid))
            acc[k].append(float(e))
            pos[k] = tr
            if p is not None:
                pred[k].append(p)
    keys = sorted(acc)
    nan2 = [float("nan")] * 2
    return Pooled(
        keys,
        np.array([np.mean(acc[k]) for k in keys], dtype=np.float64),
        np.array([pos[k] if pos[k] is not None else nan2 for k in keys], dtype=np.float64).reshape(-1, 2),
        np.array([np.mean(pred[k], axis=0) if pred[k] else nan2 for k in keys], dtype=np.float64).reshape(
            -1, 2
        ),
        np.array([disp[k[0]] for k in keys], dtype=np.int64),
        str(runs[0].get("experiment", "location")) if runs else "location",
    )


def honest_paired(
    a: Pooled, b: Pooled, rng: np.random.Generator | int = 0, n_boot: int = N_BOOT
) -> dict[str, Any]:
    """:func:`opencsi.core.stats.paired` of ``a`` against ``b`` on the locations both hold, over the
    split kind's units where there are enough of them, else over locations (``interval_unit`` says which,
    ``n_units`` how many of the kind's units there were)."""
    common = sorted(set(a.keys) & set(b.keys))
    d = a.design(common)
    use = d if d.enough else stats.design(np.arange(len(common)), kind="location")
    c = stats.paired(a.take(common), b.take(common), use, rng, n_boot)
    c["interval_unit"] = stats.unit_name(use.kind, 1)
    c["n_units"] = d.n_units
    c["unit"] = stats.unit_name(d.kind, 1)
    return c


def _rms_spread_m(p: np.ndarray) -> float:
    p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
    if len(p) == 0:
        return float("nan")
    return float(np.sqrt(((p - p.mean(0)) ** 2).sum(1).mean()))


def spread_ratio(result: dict[str, Any]) -> tuple[float, float, float]:
    """``(pred_spread_m, true_spread_m, ratio)`` of one run's per-location mean predictions."""
    ps = _rms_spread_m(result["test"]["pred_mean_m"])
    ts = _rms_spread_m(result["test"]["true_m"])
    return ps, ts, ps / ts if ts > 0 else float("nan")


def _loss_ok(history: dict[str, Any]) -> bool | None:
    v, c = history.get("best_val_loss"), history.get("centroid_val_loss")
    if v is None or c is None or not (np.isfinite(v) and np.isfinite(c)):
        return None
    return bool(v < c)


def _verdict(ci_high: float | None, ratio: float, loss_ok: bool | None) -> tuple[bool, list[str]]:
    why = []
    if ci_high is None or not np.isfinite(ci_high):
        why.append("no paired interval against the centroid")
    elif ci_high >= 0:
        why.append(f"not better than the centroid (paired interval reaches {100 * ci_high:+.1f} cm)")
    if not np.isfinite(ratio) or ratio < MIN_SPREAD_RATIO:
        why.append(f"predictions collapsed (spread {ratio:.2f} of the test positions')")
    if loss_ok is False:
        why.append("validation loss at the best epoch not below the centroid's")
    return not why, why


def vs_centroid(a: Pooled, centroid: Pooled) -> dict[str, Any]:
    """:func:`honest_paired` of a method against the centroid with its own fixed bootstrap seed
    (:data:`VERDICT_SEED`), so that the same errors get the same verdict whoever asks (``opencsi
    experiment``, the benchmark) and in whatever order."""
    return honest_paired(a, centroid, np.random.default_rng(VERDICT_SEED), N_BOOT)


def _run_evidence(r: dict[str, Any], key: str, ref: dict[str, Any] | None) -> dict[str, Any]:
    ps, ts, ratio = spread_ratio(r)
    h = r.get("history") or {}
    ev: dict[str, Any] = {
        "split": r["split"],
        "seed": r["seed"],
        "pred_spread_m": ps,
        "true_spread_m": ts,
        "spread_ratio": ratio,
        "best_epoch": h.get("best_epoch"),
        "epochs": h.get("epochs"),
        "train_loss_at_best": h.get("best_train_loss"),
        "val_loss_at_best": h.get("best_val_loss"),
        "centroid_val_loss": h.get("centroid_val_loss"),
        "restarts": len(h.get("restarts") or []),
    }
    ci = None
    if ref is not None:
        c = vs_centroid(pooled([r], key), pooled([ref]))
        ev["vs_centroid"] = {
            k: c[k] for k in ("diff_median_m", "ci_low_m", "ci_high_m", "n", "n_units", "interval_unit")
        }
        ci = c["ci_high_m"]
    ev["learned"], ev["why_not"] = _verdict(ci, ratio, _loss_ok(h) if h else None)
    return ev


def _seed_range_m(runs: list[dict[str, Any]], key: str) -> float:
    """Largest, over splits, of max - min of the run medians across seeds (0 with one seed)."""
    per: dict[str, list[float]] = defaultdict(list)
    for r in runs:
        per[r["split"]].append(float(np.median(r["test"][key])))
    return float(max((max(v) - min(v) for v in per.values()), default=0.0))


def judge_group(
    results: list[dict[str, Any]],
    group: dict[str, Any],
    variants,
    seed: int = 1,
) -> None:
    """Add ``learned``, ``verdict`` and ``seed_range_m`` to each row of ``group["methods"]`` and the seed
    warnings to ``group["warnings"]``, in place.

    Args:
        results: the group's task results (every method).
        group: :func:`opencsi.experiments.report.summarize_group`'s output for them.
        variants: ``method -> [(row name, error key), ...]`` as the summary names its rows.
    """
    by_method: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in results:
        by_method[r["method"]].append(r)
    ref_by_split = {r["split"]: r for r in by_method.get(REFERENCE, [])}
    rows = group["methods"]
    for m, runs in sorted(by_method.items()):
        for name, key in variants(m):
            row = rows.get(name)
            if row is None:
                continue
            row["seed_range_m"] = _seed_range_m(runs, key)
            if m == REFERENCE:
                row["learned"] = False
                row["verdict"] = {"why_not": ["the reference: it predicts the training centroid"], "runs": []}
                continue
            evs = [_run_evidence(r, key, ref_by_split.get(r["split"])) for r in runs]
            ratio = float(np.median([e["spread_ratio"] for e in evs]))
            c = group["comparisons"].get(f"{name} vs {REFERENCE}")
            loss_flags = [e for e in (_loss_ok(r.get("history") or {}) for r in runs) if e is not None]
            loss_ok = None if not loss_flags else bool(np.mean(loss_flags) >= 0.5)
            ok, why = _verdict(c["ci_high_m"] if c else None, ratio, loss_ok)
            n_ok = sum(e["learned"] for e in evs)
            if 2 * n_ok < len(evs):
                why.append(f"only {n_ok} of {len(evs)} runs learned")
            row["learned"] = ok and 2 * n_ok >= len(evs)
            row["verdict"] = {
                "spread_ratio": ratio,
                "vs_centroid": {
                    k: c.get(k)
                    for k in ("diff_median_m", "ci_low_m", "ci_high_m", "n_units", "interval_unit")
                }
                if c
                else None,
                "val_loss_below_centroid": loss_ok,
                "runs_learned": n_ok,
                "why_not": why,
                "runs": evs,
            }
    group["warnings"] = seed_warnings(group)


def seed_warnings(group: dict[str, Any]) -> list[str]:
    """A line for each pair of methods compared in the group (a method and its ``+avg`` variant count as
    one; pairs where neither learned are skipped) where a side's seeds disagree by more than the two
    differ."""
    rows, out, seen = group["methods"], [], set()
    for pair, c in sorted(group["comparisons"].items()):
        a, b = pair.split(" vs ")
        key = tuple(sorted((a.split("+")[0], b.split("+")[0])))
        if key[0] == key[1] or key in seen:
            continue  # a method and its averaged variant share their seeds
        if not (rows.get(a, {}).get("learned") or rows.get(b, {}).get("learned")):
            continue
        sa, sb = rows.get(a, {}).get("seed_range_m", 0.0), rows.get(b, {}).get("seed_range_m", 0.0)
        diff = abs(c["diff_median_m"])
        spread = max(sa, sb)
        if spread > diff and spread > 0:
            seen.add(key)
            who = a if sa >= sb else b
            out.append(
                f"{who}: its seeds disagree by {100 * spread:.1f} cm, more than {a} and {b} differ "
                f"({100 * diff:.1f} cm): their order is not settled; run more seeds"
            )
    return out


def learned_map(summary: dict[str, Any]) -> dict[str, bool]:
    """``row name -> learned`` of the summary's headline group (``ALL`` or the first)."""
    g = summary["groups"].get("ALL") or next(iter(summary["groups"].values()), {"methods": {}})
    return {k: bool(v.get("learned")) for k, v in g["methods"].items() if "learned" in v}
