"""Sweeps: tasks, executors (process pool and Ray give the same results), aggregation and reports."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.core.executors import run_local, run_sweep
from opencsi.experiments import splits as S
from opencsi.experiments.report import summarize_experiment, write_markdown
from opencsi.experiments.runner import SCALES, plan_splits
from opencsi.experiments.tasks import run_task, subsample_rows, task_id
from opencsi.localization.data import load_features, save_features
from opencsi.localization.synthetic import synthetic_feature_set


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    path = save_features(
        d / "features.h5", synthetic_feature_set(n_lines=3, n_points=40, snapshots=3, seed=2)
    )
    fs = load_features(path)
    sp = S.random_tp(fs.locations(), 0, sha=fs.sha256)
    sp_path = sp.save(d / "splits")
    tasks = []
    for method in ("knn", "paper-cnn"):
        t = {
            "experiment": "random-tp",
            "features": str(path),
            "features_sha256": fs.sha256,
            "split_path": str(sp_path),
            "split_name": sp.name,
            "split_hash": sp.hash,
            "method": method,
            "seed": 0,
            "train": {
                "lr": 1e-2,
                "weight_decay": 1e-3,
                "batch_size": 64,
                "max_epochs": 2,
                "patience": 2,
                "random_inputs": False,
                "device": "cpu",
            },
            "snapshots_per_location": 2,
            "checkpoint_dir": None,
        }
        t["task_id"] = task_id(t)
        tasks.append(t)
    return {"dir": d, "path": path, "fs": fs, "split": sp, "tasks": tasks}


def _strip(r):
    return {k: v for k, v in r.items() if k not in ("time_s", "fit_s", "predict_s")}


def test_subsampling_keeps_evenly_spaced_snapshots_of_every_location():
    loc = np.repeat([5, 7], 10)
    snap = np.tile(np.arange(10), 2)
    rows = subsample_rows(loc, snap, 3)
    assert np.array_equal(snap[rows], [0, 4, 9, 0, 4, 9]) and np.array_equal(loc[rows], [5, 5, 5, 7, 7, 7])
    assert len(subsample_rows(loc, snap, None)) == 20


def test_a_task_result_names_its_split_seed_config_and_code_version(tiny):
    r = run_task(tiny["tasks"][0])
    assert r["split_hash"] == tiny["split"].hash and r["seed"] == 0 and r["code_version"]
    assert r["features_sha256"] == tiny["fs"].sha256 and r["config"]["snapshots_per_location"] == 2
    assert r["test"]["location_id"] == tiny["split"].test.tolist()
    assert len(r["test"]["error_m"]) == len(tiny["split"].test)
    assert r["n_rows"]["test"] == 2 * len(tiny["split"].test)


def test_a_task_refuses_a_split_whose_hash_changed(tiny):
    t = dict(tiny["tasks"][0], split_hash="0" * 16)
    with pytest.raises(ValueError, match="differs"):
        run_task(t)


def test_the_same_task_twice_gives_the_same_result(tiny):
    a, b = run_task(tiny["tasks"][1]), run_task(tiny["tasks"][1])
    assert _strip(a) == _strip(b)


@pytest.mark.slow
def test_the_local_pool_runs_a_two_task_sweep_in_task_order(tiny):
    seen = []
    res = run_local(tiny["tasks"], workers=2, on_result=lambda t, r: seen.append(t["task_id"]), fn=run_task)
    assert [r["method"] for r in res] == ["knn", "paper-cnn"] and sorted(seen) == sorted(
        t["task_id"] for t in tiny["tasks"]
    )


@pytest.mark.slow
def test_a_two_task_sweep_on_local_ray_matches_the_process_pool(tiny):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'opencsi-twin[distributed]')")
    local = run_sweep(tiny["tasks"], executor="local", workers=2, fn=run_task)
    ray_res = run_sweep(tiny["tasks"], executor="ray", workers=2, fn=run_task)
    assert [_strip(r) for r in ray_res] == [_strip(r) for r in local]


def test_an_unknown_executor_is_an_error(tiny):
    with pytest.raises(ValueError, match="unknown executor"):
        run_sweep(tiny["tasks"], executor="slurm", fn=run_task)


def test_every_experiment_plans_splits_on_a_small_map(tiny):
    locs = tiny["fs"].locations()
    for exp in ("random-tp", "holes", "spacing", "line-out", "buffer"):
        planned = plan_splits(exp, locs, SCALES["smoke"])
        assert planned, exp
        assert len({p.split.hash for p in planned}) == len(planned)
    lrs = [p.lr for p in plan_splits("holes", locs, SCALES["paper"])]
    assert lrs == [1e-3, 1e-5, 1e-2]  # the paper's per-hole learning rates


def _fake_result(method, split, errs, avg=None, group="all"):
    true = [[(i % 20) * 0.15, (i // 20) * 0.3] for i in range(len(errs))]  # 10 lines of 3 m
    return {
        "method": method,
        "split": split,
        "group": group,
        "seed": 0,
        "test": {
            "location_id": list(range(len(errs))),
            "error_m": list(errs),
            "error_avg_m": list(avg or errs),
            "true_m": true,
            "pred_mean_m": [[0.0, 0.0]] * len(errs) if method == "centroid" else true,
        },
        "snapshot_errors": {"median_m": float(np.median(errs))},
        "history": {},
    }


def test_the_summary_pools_seeds_per_location_and_compares_on_the_same_points():
    rng = np.random.default_rng(0)
    base = rng.uniform(0.5, 1.5, 200)
    res = [
        _fake_result("centroid", "s", base + 1.0),
        _fake_result("paper-cnn", "s", base, group="all"),
        _fake_result("paper-cnn", "s", base + 0.02),
        _fake_result("knn", "s", base - 0.3),
    ]
    s = summarize_experiment(res, "random-tp")
    g = s["groups"]["all"]
    assert g["methods"]["paper-cnn"]["runs"] == 2
    assert g["methods"]["paper-cnn"]["median_m"] == pytest.approx(np.median(base + 0.01))
    c = g["comparisons"]["knn vs paper-cnn"]
    assert c["ci_high_m"] < 0 and c["n_units"] == 36  # a constant difference: the smallest, 50 cm blocks
    assert s["best_method"].startswith("knn")
    md = write_markdown(s)
    assert "| knn |" in md and "paper-cnn" in md
