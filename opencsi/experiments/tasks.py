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

from opencsi.core.sandbox import PluginFailure, limit_for, plugin_starts, run_isolated
from opencsi.experiments.isolation import PLUGIN_PRELOAD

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

    from opencsi.parts import plugins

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
    train = ident.get("train")
    if isinstance(train, dict) and train.get("precision", "fp32") == "fp32":
        # fp32, the default: ids made before the precision was a setting stay what they were
        ident["train"] = {k: v for k, v in train.items() if k != "precision"}
    # a plugin's spec and any parameters join the id; a built-in without parameters keeps its old id
    if task.get("method_spec", task["method"]) != task["method"]:
        ident["method_spec"] = task["method_spec"]
    if task.get("method_params"):
        ident["method_params"] = task["method_params"]
    if task.get("map"):
        ident["map"] = task["map"]
    if task.get("trained_with"):
        ident["trained_with"] = task["trained_with"]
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


def _task_rows(task: dict[str, Any]):
    """The task's feature set (cached per process), split and train / validation / test rows."""
    from opencsi.experiments.splits import Split

    fs = _feature_set(task["features"], task.get("features_sha256", ""))
    split = Split.load(task["split_path"])
    if split.hash != task["split_hash"]:
        raise ValueError(
            f"{task['split_path']}: split hash {split.hash} differs from the task's {task['split_hash']}"
        )
    keep = subsample_rows(fs.location_id, fs.snapshot_id, task.get("snapshots_per_location"))
    loc_kept = fs.location_id[keep]
    tr, va, te = (keep[np.isin(loc_kept, ids)] for ids in (split.train, split.val, split.test))
    return fs, split, tr, va, te


def _make(task: dict[str, Any]):
    from opencsi.localization.train import TrainConfig
    from opencsi.registry import make_localizer

    return make_localizer(
        task.get("method_spec") or task["method"],
        task.get("method_params"),
        seed=int(task["seed"]),
        train=TrainConfig(**task["train"]),
        name=task["method"],
    )


def _result(task, fs, split, tr, va, te, loc, pred_m, fit_s: float, predict_s: float) -> dict[str, Any]:
    """A task's result dict (and its checkpoint, when the task asks for one)."""
    from opencsi import code_version
    from opencsi.localization.metrics import location_errors, summarize

    name = task["method"]
    test_ids, row_loc = np.unique(fs.location_id[te], return_inverse=True)
    le = location_errors(pred_m, fs.position_m[te], row_loc.ravel())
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
        "fit_s": fit_s,
        "predict_s": predict_s,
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
    if task.get("checkpoint_dir") and callable(getattr(loc, "checkpoint", None)):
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
    return result


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task; returns the result dict (per-test-location errors, history, provenance).

    Task keys: ``experiment``, ``features`` (path), ``features_sha256``, ``split_path``, ``split_name``,
    ``split_hash``, ``method`` (the name results go under), ``seed``, ``train`` (a TrainConfig as dict),
    ``snapshots_per_location`` (int or None), ``checkpoint_dir`` (str or None); optional ``method_spec``
    (the localizer spec, default ``method``; a file spec travels as a string and is loaded again in the
    worker), ``method_params`` (its constructor's parameters), ``budget_s`` (seconds for fit + predict),
    ``map`` (a benchmark's map name).
    """
    from opencsi.localization.seam import Snapshots, run_localizer

    t0 = time.perf_counter()
    fs, split, tr, va, te = _task_rows(task)
    loc = _make(task)
    plugin_starts()  # in a plug-in's worker its time limit starts here (opencsi.core.sandbox)
    out = run_localizer(
        loc,
        task["method"],
        Snapshots.of(fs, tr),
        Snapshots.of(fs, va),
        Snapshots.of(fs, te, labelled=False),
        budget_s=task.get("budget_s"),
    )
    result = _result(task, fs, split, tr, va, te, loc, out.pred_m, out.fit_s, out.predict_s)
    result["time_s"] = time.perf_counter() - t0
    return result


# ----------------------------------------------------------------------------- seeds trained as one

#: most members one batched training holds on a GPU (memory: the paper CNN's weights, gradients, Adam
#: moments and best weights are ~34 MB a member; activations at batch 512 ~16 MB a member)
MAX_GROUP = 30
#: most members of a group on CPU. There a step computes one member at a time and the per-model rate is
#: the same at K = 1 ... 30 within the machine's noise (tests/benchmarks/bench_ensemble.py: coarse group
#: 646 / 700 / 689 / 689 samples per CPU second at K = 1 / 5 / 10 / 30), so smaller groups cost nothing
#: and keep the workers evenly loaded at a sweep's end and the work an interruption loses (a group's
#: results are saved when it finishes) to a few models
CPU_MAX_GROUP = 5
#: what members of a batched group may differ by
_MEMBER_KEYS = ("seed", "task_id")


def group_key(task: dict[str, Any]) -> str | None:
    """Tasks with the same key differ only by seed and train as one batched program (:func:`run_group`);
    ``None`` for a task that trains alone: one with a time budget (its budget is its own) or whose method
    cannot join a group (:func:`opencsi.localization.methods.groupable_class`: the built-in networks can, a
    plugin or ``knn-cnn`` trains task by task, spread over the workers as before)."""
    if task.get("budget_s") is not None:
        return None
    from opencsi.localization.methods import groupable_class
    from opencsi.parts import plugins

    try:
        cls = plugins.load_class("localizer", task.get("method_spec") or task["method"])
    except Exception:
        return None  # the worker reports it, naming the method
    if not groupable_class(cls):
        return None
    return json.dumps({k: v for k, v in task.items() if k not in _MEMBER_KEYS}, sort_keys=True, default=str)


def group_tasks(tasks: list[dict[str, Any]], max_size: int | None = None) -> list[list[dict[str, Any]]]:
    """Tasks gathered into groups of one :func:`group_key` (at most ``max_size`` each; default
    :data:`MAX_GROUP` for tasks that train on a GPU, :data:`CPU_MAX_GROUP` on CPU), in the order of each
    group's first task; a task without a key is a group of its own."""
    groups: list[list[dict[str, Any]]] = []
    open_: dict[str, list[dict[str, Any]]] = {}
    for t in tasks:
        key = group_key(t)
        g = open_.get(key) if key is not None else None
        limit = max_size
        if limit is None:
            limit = MAX_GROUP if (t.get("train") or {}).get("device") == "cuda" else CPU_MAX_GROUP
        if g is None or len(g) >= limit:
            g = []
            groups.append(g)
            if key is not None:
                open_[key] = g
        g.append(t)
    return groups


def pin_groups(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Record in each task of a GPU group the seeds it trains with (``trained_with``) and re-derive its
    id, in place. In the CPU layout a member computes what it computes alone (its result is its lone
    run's, digit for digit), so its id needs no group; on a GPU a step computes every member at once and
    a member's sums may depend on the group, so there the id names the group it was trained in and a
    rerun of the id trains that same group (:func:`tasks_to_run`). Returns ``tasks``."""
    for g in group_tasks(tasks):
        if len(g) < 2 or (g[0].get("train") or {}).get("device") != "cuda":
            continue
        seeds = [int(t["seed"]) for t in g]
        for t in g:
            t["trained_with"] = seeds
            t["task_id"] = task_id(t)
    return tasks


def tasks_to_run(tasks: list[dict[str, Any]], done: set[str]) -> list[dict[str, Any]]:
    """The tasks whose id is not in ``done``, and every member of a pinned group (:func:`pin_groups`)
    with a member not done: such a group trains again whole, as its ids say."""
    open_groups = {group_key(t) for t in tasks if t.get("trained_with") and t["task_id"] not in done}
    return [
        t
        for t in tasks
        if t["task_id"] not in done or (t.get("trained_with") and group_key(t) in open_groups)
    ]


def run_group(group: dict[str, Any]) -> dict[str, Any]:
    """Run the tasks of ``group["tasks"]`` (one :func:`group_key`): networks of one kind
    (:func:`opencsi.localization.methods.group_key`) as one batched training
    (:func:`~opencsi.localization.methods.fit_networks`), the data loaded and z-scored once; any other
    method task by task. Returns ``{"results": [...]}``, one result per task in order, each as
    :func:`run_task` gives it alone, plus ``batched``: the group's size and its fit and predict seconds
    (``fit_s`` and ``predict_s`` are the group's shares per member)."""
    from opencsi.localization import methods as M
    from opencsi.localization.seam import LocalizerError, Snapshots, check_predictions

    tasks = group["tasks"]
    t0 = time.perf_counter()
    locs = [_make(t) for t in tasks]
    keys = {M.group_key(loc) for loc in locs}
    if len(tasks) == 1 or len(keys) != 1 or None in keys:
        return {"results": [run_task_safe(t) for t in tasks]}
    fs, split, tr, va, te = _task_rows(tasks[0])
    name = tasks[0]["method"]
    try:
        t1 = time.perf_counter()
        M.fit_networks(locs, Snapshots.of(fs, tr), Snapshots.of(fs, va))
        t2 = time.perf_counter()
        preds = M.predict_networks(locs, Snapshots.of(fs, te, labelled=False))
        t3 = time.perf_counter()
    except Exception as exc:
        raise LocalizerError(f"method {name!r}: batched training raised {type(exc).__name__}: {exc}") from exc
    k = len(tasks)
    out = []
    for t, loc, p in zip(tasks, locs, preds, strict=True):
        r = _result(
            t, fs, split, tr, va, te, loc, check_predictions(name, p, len(te)), (t2 - t1) / k, (t3 - t2) / k
        )
        r["batched"] = {"members": k, "group_fit_s": t2 - t1, "group_predict_s": t3 - t2}
        out.append(r)
    wall = time.perf_counter() - t0
    for r in out:
        r["time_s"] = wall / k
    return {"results": out}


def run_group_safe(group: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_group`, with a failure returned per task as :func:`run_task_safe` returns it."""
    try:
        return run_group(group)
    except Exception as exc:
        return {"results": [_failure(t, exc) for t in group["tasks"]]}


def sweep_tasks(
    tasks: list[dict[str, Any]],
    *,
    batch_seeds: bool = True,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    on_result=None,
) -> list[dict[str, Any]]:
    """Run tasks on the sweep executors (:func:`opencsi.core.executors.run_sweep`); with ``batch_seeds``
    the tasks that differ only by seed go as one group (:func:`group_tasks`, :func:`run_group`) to one
    worker. ``on_result(task, result)`` is called per task; the results come back in task order."""
    from opencsi.core.executors import run_sweep

    if not batch_seeds:
        return run_sweep(
            tasks,
            executor=executor,
            workers=workers,
            address=address,
            on_result=on_result,
            fn=run_task_safe,
            on_crash=_worker_died,
        )
    groups = [{"tasks": g} for g in group_tasks(list(tasks))]

    def each(group: dict[str, Any], res: dict[str, Any]) -> None:
        if on_result:
            for t, r in zip(group["tasks"], res["results"], strict=True):
                on_result(t, r)

    done = run_sweep(
        groups,
        executor=executor,
        workers=workers,
        address=address,
        on_result=each,
        fn=run_group_safe,
        on_crash=lambda g, exc: {"results": [_worker_died(t, exc) for t in g["tasks"]]},
    )
    by_id = {}
    for g, res in zip(groups, done, strict=True):
        for t, r in zip(g["tasks"], res["results"], strict=True):
            by_id[id(t)] = r
    return [by_id[id(t)] for t in tasks]


def _worker_died(task: dict[str, Any], exc: BaseException) -> dict[str, Any]:
    """The failure of a task whose worker died under it (the executor's error, not the method's)."""
    from opencsi.errors import OpenCSIError

    why = OpenCSIError(
        f"method {task['method']!r}: its worker process died ({type(exc).__name__}: {exc}); run again to "
        "retry the tasks without a result"
    )
    return {**_failure(task, why), "traceback": ""}


def _failure(task: dict[str, Any], exc: BaseException | None = None) -> dict[str, Any]:
    """A task's failure as a result: ``{"task_id", "method", "error", "traceback"}``."""
    import sys
    import traceback

    from opencsi.errors import OpenCSIError

    exc = exc or sys.exc_info()[1]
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


def _run_task_caught(task: dict[str, Any]) -> dict[str, Any]:
    try:
        return run_task(task)
    except Exception as exc:
        return _failure(task, exc)


def is_plugin_task(task: dict[str, Any]) -> bool:
    """Whether the task's method is a user's plug-in (a file, a module or an entry point), not a built-in."""
    from opencsi.parts import plugins

    return not plugins.is_builtin("localizer", task.get("method_spec") or task["method"])


def run_task_safe(task: dict[str, Any]) -> dict[str, Any]:
    """:func:`run_task`, with a failure returned as ``{"task_id", "method", "error", "traceback"}`` instead
    of raised, so one broken method does not stop a sweep (its caller writes no result file for it). A
    plug-in's task runs in its own worker (:func:`opencsi.core.sandbox.run_isolated`, limit
    ``budget_s`` plus a grace, or the default): its exit, crash or hang is its failure, named with its
    spec, and the sweep goes on."""
    if not is_plugin_task(task):
        return _run_task_caught(task)
    spec = task.get("method_spec") or task["method"]
    label = f"localizer plug-in {task['method']!r} ({spec})"
    try:
        limit_s = limit_for(task.get("budget_s"))
        return run_isolated(_run_task_caught, task, label=label, limit_s=limit_s, preload=PLUGIN_PRELOAD)
    except PluginFailure as exc:
        return _failure(task, exc)
