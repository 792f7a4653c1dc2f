"""End to end in the twin: survey -> convert -> preprocess -> localize -> report, at CI size (< 3 min)."""

import json

import matplotlib.image
import pytest

from opencsi.config import load_config
from opencsi.mission.demo import run_demo
from tests import browser


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    info = run_demo(load_config(None, environ={}), out, size="ci", progress=False)
    return out, info


@pytest.mark.slow
def test_the_demo_runs_every_stage_and_writes_both_reports(demo):
    out, info = demo
    assert list(info["stage_times_s"]) == ["survey", "convert", "preprocess", "localize", "figures", "report"]
    for name in (
        "map/locations.json",
        "map/survey.png",
        "map.h5",
        "features.h5",
        "report.md",
        "report.html",
        "demo.json",
        "localize/random-tp/summary.json",
    ):
        assert (out / name).is_file(), name
    stored = json.loads((out / "demo.json").read_text())
    assert stored["code_version"] and stored["seed"] == 0 and stored["config"]["survey"]["step_m"] == 0.02
    assert info["survey"]["stops"] == len(json.loads((out / "map/locations.json").read_text()))


@pytest.mark.slow
def test_on_the_dense_twin_map_knn_halves_the_centroid_error_and_the_paper_cnn_beats_it(demo):
    out, _ = demo
    summary = json.loads((out / "localize/random-tp/summary.json").read_text())
    methods = next(iter(summary["groups"].values()))["methods"]
    assert methods["knn"]["median_m"] < 0.5 * methods["centroid"]["median_m"]
    assert methods["paper-cnn"]["median_m"] < methods["centroid"]["median_m"]
    assert "| paper-cnn |" in (out / "report.md").read_text()


@pytest.mark.slow
def test_the_honest_buffer_split_is_in_the_report_and_costs_the_methods_accuracy(demo):
    out, _ = demo
    summary = json.loads((out / "localize/buffer/summary.json").read_text())
    groups = list(summary["groups"])
    assert len(groups) >= 2
    knn_buffered = summary["groups"][groups[-1]]["methods"]["knn"]["median_m"]
    random_tp = json.loads((out / "localize/random-tp/summary.json").read_text())
    knn_random_tp = next(iter(random_tp["groups"].values()))["methods"]["knn"]["median_m"]
    # random TP leaves a test location's neighbours 2 cm away in training, where kNN's fingerprints still
    # match; with every location within the buffer removed it no longer finds its place
    assert knn_random_tp < 0.5 * knn_buffered
    assert "distance buffer" in (out / "report.md").read_text()


@pytest.mark.slow
@pytest.mark.skipif(browser.CHROMIUM is None, reason="chromium is not installed (make test installs it)")
def test_the_demo_report_opens_in_headless_chromium_without_errors(demo):
    out, _ = demo
    dom, log = browser.render(out / "report.html", out / "screenshot.png", width=1200, height=3000)
    assert "Localization" in dom and "paper-cnn" in dom
    assert browser.console_errors(log) == []
    assert dom.count("<img") >= 3
    assert matplotlib.image.imread(out / "screenshot.png").shape[:2] == (3000, 1200)
