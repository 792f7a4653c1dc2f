"""Errors per test location and their aggregates (median / mean / p90 beside the no-information baseline,
reference.md §5). Intervals and paired comparisons are :mod:`opencsi.core.stats`'s: over the split's
independent units, not single locations or snapshots.
"""

from __future__ import annotations

import numpy as np


def location_errors(
    pred_m: np.ndarray, true_m: np.ndarray, row_location: np.ndarray
) -> dict[str, np.ndarray]:
    """Per-location errors from per-snapshot predictions.

    Args:
        pred_m: float ``[N, 2]`` predicted positions, metres.
        true_m: float ``[N, 2]`` true positions (constant per location), metres.
        row_location: int ``[N]`` location index of each row (0..L-1, every index present).
    Returns:
        ``mean_m`` ``[L]``: mean over the location's snapshots of the per-snapshot error (the paper's
        per-snapshot metric, grouped by location); ``median_m`` ``[L]``: their median; ``avg_pred_m``
        ``[L]``: error of the location's mean prediction (averaging over snapshots); ``pred_mean_m``
        ``[L, 2]`` the mean prediction; ``true_m`` ``[L, 2]``; ``snapshot_m`` ``[N]`` per-snapshot errors.
    """
    pred = np.asarray(pred_m, dtype=np.float64)
    true = np.asarray(true_m, dtype=np.float64)
    loc = np.asarray(row_location)
    n_loc = int(loc.max()) + 1 if loc.size else 0
    err = np.linalg.norm(pred - true, axis=1)
    counts = np.bincount(loc, minlength=n_loc).astype(np.float64)
    mean = np.bincount(loc, weights=err, minlength=n_loc) / counts
    pmean = np.stack([np.bincount(loc, weights=pred[:, j], minlength=n_loc) / counts for j in range(2)], 1)
    tmean = np.stack([np.bincount(loc, weights=true[:, j], minlength=n_loc) / counts for j in range(2)], 1)
    order = np.argsort(loc, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(counts).astype(np.int64)])
    e_sorted = err[order]
    med = np.array([np.median(e_sorted[bounds[i] : bounds[i + 1]]) for i in range(n_loc)])
    return {
        "mean_m": mean,
        "median_m": med,
        "avg_pred_m": np.linalg.norm(pmean - tmean, axis=1),
        "pred_mean_m": pmean,
        "true_m": tmean,
        "snapshot_m": err,
    }


def summarize(errors_m: np.ndarray) -> dict[str, float]:
    """``median_m``, ``mean_m``, ``p90_m``, ``n`` of an error sample (metres)."""
    e = np.asarray(errors_m, dtype=np.float64)
    if e.size == 0:
        return {"median_m": float("nan"), "mean_m": float("nan"), "p90_m": float("nan"), "n": 0}
    return {
        "median_m": float(np.median(e)),
        "mean_m": float(e.mean()),
        "p90_m": float(np.percentile(e, 90)),
        "n": int(e.size),
    }
