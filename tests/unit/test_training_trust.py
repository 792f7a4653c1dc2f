"""Training that can be trusted: the robust mode's early stopping and recovery, splits big enough to mean
something, and the "did it learn" verdict with its seed warnings."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from opencsi.commands.cli import main
from opencsi.errors import OpenCSIError
from opencsi.experiments import splits as S
from opencsi.experiments.report import summarize_experiment, write_markdown
from opencsi.experiments.runner import SCALES, plan_splits
from opencsi.localization.data import Standardizer, TargetScaler, save_features
from opencsi.localization.models import MLPNet
from opencsi.localization.synthetic import grid_positions, synthetic_feature_set
from opencsi.localization.train import TrainConfig, fit, robust_config
from opencsi.parts.localizer import MIN_BATCH
from opencsi.parts.locations import Locations


@pytest.fixture(scope="module")
def small_map():
    fs = synthetic_feature_set(n_lines=2, n_points=40, step_m=0.01, snapshots=4, seed=3)
    x = Standardizer.fit(fs.features)(fs.features)
    y = TargetScaler.fit(fs.position_m).forward(fs.position_m)
    return x, y


def _mlp() -> MLPNet:
    torch.manual_seed(0)
    return MLPNet(in_channels=2, hidden=(64,))


def test_the_default_training_is_the_papers_recipe_and_the_scales_pick_their_mode():
    cfg = TrainConfig()
    assert cfg.mode == "faithful" and cfg.effective_batch(300) == 512 and cfg.effective_patience() == 10
    assert SCALES["paper"].train_mode == "faithful" and SCALES["paper"].min_test_locations == 0
    assert SCALES["smoke"].train_mode == "robust" and SCALES["medium"].train_mode == "robust"
    r = robust_config(max_epochs=40, patience=4)
    assert r.effective_patience() == 10  # a quarter of the run
    assert r.effective_batch(300) == MIN_BATCH and r.effective_batch(100_000) == 512
    with pytest.raises(ValueError, match="training mode"):
        TrainConfig(mode="fast")


def test_a_divergent_epoch_restarts_from_the_initial_weights_at_half_the_learning_rate(small_map):
    x, y = small_map
    cfg = robust_config(lr=30.0, max_epochs=8, warmup_epochs=0, max_restarts=12, min_epochs=2)
    res = fit(_mlp(), x[::2], y[::2], x[1::2], y[1::2], cfg, seed=0)
    h = res.history()
    assert h["restarts"], "an Adam step of 30 must throw the first epoch far off"
    lrs = [r["lr"] for r in h["restarts"]]
    assert lrs == pytest.approx([30.0 / 2 ** (i + 1) for i in range(len(lrs))])
    assert all(
        r["train_loss"] > 10 * h["centroid_train_loss"] or not np.isfinite(r["train_loss"])
        for r in h["restarts"]
    )
    # after the restarts the run trains: every kept epoch is below the divergence bound, and the
    # restored epoch's validation loss is below the centroid's
    assert max(h["train_loss"]) <= 10 * h["centroid_train_loss"]
    assert h["best_val_loss"] < h["centroid_val_loss"]
    # the faithful mode keeps the paper's behaviour: no restart, whatever the first epoch does
    faithful = fit(_mlp(), x[::2], y[::2], x[1::2], y[1::2], TrainConfig(lr=30.0, max_epochs=2), seed=0)
    assert faithful.restarts == []


def test_robust_early_stopping_waits_for_min_epochs_and_restores_the_best_smoothed_epoch(small_map):
    x, y = small_map
    rng = np.random.default_rng(0)
    y_val = y[1::2][rng.permutation(len(y[1::2]))]  # shuffled: the validation loss cannot keep falling
    cfg = robust_config(lr=1e-3, max_epochs=30, patience=1, patience_fraction=0.1, min_epochs=9)
    res = fit(_mlp(), x[::2], y[::2], x[1::2], y_val, cfg, seed=0)
    assert len(res.val_loss) >= 9 and res.stopped in ("early", "max_epochs")
    ema = [res.val_loss[0]]
    for v in res.val_loss[1:]:
        ema.append(0.5 * ema[-1] + 0.5 * v)
    assert res.criterion == pytest.approx(ema)
    assert res.best_epoch == int(np.argmin(ema))
    if res.stopped == "early":
        assert len(res.val_loss) - 1 - res.best_epoch >= cfg.effective_patience() == 3


def _grid(n_lines: int, n_points: int) -> Locations:
    pos = grid_positions(n_lines, n_points, 0.01, 0.5)
    return Locations.from_rows(np.arange(len(pos)), pos)


def test_random_tp_at_smoke_scale_keeps_20_test_and_20_validation_locations():
    locs = _grid(2, 61)  # two 0.6 m lines at 1 cm: 122 stops
    sp = plan_splits("random-tp", locs, SCALES["smoke"])[0].split
    assert (len(sp.test), len(sp.val), len(sp.train)) == (20, 20, 82)
    paper = plan_splits("random-tp", locs, SCALES["paper"])[0].split
    assert (len(paper.test), len(paper.val)) == (6, 6)  # the paper's 5 % each
    assert S.random_tp(locs, 0).hash == paper.hash


def test_a_map_too_small_for_the_scale_is_refused_saying_by_how_much(tmp_path, capsys):
    with pytest.raises(OpenCSIError, match=r"map too small .* 80 locations, .* needs 100 .* 20 short"):
        plan_splits("random-tp", _grid(2, 40), SCALES["medium"])
    path = save_features(tmp_path / "f.h5", synthetic_feature_set(2, 40, 0.01, snapshots=2, seed=0))
    rc = main(
        ["experiment", "random-tp", "--features", str(path), "--out", str(tmp_path / "o"), "--no-plots"]
    )
    assert rc == 2 and "map too small for random-tp at --scale smoke" in capsys.readouterr().err


def _result(method, seed, pred, true, history=None):
    err = np.linalg.norm(pred - true, axis=1)
    return {
        "method": method,
        "split": "random-tp-d0",
        "group": "all",
        "seed": seed,
        "test": {
            "location_id": list(range(len(true))),
            "error_m": err.tolist(),
            "error_avg_m": err.tolist(),
            "true_m": true.tolist(),
            "pred_mean_m": pred.tolist(),
        },
        "snapshot_errors": {"median_m": float(np.median(err))},
        "history": history or {},
    }


def test_a_constant_output_is_flagged_as_not_learned_and_seeds_that_disagree_warn():
    rng = np.random.default_rng(0)
    true = np.stack([rng.uniform(0, 0.6, 30), rng.choice([0.0, 0.5], 30)], 1)
    centre = np.broadcast_to(true.mean(0), true.shape)
    good = {"best_val_loss": 0.1, "centroid_val_loss": 0.5, "best_epoch": 5, "best_train_loss": 0.1}
    results = [
        _result("centroid", 0, centre, true),
        _result("paper-cnn", 0, true + rng.normal(0, 0.02, true.shape), true, good),
        # a seed that collapsed onto the centre beside one that learned
        _result("paper-cnn", 1, centre + rng.normal(0, 0.005, true.shape), true, good),
        _result("knn", 0, true + rng.normal(0, 0.01, true.shape), true),
        _result("broken", 0, centre + 0.05, true, {**good, "best_val_loss": 0.6}),
    ]
    s = summarize_experiment(results, "random-tp")
    rows = s["groups"]["all"]["methods"]
    assert s["learned"]["knn"] is True and rows["knn"]["verdict"]["spread_ratio"] > 0.9
    assert s["learned"]["broken"] is False and s["learned"]["centroid"] is False
    why = " ".join(rows["broken"]["verdict"]["why_not"])
    assert "collapsed" in why and "not better than the centroid" in why and "validation loss" in why
    runs = rows["paper-cnn"]["verdict"]["runs"]
    assert [r["learned"] for r in sorted(runs, key=lambda r: r["seed"])] == [True, False]
    assert rows["paper-cnn"]["seed_range_m"] > 0.05
    assert any(w.startswith("random-tp: paper-cnn: its seeds disagree") for w in s["warnings"])
    assert s["best_method"].startswith("knn")
    md = write_markdown(s)
    assert "| broken | **no** |" in md and "| knn | yes |" in md and "seed warnings" in md


def test_the_demo_table_ranks_only_methods_that_learned_and_its_text_names_the_others():
    from opencsi.mission.page import error_table, verdict_text

    rng = np.random.default_rng(1)
    true = np.stack([rng.uniform(0, 0.6, 30), rng.choice([0.0, 0.5], 30)], 1)
    centre = np.broadcast_to(true.mean(0), true.shape)
    results = [
        _result("centroid", 0, centre, true),
        _result("knn", 0, true + rng.normal(0, 0.01, true.shape), true),
        _result("random-input", 0, centre + rng.normal(0, 0.002, true.shape), true),
    ]
    s = summarize_experiment(results, "random-tp")
    rows = {r[1]: r for r in error_table(s).rows}
    assert rows["knn"][0] == 1 and rows["knn"][2] == "yes"
    assert rows["random-input"][0] == "–" and rows["random-input"][2] == "NO: did not learn"
    assert rows["centroid"][2] == "reference"
    assert "random-input did not learn on this map" in verdict_text(s)


def test_warnings_name_their_experiment_and_group_and_the_demo_page_shows_them_verbatim():
    from opencsi.mission.page import warnings_text

    rng = np.random.default_rng(2)
    true = np.stack([rng.uniform(0, 0.6, 30), rng.choice([0.0, 0.5], 30)], 1)
    centre = np.broadcast_to(true.mean(0), true.shape)
    results = []
    for group in ("0", "0.1"):
        for m, pred in (("centroid", centre), ("paper-cnn", centre + rng.normal(0, 0.002, true.shape))):
            r = _result(m, 0, pred, true)
            r.update(experiment="buffer", group=group, split=f"buffer-{group}m-d0")
            results.append(r)
    s = summarize_experiment(results, "buffer")
    assert [w.split(" (")[0] for w in s["warnings"]] == [
        "buffer b = 0 cm: paper-cnn did not learn",
        "buffer b = 10 cm: paper-cnn did not learn",
    ]
    text = warnings_text(s)
    assert all(f"warning: {w}" in text for w in s["warnings"])
    assert "buffer b = 10 cm: paper-cnn did not learn" in write_markdown(s)
