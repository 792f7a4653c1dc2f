"""One unit of a sweep: train and evaluate one method on one split with one seed.

A task is a JSON-serialisable dict and so is its result, so the local process pool and Ray run the same
function on the same input and give the same output (one torch thread per worker, seeded everything).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

_CACHE: dict[str, Any] = {}


def task_id(task: dict[str, Any]) -> str:
    """A stable id from what determines the result (not the code version, which is recorded)."""
    keys = (
        "experiment",
        "features_sha256",
        "split_hash",
        "method",
        "seed",
        "train",
        "snapshots_per_location",
    )
    blob = json.dumps({k: task.get(k) for k in keys}, sort_keys=True)
    return (
        f"{task['split_name']}__{task['method']}__s{task['seed']}__"
        + hashlib.sha256(blob.encode()).hexdigest()[:10]
    )


def _feature_set(path: str, sha: str):
    key = f"{path}:{sha}"
    if key not in _CACHE:
        from opencsi.localization.data import load_features

        _CACHE.clear()
        fs = load_features(path)
        if sha and fs.sha256 != sha:
            from opencsi.errors import FormatError

            raise FormatError(
                f"{path}: content changed since the sweep began (sha256 {fs.sha256[:12]}, "
                f"expected {sha[:12]}); start the sweep again"
            )
        _CACHE[key] = fs
    return _CACHE[key]


def subsample_rows(location_id: np.ndarray, snapshot_id: np.ndarray, per_location: int | None) -> np.ndarray:
    """Rows to keep: per location, ``per_location`` snapshots evenly spaced over its recording (all when
    ``None`` or when it has fewer). Returns sorted int64 row indices."""
    n = len(location_id)
    if per_location is None:
        return np.arange(n, dtype=np.int64)
    order = np.lexsort((snapshot_id, location_id))
    loc_sorted = location_id[order]
    starts = np.flatnonzero(np.concatenate([[True], loc_sorted[1:] != loc_sorted[:-1]]))
    counts = np.diff(np.concatenate([starts, [n]]))
    keep = []
    for s, c in zip(starts, counts, strict=True):
        if c <= per_location:
            keep.append(order[s : s + c])
        else:
            pick = np.round(np.linspace(0, c - 1, per_location)).astype(np.int64)
            keep.append(order[s + pick])
    return np.sort(np.concatenate(keep)) if keep else np.zeros(0, np.int64)


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task; returns the result dict (per-test-location errors, history, provenance).

    Task keys: ``experiment``, ``features`` (path), ``features_sha256``, ``split_path``, ``split_name``,
    ``split_hash``, ``method``, ``seed``, ``train`` (a TrainConfig as dict), ``snapshots_per_location``
    (int or None), ``checkpoint_dir`` (str or None).
    """
    from opencsi import code_version
    from opencsi.experiments.splits import Split
    from opencsi.localization.methods import run_method
    from opencsi.localization.metrics import location_errors, summarize
    from opencsi.localization.train import TrainConfig

    t0 = time.perf_counter()
    fs = _feature_set(task["features"], task.get("features_sha256", ""))
    split = Split.load(task["split_path"])
    if split.hash != task["split_hash"]:
        raise ValueError(
            f"{task['split_path']}: split hash {split.hash} differs from the task's {task['split_hash']}"
        )
    keep = subsample_rows(fs.location_id, fs.snapshot_id, task.get("snapshots_per_location"))
    loc_kept = fs.location_id[keep]
    tr, va, te = (keep[np.isin(loc_kept, ids)] for ids in (split.train, split.val, split.test))
    cfg = TrainConfig(**task["train"])
    want_ckpt = bool(task.get("checkpoint_dir"))
    out = run_method(task["method"], fs, tr, va, te, int(task["seed"]), cfg, keep_model=want_ckpt)
    test_ids, row_loc = np.unique(fs.location_id[te], return_inverse=True)
    le = location_errors(out.pred_m, fs.position_m[te], row_loc.ravel())
    tid = task.get("task_id") or task_id(task)
    result: dict[str, Any] = {
        "task_id": tid,
        "experiment": task["experiment"],
        "split": split.name,
        "group": split.group,
        "disposition": split.disposition,
        "split_hash": split.hash,
        "method": task["method"],
        "seed": int(task["seed"]),
        "code_version": code_version(),
        "features": task["features"],
        "features_sha256": fs.sha256,
        "config": {
            "train": task["train"],
            "chosen": out.chosen,
            "snapshots_per_location": task.get("snapshots_per_location"),
        },
        "n_rows": {"train": int(len(tr)), "val": int(len(va)), "test": int(len(te))},
        "n_locations": {
            "train": int(len(split.train)),
            "val": int(len(split.val)),
            "test": int(len(split.test)),
        },
        "history": out.history,
        "test": {
            "location_id": test_ids.tolist(),
            "true_m": le["true_m"].tolist(),
            "pred_mean_m": le["pred_mean_m"].tolist(),
            "error_m": le["mean_m"].tolist(),
            "error_median_m": le["median_m"].tolist(),
            "error_avg_m": le["avg_pred_m"].tolist(),
        },
        "snapshot_errors": summarize(le["snapshot_m"]),
    }
    if want_ckpt and out.model is not None:
        from opencsi.localization.train import save_checkpoint

        ck = dict(out.checkpoint_config or {})
        ck.update(
            {
                "split": split.name,
                "split_hash": split.hash,
                "code_version": code_version(),
                "features_sha256": fs.sha256,
                "experiment": task["experiment"],
            }
        )
        path = Path(task["checkpoint_dir"]) / f"{tid}.pt"
        save_checkpoint(path, out.model, ck)
        result["checkpoint"] = str(path)
    result["time_s"] = time.perf_counter() - t0
    return result


def init_worker() -> None:
    """Process-pool initializer: one torch thread per worker (the pool supplies the parallelism)."""
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass
