"""The paper's CNN, its training recipe, the baselines and the sanitised features."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch

from opencsi.core import stats
from opencsi.localization.baselines import KNNLocalizer, centroid_predict
from opencsi.localization.data import (
    CSIDataset,
    FeatureSet,
    Standardizer,
    TargetScaler,
    load_features,
    save_features,
)
from opencsi.localization.metrics import location_errors, summarize
from opencsi.localization.models import PaperCNN, count_parameters, paper_cnn_flops, paper_loss
from opencsi.localization.sanitise import invariant_features, knn_vectors
from opencsi.localization.synthetic import POINT_OFFSETS_HZ, sanitise_phase, synthetic_feature_set
from opencsi.localization.train import TrainConfig, fit, load_checkpoint, predict, save_checkpoint


@pytest.fixture(scope="module")
def small_map() -> FeatureSet:
    return synthetic_feature_set(n_lines=3, n_points=40, step_m=0.01, snapshots=4, seed=1)


def test_paper_cnn_has_the_tables_layers_and_1_71_million_parameters():
    m = PaperCNN()
    assert count_parameters(m) == 1_710_102
    assert m.conv1.kernel_size == (39, 1) and m.conv1.in_channels == 2 and m.conv1.out_channels == 100
    assert m.conv2.kernel_size == (1, 1) and m.conv2.out_channels == 1000
    assert (m.fc1.in_features, m.fc1.out_features, m.fc2.out_features) == (4000, 400, 2)
    assert m.drop.p == 0.5
    assert m(torch.zeros(3, 2, 39, 4)).shape == (3, 2)


def test_paper_cnn_flop_count_is_about_12_mflop_per_training_sample():
    f = paper_cnn_flops()
    assert f["forward"] == pytest.approx(4.064e6)
    assert 11e6 < f["train"] < 13e6  # docs/reference.md §1.4: about 12 MFLOP per training sample


def test_paper_cnn_first_layer_sees_each_port_column_separately():
    torch.manual_seed(0)
    m = PaperCNN().eval()
    x = torch.randn(1, 2, 39, 4)
    h = torch.relu(m.conv1(x))
    x2 = x.clone()
    x2[..., 3] += 1.0  # change port 3 only
    h2 = torch.relu(m.conv1(x2))
    assert torch.equal(h[..., :3], h2[..., :3]) and not torch.equal(h[..., 3], h2[..., 3])


def test_loss_is_the_mean_of_the_two_axis_mses():
    pred = torch.tensor([[0.0, 0.0], [1.0, 2.0]])
    tgt = torch.tensor([[1.0, 0.0], [1.0, 0.0]])
    # MSE_x = (1 + 0)/2 = 0.5, MSE_y = (0 + 4)/2 = 2
    assert float(paper_loss(pred, tgt)) == pytest.approx((0.5 + 2.0) / 2)


def test_standardizer_uses_training_statistics_per_channel_and_point():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 2, 39, 4)).astype(np.float32)
    x[:, 0] = x[:, 0] * 3 + 10
    x[:, 1, 5] = x[:, 1, 5] * 0.1 - 2
    s = Standardizer.fit(x)
    assert s.mean.shape == (2, 39, 1) and s.std.shape == (2, 39, 1)
    z = s(x)
    assert np.allclose(z.mean(axis=(0, 3)), 0, atol=1e-4) and np.allclose(z.std(axis=(0, 3)), 1, atol=1e-3)
    other = s(x + 1.0)  # test data are scaled with the training statistics, not their own
    assert np.allclose(other.mean(axis=(0, 3))[0], 1 / 3, atol=0.05)
    assert Standardizer.fit(x, per_port=True).mean.shape == (2, 39, 4)


def test_target_scaler_round_trips_positions():
    p = np.array([[0.5, 0.5], [1.5, 0.5], [1.0, 2.0]])
    sc = TargetScaler.fit(p)
    assert np.allclose(sc.inverse(sc.forward(p)), p)


def test_dataset_yields_float32_pairs(small_map):
    ds = CSIDataset(small_map.features, small_map.position_m.astype(np.float32))
    x, y = ds[3]
    assert (
        len(ds) == len(small_map) and x.shape == (2, 39, 4) and y.shape == (2,) and x.dtype == torch.float32
    )


def test_features_file_round_trips_through_the_contract_layout(small_map, tmp_path):
    p = save_features(tmp_path / "features.h5", small_map)
    back = load_features(p)
    assert np.array_equal(back.features, small_map.features)
    assert np.array_equal(back.location_id, small_map.location_id)
    assert back.provenance["seed"] == 1 and len(back.sha256) == 64


def test_sanitised_phase_differences_ignore_common_phase_and_timing_slope():
    rng = np.random.default_rng(3)
    h = rng.normal(size=(1, 4, 39)) + 1j * rng.normal(size=(1, 4, 39))
    rot = np.exp(1j * (1.3 - 2 * np.pi * POINT_OFFSETS_HZ * 37e-9))[None, None, :]

    def feats(hh):
        f = np.stack([np.abs(hh), sanitise_phase(hh)], axis=1).transpose(0, 1, 3, 2)
        return invariant_features(f)

    a, b = feats(h), feats(h * rot)
    assert np.allclose(a, b, atol=1e-5)
    # the raw phase channel itself is not invariant to the per-snapshot rotation before sanitising
    assert not np.allclose(np.angle(h), np.angle(h * rot))


def test_knn_vectors_have_amplitude_and_three_phase_differences(small_map):
    v = knn_vectors(small_map.features[:5])
    assert v.shape == (5, 39 * 4 + 2 * 39 * 3)


def test_knn_finds_a_training_location_from_its_own_snapshots(small_map):
    knn = KNNLocalizer(k=1).fit(small_map.features, small_map.location_id, small_map.position_m)
    pred = knn.predict(small_map.features)
    err = np.linalg.norm(pred - small_map.position_m, axis=1)
    assert np.median(err) < 0.005


def test_centroid_predicts_the_training_mean():
    p = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 3.0]])
    assert np.allclose(centroid_predict(p, 2), [[1.0, 1.0], [1.0, 1.0]])


def test_early_stopping_restores_the_best_validation_epoch(small_map):
    x = Standardizer.fit(small_map.features)(small_map.features)
    sc = TargetScaler.fit(small_map.position_m)
    y = sc.forward(small_map.position_m)
    torch.manual_seed(0)
    cfg = TrainConfig(lr=1e-2, max_epochs=12, patience=2)
    # validation on shuffled labels: its loss cannot keep falling, so training stops early
    rng = np.random.default_rng(0)
    res = fit(PaperCNN(), x[::2], y[::2], x[1::2], y[1::2][rng.permutation(len(y[1::2]))], cfg, seed=0)
    assert res.best_epoch == int(np.argmin(res.val_loss))
    assert len(res.val_loss) <= cfg.max_epochs
    if len(res.val_loss) < cfg.max_epochs:
        assert len(res.val_loss) - 1 - res.best_epoch == cfg.patience


def test_random_input_baseline_learns_only_the_centre(small_map):
    x = small_map.features
    sc = TargetScaler.fit(small_map.position_m)
    y = sc.forward(small_map.position_m)
    torch.manual_seed(0)
    cfg = TrainConfig(lr=1e-3, max_epochs=6, patience=3, random_inputs=True)
    res = fit(PaperCNN(), x, y, x, y, cfg, seed=0)
    pred = sc.inverse(predict(res.model, x, random_inputs=True))
    centre = small_map.position_m.mean(0)
    assert np.linalg.norm(pred.mean(0) - centre) < 0.1
    assert pred.std(0).max() < 0.15  # no information: predictions cluster at the centre


def test_checkpoint_round_trips_with_weights_only_and_refuses_pickled_objects(tmp_path):
    torch.manual_seed(0)
    m = PaperCNN().eval()
    p = save_checkpoint(
        tmp_path / "m.pt", m, {"lr": 1e-2, "stats": {"mean": [1.0, 2.0]}, "name": "paper-cnn"}
    )
    state, cfg = load_checkpoint(p)
    m2 = PaperCNN().eval()
    m2.load_state_dict(state)
    x = torch.randn(2, 2, 39, 4)
    assert torch.equal(m(x), m2(x)) and cfg["stats"]["mean"] == [1.0, 2.0]

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    bad = tmp_path / "bad.pt"
    torch.save({"state_dict": {}, "config": Evil()}, bad)
    with pytest.raises(pickle.UnpicklingError):
        load_checkpoint(bad)


def test_location_errors_group_snapshots_and_average_predictions():
    true = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    pred = np.array([[1.0, 0.0], [-1.0, 0.0], [1.0, 1.5]])
    le = location_errors(pred, true, np.array([0, 0, 1]))
    assert np.allclose(le["mean_m"], [1.0, 0.5])
    assert np.allclose(le["avg_pred_m"], [0.0, 0.5])  # the two snapshots' errors cancel in the mean


def test_bootstrap_interval_covers_the_median_and_paired_test_sees_a_shift():
    rng = np.random.default_rng(0)
    a = rng.exponential(0.5, size=300)
    each = stats.design(np.arange(a.size))  # every location its own unit
    lo, hi = stats.median_ci(a, each, np.random.default_rng(1))
    assert lo < np.median(a) < hi and hi - lo < 0.2
    b = a + 0.1 + rng.normal(0, 0.01, size=a.size)
    c = stats.paired(a, b, each, np.random.default_rng(2))
    assert c["ci_high_m"] < 0 and c["p"] < 1e-3  # the permutation p of the same difference of medians
    assert summarize(np.array([1.0, 2.0, 3.0]))["median_m"] == 2.0


def test_large_scale_features_ignore_common_phase_and_timing_slope():
    from opencsi.localization.sanitise import large_scale_features

    rng = np.random.default_rng(4)
    h = rng.normal(size=(2, 4, 39)) + 1j * rng.normal(size=(2, 4, 39))
    rot = np.exp(1j * (-2.1 - 2 * np.pi * POINT_OFFSETS_HZ * 21e-9))[None, None, :]

    def feats(hh):
        return large_scale_features(np.stack([np.abs(hh), sanitise_phase(hh)], axis=1).transpose(0, 1, 3, 2))

    assert feats(h).shape == (2, 11)
    assert np.allclose(feats(h), feats(h * rot), atol=1e-6)


def test_large_scale_ridge_falls_back_to_the_centroid_when_features_carry_nothing():
    from opencsi.localization.baselines import LargeScaleRidge

    rng = np.random.default_rng(0)
    x = np.abs(rng.normal(size=(600, 2, 39, 4))) + 0.1
    pos = np.stack([rng.uniform(0, 5, 600), np.repeat(np.arange(6) * 0.5, 100)], 1)
    r = LargeScaleRidge().fit(x, pos, np.repeat(np.arange(6), 100))
    assert r.lam_ >= 1e4  # leave-one-line-out picks the strongest regularisation
    assert np.linalg.norm(r.predict(x[:50]).mean(0) - pos.mean(0)) < 0.1


def test_gated_knn_trusts_knn_between_training_points_and_not_on_an_unseen_line(small_map):
    from opencsi.experiments.splits import line_out, random_tp
    from opencsi.localization.baselines import GatedKNN

    locs = small_map.locations()
    ws = {}
    for sp in (random_tp(locs, 0), line_out(locs, 1)):
        tr, _, te = sp.rows(small_map.location_id)
        line = locs.line[locs.row_index[tr]]
        g = GatedKNN().fit(small_map.features[tr], small_map.location_id[tr], small_map.position_m[tr], line)
        assert np.all(np.diff(g.bin_mse_) >= 0)  # expected kNN error grows with feature distance
        q = g.knn_.vectors(small_map.features[te])
        ws[sp.experiment] = float(g.weights(np.sqrt(g.knn_.distances_sq(q).min(1))).mean())
    assert ws["random-tp"] > 0.8 and ws["line-out"] < ws["random-tp"]


def test_a_missing_features_file_is_a_format_error_that_names_it(tmp_path):
    from opencsi.errors import FormatError

    with pytest.raises(FormatError, match="nope.h5"):
        load_features(tmp_path / "nope.h5")


def test_knn_cnn_keeps_the_cnn_where_knn_has_no_close_match_and_improves_on_it_between_points(small_map):
    from opencsi.experiments.splits import random_tp
    from opencsi.localization.seam import Snapshots, run_localizer
    from opencsi.registry import make_localizer

    sp = random_tp(small_map.locations(), 0)
    tr, va, te = (Snapshots.of(small_map, r) for r in sp.rows(small_map.location_id))
    cfg = TrainConfig(lr=1e-2, max_epochs=3, patience=3)
    cnn = run_localizer(make_localizer("paper-cnn", seed=0, train=cfg), "paper-cnn", tr, va, te)
    both = run_localizer(make_localizer("knn-cnn", seed=0, train=cfg), "knn-cnn", tr, va, te)
    true = te.position_m
    e_cnn = np.linalg.norm(cnn.pred_m - true, axis=1)
    e_both = np.linalg.norm(both.pred_m - true, axis=1)
    assert np.median(e_both) < np.median(e_cnn)  # dense map: kNN's close matches take over
    same = np.all(np.isclose(both.pred_m, cnn.pred_m), axis=1)
    assert np.allclose(e_both[same], e_cnn[same]) and both.localizer.chosen_["cnn_val_mse_m2"] > 0
