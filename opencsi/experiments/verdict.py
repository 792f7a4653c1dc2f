"""A cell's results as the statistics layer's input: per-seed errors on common test locations, the
design (positions, lines, dispositions, seeds) and the conditions besides the test that keep a method
from "learned".

The verdict itself, its Holm correction, the ranks and every warning live in :mod:`opencsi.core.stats`
(:func:`~opencsi.core.stats.judge_cells`): a method *learned* when it is better than the centroid beyond
doubt (the permutation test of the median difference on units, Holm-corrected over every method and cell
it is claimed for, and the hierarchical interval below zero) and none of these conditions holds:

1. **Its predictions collapsed**: the RMS distance of its per-location mean predictions from their mean
   is below :data:`MIN_SPREAD_RATIO` of the same spread of the true test positions (the median over its
   runs). A network that collapsed onto the centre (as the paper's random-input baseline does) predicts
   with a ratio near zero.
2. **For networks, validation disagrees**: in most of its runs the validation loss at the restored epoch
   is not below the loss of predicting the training centroid on the same validation targets.
"""

from __future__ import annotations

import functools
from collections import defaultdict
from dataclasses import dataclass
from typing import Any

import numpy as np

from opencsi.core import stats

#: smallest ratio of prediction spread to test-position spread that counts as "not collapsed" (a project
#: choice: the random-input baseline gives ~0.05 on the twin maps, methods that learned 0.7-1.0)
MIN_SPREAD_RATIO = 0.25
REFERENCE = "centroid"


@dataclass(frozen=True)
class Pooled:
    """A method's seed-averaged error per test location, pooled over the splits of a group or cell.

    Attributes:
        keys: ``(split name, location id)`` per location, sorted.
        error_m: ``[L]`` the error averaged over the seeds, metres.
        true_m: ``[L, 2]`` true positions (NaN where a result does not carry them), metres.
        disposition: ``[L]`` the disposition of each location's split.
        kind: the split kind (the results' ``experiment``).
        per_seed_m: ``[S, L]`` each seed's error (a seed missing at a location: the mean of the others).
        seeds: the seeds, in the order of ``per_seed_m``'s rows.
    """

    keys: list[tuple[str, int]]
    error_m: np.ndarray
    true_m: np.ndarray
    disposition: np.ndarray
    kind: str
    per_seed_m: np.ndarray
    seeds: list[int]

    def take(self, keys: list[tuple[str, int]]) -> np.ndarray:
        """``[S, len(keys)]`` the per-seed errors at ``keys`` (each must be in :attr:`keys`)."""
        at = {k: i for i, k in enumerate(self.keys)}
        return self.per_seed_m[:, [at[k] for k in keys]]


def unit_kind(kind: str, positions_m: np.ndarray) -> str:
    """The resampling kind for a split kind: its own where its unit is fixed by the split, spatial blocks
    for any other (a plug-in split protocol too), every location its own unit only where positions are
    missing."""
    if not np.isfinite(np.asarray(positions_m, dtype=np.float64)).all():
        return "location"
    return kind if kind in stats.FIXED_KINDS else "tile"


def pooled(runs: list[dict[str, Any]], key: str = "error_m") -> Pooled:
    """Per-seed and seed-averaged per-location errors of one method's runs (see :class:`Pooled`)."""
    acc: dict[tuple[str, int], dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    pos: dict[tuple[str, int], Any] = {}
    disp: dict[str, int] = {}
    for r in runs:
        t = r["test"]
        true = t.get("true_m") or [None] * len(t["location_id"])
        disp[r["split"]] = int(r.get("disposition") or 0)
        for lid, e, tr in zip(t["location_id"], t[key], true, strict=True):
            k = (r["split"], int(lid))
            acc[k][int(r["seed"])].append(float(e))  # two runs of one seed: their mean
            pos[k] = tr
    keys = sorted(acc)
    seeds = sorted({s for v in acc.values() for s in v})
    per = np.array([[np.mean(acc[k][s]) if s in acc[k] else np.nan for k in keys] for s in seeds]).reshape(
        len(seeds), len(keys)
    )
    fill = np.nanmean(per, axis=0) if per.size else np.zeros(0)
    per = np.where(np.isfinite(per), per, fill[None, :])
    nan2 = [float("nan")] * 2
    return Pooled(
        keys,
        per.mean(0) if len(seeds) else np.zeros(0),
        np.array([pos[k] if pos[k] is not None else nan2 for k in keys], dtype=np.float64).reshape(-1, 2),
        np.array([disp[k[0]] for k in keys], dtype=np.int64),
        str(runs[0].get("experiment", "location")) if runs else "location",
        per,
        seeds,
    )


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


def conditions(runs: list[dict[str, Any]]) -> tuple[list[str], dict[str, Any]]:
    """The reasons besides the test that keep a method from "learned" (see the module docstring), and
    the evidence (``spread_ratio``, ``val_loss_below_centroid``)."""
    ratios = [spread_ratio(r)[2] for r in runs if r["test"].get("pred_mean_m") and r["test"].get("true_m")]
    ratio = float(np.median(ratios)) if ratios else float("nan")
    flags = [f for f in (_loss_ok(r.get("history") or {}) for r in runs) if f is not None]
    loss_ok = None if not flags else bool(np.mean(flags) >= 0.5)
    why = []
    if ratios and not (np.isfinite(ratio) and ratio >= MIN_SPREAD_RATIO):
        why.append(f"predictions collapsed (spread {ratio:.2f} of the test positions')")
    if loss_ok is False:
        why.append("validation loss at the best epoch not below the centroid's")
    return why, {"spread_ratio": ratio, "val_loss_below_centroid": loss_ok}


@functools.lru_cache(maxsize=256)
def _seeded(spec: str) -> bool:
    from opencsi.localization.seam import is_deterministic  # loads the localizer (torch for networks)

    try:
        return not is_deterministic(spec)
    except Exception:  # a plug-in that no longer loads: its seeds count as training draws
        return True


def seeded(runs: list[dict[str, Any]]) -> bool:
    """Whether a method's result depends on its seed (a training draw): not for the centroid or a
    localizer that says it is deterministic."""
    if not runs or runs[0]["method"] == REFERENCE:
        return False
    spec = runs[0].get("method_spec") or runs[0]["method"]
    return _seeded(str(spec))


def cell_data(
    runs_by_method: dict[str, list[dict[str, Any]]],
    key: tuple[str, ...],
    key_err: dict[str, str] | None = None,
) -> tuple[stats.CellData, dict[str, Pooled], dict[str, dict[str, Any]]]:
    """The :class:`~opencsi.core.stats.CellData` of one cell's runs on the locations every method holds,
    the pools and each method's evidence. ``key_err``: ``row name -> error key`` where a row is not the
    plain ``error_m`` (the experiment's ``+avg`` rows; default every method on ``error_m``)."""
    key_err = key_err or {m: "error_m" for m in runs_by_method}
    pools = {name: pooled(runs_by_method[name.split("+")[0]], k) for name, k in key_err.items()}
    common = sorted(set.intersection(*(set(p.keys) for p in pools.values()))) if pools else []
    anchor = next(iter(pools.values()))
    at = {k: i for i, k in enumerate(anchor.keys)}
    idx = np.array([at[k] for k in common], dtype=np.int64)
    pos = anchor.true_m[idx] if len(idx) else np.zeros((0, 2))
    why, evidence = {}, {}
    for name in pools:
        why[name], evidence[name] = conditions(runs_by_method[name.split("+")[0]])
    data = stats.CellData(
        key=key,
        kind=unit_kind(anchor.kind, pos),
        errors_m={n: p.take(common) for n, p in pools.items()},
        positions_m=np.nan_to_num(pos),
        region=np.array([k[0] for k in common], dtype=str),
        disposition=anchor.disposition[idx] if len(idx) else np.zeros(0, dtype=np.int64),
        seeded={n: seeded(runs_by_method[n.split("+")[0]]) for n in pools},
        reference=REFERENCE if REFERENCE in pools else None,
        why_not=why,
        seeds={n: p.seeds for n, p in pools.items()},
    )
    return data, pools, evidence


def learned_map(summary: dict[str, Any]) -> dict[str, bool]:
    """``row name -> learned`` of the summary's headline group (``ALL`` or the first)."""
    g = summary["groups"].get("ALL") or next(iter(summary["groups"].values()), {"methods": {}})
    return {k: bool(v.get("learned")) for k, v in g["methods"].items() if "learned" in v}
