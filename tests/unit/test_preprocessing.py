"""The paper's preprocessing: each step, the fused path against the steps, reports, store -> features."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.formats.features import read_features
from opencsi.formats.store import RadioMapStore, StoreWriter
from opencsi.preprocessing import (
    STEP_NAMES,
    Batch,
    PipelineConfig,
    drop_jumps,
    drop_reduced,
    linear_fit,
    moving_average,
    preprocess_store,
    repair,
    run_batch,
    subsample,
    to_features,
    unwrap,
)

DF_HZ = 45e3  # pilot spacing: every 3rd 15 kHz subcarrier (docs/reference.md §3)


def raw_csi(n: int, n_sc: int = 400, seed: int = 0, snr_db: float = 30.0):
    """Measured-like CSI: smooth channel x exp(j(phi0(t) - 2 pi k df tau(t))) x port offsets + noise."""
    rng = np.random.default_rng(seed)
    k = np.arange(n_sc)
    delays = rng.uniform(0, 60e-9, size=6)
    gains = rng.normal(size=(4, 6)) + 1j * rng.normal(size=(4, 6))
    h = (gains[:, :, None] * np.exp(-2j * np.pi * DF_HZ * k[None, None, :] * delays[None, :, None])).sum(1)
    phi0 = rng.uniform(-np.pi, np.pi, size=(n, 1, 1))
    tau = rng.uniform(100e-9, 400e-9, size=(n, 1, 1))
    port = np.exp(1j * rng.uniform(-np.pi, np.pi, size=(1, 4, 1)))
    x = h[None] * port * np.exp(1j * (phi0 - 2 * np.pi * DF_HZ * k * tau))
    sigma = np.sqrt(np.mean(np.abs(x) ** 2) / 10 ** (snr_db / 10) / 2)
    x = x + sigma * (rng.normal(size=x.shape) + 1j * rng.normal(size=x.shape))
    return np.abs(x).astype(np.float32), np.angle(x).astype(np.float32)


def _batch(a, p):
    return Batch(a.copy(), p.copy(), np.arange(a.shape[0]), np.arange(a.shape[2], dtype=float))


def test_the_pipeline_turns_400_subcarriers_into_39_points_per_port():
    a, p = raw_csi(50)
    b = run_batch(a, p)
    f = to_features(b)
    assert f.shape == (len(b), 2, 39, 4) and f.dtype == np.float32
    assert np.isfinite(f).all()
    assert b.skipped == {"every_third": "400 subcarriers, not 1200"}


def test_the_fused_path_gives_the_numbers_of_the_step_functions():
    a, p = raw_csi(300, seed=3)
    p[:7, 1, 200] += 2.5  # phase jumps, to be dropped by both
    a[3, 2, 17] = np.nan  # a corrupted value, repaired by both
    fast = run_batch(a, p, fast=True)
    slow = run_batch(a, p, fast=False)
    np.testing.assert_array_equal(fast.rows, slow.rows)
    assert fast.dropped == slow.dropped and fast.dropped["drop_jumps"] >= 7
    np.testing.assert_allclose(fast.amplitude, slow.amplitude, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fast.phase, slow.phase, atol=1e-4)
    np.testing.assert_allclose(fast.k, slow.k)
    np.testing.assert_allclose(fast.line, slow.line, rtol=1e-6, atol=1e-6)


def test_every_third_subcarrier_of_1200_equals_starting_from_the_400_pilots():
    a, p = raw_csi(20, n_sc=1200, seed=1)
    b = run_batch(a, p)
    ref = run_batch(a[:, :, ::3], p[:, :, ::3])
    assert "every_third" not in b.skipped
    np.testing.assert_allclose(b.amplitude, ref.amplitude, rtol=1e-6)
    np.testing.assert_allclose(b.phase, ref.phase, atol=1e-5)


def test_unwrap_recovers_a_phase_ramp_that_wrapped_many_times():
    k = np.arange(400)
    ramp = (0.3 + 0.05 * k).astype(np.float32)
    p = np.tile(np.angle(np.exp(1j * ramp)), (2, 4, 1)).astype(np.float32)
    b = unwrap(_batch(np.ones_like(p), p), PipelineConfig())
    np.testing.assert_allclose(b.phase, np.tile(ramp, (2, 4, 1)), atol=1e-4)


def test_the_port_0_line_is_removed_from_every_port_keeping_the_differences_between_ports():
    k = np.arange(400, dtype=np.float32)
    p = np.empty((1, 4, 400), np.float32)
    for port in range(4):
        p[0, port] = 1.0 + 0.02 * k + 0.5 * port
    b = linear_fit(_batch(np.ones_like(p), p), PipelineConfig())
    np.testing.assert_allclose(b.phase[0, 0], 0, atol=1e-4)
    np.testing.assert_allclose(b.phase[0, 3], 1.5, atol=1e-4)
    np.testing.assert_allclose(b.line[0], [1.0, 0.02], atol=1e-5)


def test_a_phase_jump_above_2_rad_drops_the_measurement_and_one_below_does_not():
    p = np.zeros((3, 4, 400), np.float32)
    p[1, 2, 200:] = 2.1
    p[2, 2, 200:] = 1.9
    b = drop_jumps(_batch(np.ones_like(p), p), PipelineConfig())
    assert b.rows.tolist() == [0, 2] and b.dropped["drop_jumps"] == 1


def test_corrupted_subcarriers_are_interpolated_and_too_many_drop_the_measurement():
    a, p = raw_csi(3, seed=2)
    good_a, good_p = a.copy(), p.copy()
    a[0, 1, 100] = np.nan
    p[0, 2, 50] = np.inf
    a[1, 0, 10] = -1.0
    a[2, 3, :40] = np.nan  # 10 % of the port: beyond repair
    b = repair(_batch(a, p), PipelineConfig())
    assert b.rows.tolist() == [0, 1] and b.dropped["repair"] == 1
    assert np.isfinite(b.amplitude).all() and np.isfinite(b.phase).all()
    np.testing.assert_allclose(b.amplitude[0, 1, 100], good_a[0, 1, 99:102:2].mean(), rtol=1e-5)
    assert abs(np.angle(np.exp(1j * (b.phase[0, 2, 50] - good_p[0, 2, 50])))) < 0.3
    np.testing.assert_array_equal(b.amplitude[0, 0], good_a[0, 0])


def test_measurements_with_only_80_of_1200_valid_subcarriers_are_dropped():
    a, p = raw_csi(4, seed=4)
    a[1] = 0.0
    a[1, :, 187:214] = 1.0  # 27 of 400 (80 of 1200) valid: the reduced-CRS mode
    b = drop_reduced(_batch(a, p), PipelineConfig())
    assert b.rows.tolist() == [0, 2, 3] and b.dropped["drop_reduced"] == 1


def test_moving_average_and_subsample_keep_the_means_of_11_point_windows_every_10th():
    x = np.arange(400, dtype=np.float32)[None, None, :].repeat(4, 1)
    b = moving_average(_batch(x, x), PipelineConfig())
    assert b.n_points == 390
    b = subsample(b, PipelineConfig())
    assert b.n_points == 39
    np.testing.assert_allclose(b.amplitude[0, 0], np.arange(39) * 10 + 5)
    np.testing.assert_allclose(b.k, np.arange(39) * 10 + 5)


def test_data_already_at_39_points_skips_every_step_but_repair():
    rng = np.random.default_rng(0)
    a = rng.uniform(0.1, 1, size=(10, 4, 39)).astype(np.float32)
    p = rng.normal(size=(10, 4, 39)).astype(np.float32)
    b = run_batch(a, p)
    np.testing.assert_array_equal(b.amplitude, a)
    np.testing.assert_array_equal(b.phase, p)
    assert set(b.skipped) == set(STEP_NAMES) - {"repair"}


def test_steps_can_be_switched_off_and_parameters_are_checked():
    a, p = raw_csi(5)
    b = run_batch(a, p, PipelineConfig(steps=("unwrap", "linear_fit")))
    assert b.n_points == 400
    with pytest.raises(ValueError, match="unknown preprocessing step"):
        PipelineConfig(steps=("unwrap", "fft"))
    with pytest.raises(ValueError, match="min_valid_fraction"):
        PipelineConfig(min_valid_fraction=2.0)


def _store(path, n_loc=3, n=40, n_sc=400, with_truth=True):
    w = StoreWriter(
        path, n_subcarriers=n_sc, provenance={"seed": 5, "config": {"x": 1}}, with_true_position=with_truth
    )
    for i in range(n_loc):
        a, p = raw_csi(n, n_sc=n_sc, seed=i)
        if i == 1:
            a[:5] = 0
            a[:5, :, 190:210] = 1  # five reduced measurements
        w.add_location(
            i, (i * 0.01, 0.5), a, p, true_position_m=(i * 0.01 + 1e-3, 0.5) if with_truth else None
        )
    w.close()


def test_a_store_becomes_a_features_file_with_positions_ids_and_the_drop_report(tmp_path):
    _store(tmp_path / "map.h5")
    rep = preprocess_store(tmp_path / "map.h5", tmp_path / "features.h5", chunk_rows=32)
    assert rep.n_in == 120 and rep.steps["drop_reduced"]["dropped"] == 5
    assert rep.n_out == 120 - sum(s["dropped"] for s in rep.steps.values())
    f = read_features(tmp_path / "features.h5")
    assert len(f) == rep.n_out and f.features.shape[1:] == (2, 39, 4)
    assert np.count_nonzero(f.location_id == 1) == 35
    np.testing.assert_allclose(f.position_m[f.location_id == 2], [[0.02, 0.5]] * 40)
    np.testing.assert_allclose(f.true_position_m[:, 0] - f.position_m[:, 0], 1e-3)
    assert f.provenance["drop_report"]["steps"]["drop_reduced"]["dropped"] == 5
    assert f.provenance["seed"] == 5 and len(f.provenance["source_sha256"]) == 64
    assert f.provenance["pipeline"]["ma_window"] == 11


def test_the_published_release_layout_store_passes_through_unchanged(tmp_path):
    rng = np.random.default_rng(0)
    w = StoreWriter(tmp_path / "rel.h5", n_subcarriers=39, provenance={}, stage="preprocessed")
    a = rng.uniform(0.1, 1, size=(8, 4, 39)).astype(np.float32)
    p = rng.normal(size=(8, 4, 39)).astype(np.float32)
    w.add_location(0, (1.0, 0.5), a, p)
    w.close()
    rep = preprocess_store(tmp_path / "rel.h5", tmp_path / "f.h5")
    f = read_features(tmp_path / "f.h5")
    np.testing.assert_array_equal(f.features[:, 0], a.transpose(0, 2, 1))
    np.testing.assert_array_equal(f.features[:, 1], p.transpose(0, 2, 1))
    assert rep.steps["unwrap"]["skipped"] == "already 39 points (preprocessed)"
    assert any("skipped (already 39 points" in line for line in rep.lines())


def test_a_store_too_narrow_for_the_pipeline_is_a_clear_error(tmp_path, capsys):
    _store(tmp_path / "map.h5", n_loc=1, n=4, n_sc=100, with_truth=False)
    assert (
        main(["preprocess", str(tmp_path / "map.h5"), "--out", str(tmp_path / "f.h5"), "--no-progress"]) == 2
    )
    err = capsys.readouterr().err
    assert "needs 39" in err and "Traceback" not in err
    assert not (tmp_path / "f.h5").exists()


def test_the_preprocess_command_prints_the_per_step_report(tmp_path, capsys):
    _store(tmp_path / "map.h5", with_truth=False)
    assert (
        main(
            [
                "preprocess",
                str(tmp_path / "map.h5"),
                "--out",
                str(tmp_path / "f.h5"),
                "--no-progress",
                "--report-json",
                str(tmp_path / "r.json"),
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "drop_reduced    dropped 5 of 120" in out
    assert (tmp_path / "r.json").exists()
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        assert len(s) == 120


def test_aligning_ports_removes_the_2_pi_ambiguity_and_the_fused_path_agrees():
    a, p = raw_csi(200, seed=5)
    cfg = PipelineConfig(align_ports=True)
    fast, slow = run_batch(a, p, cfg, fast=True), run_batch(a, p, cfg, fast=False)
    np.testing.assert_allclose(fast.phase, slow.phase, atol=1e-4)
    plain = run_batch(a, p)
    spread = lambda b: np.ptp(b.phase.mean(axis=2), axis=0).max()  # noqa: E731
    assert spread(plain) > np.pi  # some snapshots land a port 2 pi away from the others
    assert spread(fast) < np.pi
