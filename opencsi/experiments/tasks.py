"""One unit of a sweep: train and evaluate one method on one split with one seed.

A task is a JSON-serialisable dict and so is its result, so the local process pool and Ray run the same
function on the same input and give the same output (one torch thread per worker, seeded everything).
"""

from __future__ import annotations

import hashlib
import json
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

_CACHE: dict[str, Any] = {}


def method_source(spec: str) -> str | None:
    """A digest of the code a method spec runs, so that editing it gives its tasks a new id: for a file
    spec the SHA-256 of the file's content; for a module spec (``package.module:Name``, or an installed
    plugin's entry point) the module file's content and the distribution's version. ``None`` for a
    built-in (the project's code version is recorded in every result instead) and where the source
    cannot be found (loading the method then fails with its own message)."""
    import importlib.util
    from importlib.metadata import PackageNotFoundError, packages_distributions, version

    from opencsi.core import plugins

    if plugins.is_builtin("localizer", spec):
        return None
    target = plugins.target_of("localizer", spec)
    if not isinstance(target, str) or ":" not in target:
        return None
    left = target.rpartition(":")[0]
    if plugins.is_path_spec(target):
        path = Path(left)
        return "file:" + hashlib.sha256(path.read_bytes()).hexdigest()[:16] if path.is_file() else None
    try:
        found = importlib.util.find_spec(left)
    except (ImportError, ValueError):
        return None
    if found is None or not found.origin or not Path(found.origin).is_file():
        return None
    digest = hashlib.sha256(Path(found.origin).read_bytes()).hexdigest()[:16]
    top = left.split(".")[0]
    dists = packages_distributions().get(top) or [top]
    try:
        ver = version(dists[0])
    except PackageNotFoundError:
        ver = "?"
    return f"module:{digest}:{ver}"


def task_id(task: dict[str, Any]) -> str:
    """A stable id from what determines the result (not the code version, which is recorded). A method
    from a file or a module adds its source's digest (:func:`method_source`): editing the file re-runs
    its tasks, and only its tasks."""
    keys = (
        "experiment",
        "features_sha256",
        "split_hash",
        "method",
        "seed",
        "train",
        "snapshots_per_location",
    )
    ident = {k: task.get(k) for k in keys}
    # a plugin's spec and any parameters join the id; a built-in without parameters keeps its old id
    if task.get("method_spec", task["method"]) != task["method"]:
        ident["method_spec"] = task["method_spec"]
    if task.get("method_params"):
        ident["method_params"] = task["method_params"]
    if task.get("map"):
        ident["map"] = task["map"]
    src = task["method_source"] if "method_source" in task else method_source(task.get("method_spec") or "")
    if src:
        ident["method_source"] = src
    blob = json.dumps(ident, sort_keys=True)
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
    ``split_hash``, ``method`` (the name results go under), ``seed``, ``train`` (a TrainConfig as dict),
    ``snapshots_per_location`` (int or None), ``checkpoint_dir`` (str or None); optional ``method_spec``
    (the localizer spec, default ``method``; a file spec travels as a string and is loaded again in the
    worker), ``method_params`` (its constructor's parameters), ``budget_s`` (seconds for fit + predict),
    ``map`` (a benchmark's map name).
    """
    from opencsi import code_version
    from opencsi.experiments.splits import Split
    from opencsi.localization.metrics import location_errors, summarize
    from opencsi.localization.seam import Snapshots, make_localizer, run_localizer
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
    name = task["method"]
    loc = make_localizer(
        task.get("method_spec") or name,
        task.get("method_params"),
        seed=int(task["seed"]),
        train=cfg,
        name=name,
    )
    out = run_localizer(
        loc,
        name,
        Snapshots.of(fs, tr),
        Snapshots.of(fs, va),
        Snapshots.of(fs, te, labelled=False),
        budget_s=task.get("budget_s"),
    )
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
        "method": name,
        "method_spec": task.get("method_spec") or name,
        "map": task.get("map"),
        "seed": int(task["seed"]),
        "code_version": code_version(),
        "features": task["features"],
        "features_sha256": fs.sha256,
        "config": {
            "train": task["train"],
            "chosen": dict(getattr(loc, "chosen_", {}) or {}),
            "method_params": dict(task.get("method_params") or {}),
            "snapshots_per_location": task.get("snapshots_per_location"),
            "budget_s": task.get("budget_s"),
        },
        "fit_s": out.fit_s,
        "predict_s": out.predict_s,
        "n_rows": {"train": int(len(tr)), "val": int(len(va)), "test": int(len(te))},
        "n_locations": {
            "train": int(len(split.train)),
            "val": int(len(split.val)),
            "test": int(len(split.test)),
        },
        "history": dict(getattr(loc, "history_", {}) or {}),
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
    if want_ckpt and callable(getattr(loc, "checkpoint", None)):
        from opencsi.localization.train import save_checkpoint

        model, ck = loc.checkpoint()
        ck = dict(ck)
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
        save_checkpoint(path, model, ck)
        result["checkpoint"] = str(path)
    result["time_s"] = time.perf_counter() - t0
    return result


def run_task_safe(task: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_task`, with a failure returned as ``{"task_id", "method", "error", "traceback"}`` instead
    of raised, so one broken method does not stop a sweep (its caller writes no result file for it)."""
    try:
        return run_task(task)
    except Exception as exc:
        import traceback

        from opencsi.errors import OpenCSIError

        msg = (
            str(exc)
            if isinstance(exc, OpenCSIError)
            else f"method {task['method']!r}: {type(exc).__name__}: {exc}"
        )
        return {
            "task_id": task.get("task_id") or task_id(task),
            "method": task["method"],
            "error": msg,
            "traceback": traceback.format_exc(),
        }
