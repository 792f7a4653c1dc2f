"""Every experiment at ``--scale smoke`` through the CLI on a dense synthetic map (the CI run).

The map is the spatially consistent synthetic field of :mod:`opencsi.localization.synthetic` (4 lines
50 cm apart, 1 m long, 1 cm steps, 5 snapshots per stop) until the channel twin's maps land.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.localization.data import load_features, save_features
from opencsi.localization.methods import load_model
from opencsi.localization.synthetic import synthetic_feature_set

EXPERIMENTS = ("random-tp", "holes", "spacing", "line-out", "buffer")


@pytest.fixture(scope="module")
def dense_map(tmp_path_factory):
    d = tmp_path_factory.mktemp("smoke")
    return save_features(d / "features.h5", synthetic_feature_set(4, 100, 0.01, snapshots=5, seed=0))


@pytest.fixture(scope="module")
def runs(dense_map, tmp_path_factory):
    out = {}
    for exp in EXPERIMENTS:
        d = tmp_path_factory.mktemp(exp)
        assert (
            main(
                [
                    "experiment",
                    exp,
                    "--features",
                    str(dense_map),
                    "--out",
                    str(d),
                    "--scale",
                    "smoke",
                    "--workers",
                    "2",
                ]
            )
            == 0
        )
        out[exp] = d
    return out


@pytest.mark.slow
def test_the_paper_cnn_beats_the_centroid_on_random_tp_of_a_dense_map(runs):
    s = json.loads((runs["random-tp"] / "summary.json").read_text())
    g = s["groups"]["all"]
    cnn, cen = g["methods"]["paper-cnn"], g["methods"]["centroid"]
    assert cnn["median_m"] < 0.5 * cen["median_m"]
    c = g["comparisons"]["centroid vs paper-cnn"]
    assert c["ci_low_m"] > 0  # the centroid is worse, paired over the same test locations
    # the paper's own baseline (the CNN on random inputs) lands at the centroid's error, far above the CNN
    assert g["methods"]["random-input"]["median_m"] > 2 * cnn["median_m"]


@pytest.mark.slow
def test_every_experiment_writes_results_summaries_and_figures(runs):
    for exp, d in runs.items():
        s = json.loads((d / "summary.json").read_text())
        assert s["experiment"] == exp and s["groups"], exp
        assert (d / "summary.md").read_text().startswith(f"# {exp}")
        for fig in ("median_error.png", "error_cdf.png", "error_map.png", "loss.png"):
            assert (d / "plots" / fig).stat().st_size > 1000, (exp, fig)
        results = [json.loads(p.read_text()) for p in (d / "results").glob("*.json")]
        assert len(results) == s["run"]["tasks"]
        for r in results:
            split = json.loads((d / "splits" / f"{r['split']}.json").read_text())
            assert r["split_hash"] == split["hash"] and r["code_version"] and "config" in r
            assert set(r["test"]["location_id"]) == set(split["test"])


@pytest.mark.slow
def test_a_checkpoint_reloads_safely_and_reproduces_its_predictions(runs, dense_map):
    d = runs["random-tp"]
    r = next(json.loads(p.read_text()) for p in (d / "results").glob("*paper-cnn*.json"))
    _, predict_fn = load_model(r["checkpoint"])
    fs = load_features(dense_map)
    split = json.loads((d / "splits" / f"{r['split']}.json").read_text())
    rows = np.flatnonzero(np.isin(fs.location_id, split["test"]))
    rows = rows[fs.snapshot_id[rows] < 5]
    pred = predict_fn(fs.features[rows])
    _, inv = np.unique(fs.location_id[rows], return_inverse=True)
    mean = np.stack([np.bincount(inv, pred[:, j]) / np.bincount(inv) for j in range(2)], 1)
    assert np.allclose(mean, r["test"]["pred_mean_m"], atol=1e-4)


@pytest.mark.slow
def test_a_second_run_resumes_from_the_saved_results(runs, dense_map):
    d = runs["line-out"]
    before = {p.name: p.stat().st_mtime_ns for p in (d / "results").glob("*.json")}
    assert (
        main(
            [
                "experiment",
                "line-out",
                "--features",
                str(dense_map),
                "--out",
                str(d),
                "--scale",
                "smoke",
                "--no-plots",
            ]
        )
        == 0
    )
    after = {p.name: p.stat().st_mtime_ns for p in (d / "results").glob("*.json")}
    assert before == after
