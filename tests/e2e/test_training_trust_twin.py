"""On dense twin maps this test generates itself (channel twin, two lines >= 0.6 m at 1 cm, 20 subframes a
stop, seeds and layouts no other test uses), ``opencsi experiment random-tp --scale smoke`` trains a paper
CNN that beats the centroid with a paired interval above zero, and the verdict flags what did not learn."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.config import LineConfig, load_config
from opencsi.experiments.report import summarize_experiment

#: (channel seed, lines as ((x0, y0), (x1, y1))) of the three maps
MAPS = {
    "two-parallel": (101, (((1.3, 1.2), (1.9, 1.2)), ((1.3, 1.7), (1.9, 1.7)))),
    "longer-offset": (202, (((2.0, 0.9), (2.7, 0.9)), ((2.1, 1.4), (2.8, 1.4)))),
    "staggered": (303, (((1.0, 1.5), (1.6, 1.5)), ((1.8, 2.0), (2.4, 2.0)))),
}


def _twin_map(tmp, seed: int, lines) -> str:
    from opencsi.acquisition.generate import generate_map
    from opencsi.preprocessing import preprocess_store

    cfg = load_config(None, backend="sim", environ={})
    floor = dataclasses.replace(
        cfg.floor, lines=tuple(LineConfig(points=pts, name=f"l{i}") for i, pts in enumerate(lines))
    )
    survey = dataclasses.replace(cfg.survey, step_m=0.01, subframes_per_stop=20)
    cfg = dataclasses.replace(cfg, floor=floor, survey=survey)
    generate_map(cfg, tmp / "map.h5", seed=seed, progress=False)
    preprocess_store(tmp / "map.h5", tmp / "features.h5", hash_source=False)
    return str(tmp / "features.h5")


@pytest.fixture(scope="module", params=sorted(MAPS))
def smoke_run(request, tmp_path_factory):
    seed, lines = MAPS[request.param]
    tmp = tmp_path_factory.mktemp(request.param)
    features = _twin_map(tmp, seed, lines)
    out = tmp / "random-tp"
    args = ["experiment", "random-tp", "--features", features, "--out", str(out), "--scale", "smoke"]
    for m in ("centroid", "random-input", "paper-cnn"):
        args += ["--model", m]
    assert main([*args, "--workers", "2", "--no-plots", "--no-checkpoints"]) == 0
    results = [json.loads(p.read_text()) for p in sorted((out / "results").glob("*.json"))]
    return json.loads((out / "summary.json").read_text()), results


@pytest.mark.slow
def test_the_paper_cnn_learns_and_beats_the_centroid_with_a_paired_interval_above_zero(smoke_run):
    summary, results = smoke_run
    g = summary["groups"]["all"]
    assert min(r["n_locations"]["test"] for r in results) >= 20
    c = g["comparisons"]["centroid vs paper-cnn"]
    assert c["ci_low_m"] > 0, c  # the centroid is worse, paired over the same test locations
    v = g["methods"]["paper-cnn"]["verdict"]
    # learned, or too few spatial blocks on this small smoke map to show it (never worse, never "no")
    assert summary["learned"]["paper-cnn"] is True or v["why_not"][0].startswith("undetermined: "), v
    assert v["outcome"] != "worse than the centroid"
    assert v["spread_ratio"] > 0.5 and v["val_loss_below_centroid"] is True
    # the paper's own no-information baseline is flagged, and so is the centroid (the reference)
    assert summary["learned"]["random-input"] is False and summary["learned"]["centroid"] is False


@pytest.mark.slow
def test_a_deliberately_broken_network_with_a_constant_output_is_flagged_as_not_learned(smoke_run):
    _, results = smoke_run
    cnn = next(r for r in results if r["method"] == "paper-cnn")
    true = np.asarray(cnn["test"]["true_m"])
    const = np.broadcast_to(np.asarray(cnn["test"]["pred_mean_m"]).mean(0), true.shape)
    err = np.linalg.norm(const - true, axis=1).tolist()
    broken = dict(cnn, method="broken-cnn")
    broken["test"] = dict(cnn["test"], pred_mean_m=const.tolist(), error_m=err, error_avg_m=err)
    s = summarize_experiment([*results, broken], "random-tp")
    assert s["learned"]["broken-cnn"] is False
    assert any("collapsed" in w for w in s["groups"]["all"]["methods"]["broken-cnn"]["verdict"]["why_not"])
    cnn_why = s["groups"]["all"]["methods"]["paper-cnn"]["verdict"]["why_not"]
    assert not any("collapsed" in w for w in cnn_why)  # the working network is not flagged as collapsed
