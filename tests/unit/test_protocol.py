"""``opencsi protocol``: the paper's protocol in one resumable run, one compact results file, labelled
when reduced; and the results page's statistics on that file."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from opencsi.commands.cli import main
from opencsi.experiments.protocol import RESULTS_FILE, load_results
from opencsi.localization.data import save_features
from opencsi.localization.synthetic import synthetic_feature_set

pytestmark = pytest.mark.slow  # trains or judges whole boards: `make test` runs it, test-fast does not


@pytest.fixture(autouse=True)
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("protocol")
    features = save_features(
        d / "features.h5", synthetic_feature_set(n_lines=3, n_points=60, snapshots=2, seed=3)
    )
    out = d / "run"
    argv = ["protocol", "--features", str(features), "--out", str(out), "--reduced", "--epochs", "2"]
    argv += ["--experiment", "random-tp", "--experiment", "holes", "--workers", "1"]
    argv += ["--reduction", "2 epochs at most"]
    assert main(argv) == 0
    return {"argv": argv, "out": out}


def test_one_results_file_holds_every_model_with_its_per_location_errors(run):
    a, meta = load_results(run["out"] / RESULTS_FILE)
    assert meta["label"] == "reduced: 3 models a disposition; 2 epochs at most"
    assert meta["experiments_done"] == ["random-tp", "holes"]
    n = len(a["task_id"])
    assert n == meta["models"] == len(set(a["task_id"].tolist()))
    # random TP 3 dispositions, 3 holes: 6 splits; two networks x 3 models, centroid and knn once a split
    assert n == 6 * (2 * 3 + 2)
    assert set(a["method"].tolist()) == {"centroid", "random-input", "paper-cnn", "knn"}
    nets = a["method"] == "paper-cnn"
    assert sorted(set(a["seed"][nets].tolist())) == [0, 1, 2] and (a["epochs"][nets] >= 1).all()
    ends = a["start"] + a["count"]
    assert a["start"][0] == 0 and (a["start"][1:] == ends[:-1]).all() and ends[-1] == len(a["error_m"])
    assert a["error_m"].dtype == np.float32 and np.isfinite(a["error_m"]).all()
    assert a["pred_m"].shape == (len(a["error_m"]), 2)
    hole = np.flatnonzero(a["split"] == "hole-1")[0]
    assert a["count"][hole] == 51  # the hole's test stops: a 50 cm square at 1 cm on one line ...
    assert not list(run["out"].glob(".*partial"))  # ... written under a temporary name, then renamed


def test_a_second_run_resumes_every_task_and_gives_the_same_file(run):
    before = load_results(run["out"] / RESULTS_FILE)[0]
    results = sorted((run["out"] / "random-tp" / "results").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in results]
    assert main(run["argv"]) == 0
    assert [p.stat().st_mtime_ns for p in results] == stamps  # nothing trained again
    after, meta = load_results(run["out"] / RESULTS_FILE)
    assert all(np.array_equal(before[k], after[k]) for k in before)
    walls = json.loads((run["out"] / "wall_s.json").read_text())
    assert set(walls) == {"random-tp", "holes"} and meta["wall_s"] == walls


def test_the_results_page_pairs_every_method_with_the_baselines(run):
    from studies.paper_protocol.report import markdown_table, summarize

    a, _ = load_results(run["out"] / RESULTS_FILE)
    s = summarize(a)
    assert list(s) == ["random TP", "hole-0", "hole-1", "hole-2", "holes pooled"]
    cnn = s["random TP"]["paper-cnn"]
    assert cnn["models"] == 9 and cnn["std_m"] >= 0
    v = cnn["vs_random-input"]
    assert (
        v["verdict"] in ("better", "worse", "not resolved") and v["ci_m"][0] <= v["median_m"] <= v["ci_m"][1]
    )
    assert "65.0 cm" in markdown_table(s)  # the paper's number beside the twin's


def test_a_file_over_the_return_limit_keeps_the_errors_and_drops_the_predictions(run, monkeypatch):
    from opencsi.experiments import protocol as P

    plan = P.ProtocolPlan(features="", out=str(run["out"]), models_per_disposition=3, experiments=("holes",))
    full = P.write_results(plan)
    assert full["predictions"] is True
    monkeypatch.setattr(P, "MAX_BYTES", 1000)
    meta = P.write_results(plan)
    a, read = load_results(run["out"] / RESULTS_FILE)
    assert meta["predictions"] is False and read["predictions"] is False
    assert "pred_m" not in a and len(a["error_m"]) == a["count"].sum() > 0
