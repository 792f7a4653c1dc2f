"""The twin's sensor and odometry models against the real Thymio's Vicon recordings (assets/thymio/vicon).

Replays each run's true poses over its printed map through the ground sensor model and compares with the
recorded ``prox.ground.delta`` (leave-one-run-out), and checks the fitted odometry model against the real
robot's endpoint errors. The numbers are printed (``pytest -s``) and quoted in assets/thymio/README.md.
"""

import numpy as np
import pytest

from opencsi.core.paths import asset
from studies import thymio_vicon as vicon
from studies.thymio_vicon.ground import RESPONSE_SPACE, registration_space

DATA = asset("thymio/vicon")


def test_the_recordings_ship_with_the_repository_with_their_licence_and_load_aligned():
    assert vicon.default_data_dir() == DATA or vicon.default_data_dir().is_dir()
    for name in ("README.md", "COPYING", "COPYING.LESSER", "map.png"):
        assert (DATA / name).is_file(), name
    assert "LGPL-3.0" in (DATA / "README.md").read_text(encoding="utf-8")
    for name in vicon.RUNS:
        run = vicon.load_run(DATA, name)
        n = len(run.gt)
        assert n > 300 and run.odom.shape == (n, 3) and run.ground.shape == (n, 2)
        assert np.all((run.ground >= 0) & (run.ground <= 1023))
    assert vicon.load_map_raster(DATA).shape == (1500, 1500)


def test_the_optimisers_parameters_are_named_and_round_trip():
    space = registration_space(["a", "b"])
    values = {n: float(i) for i, n in enumerate(space.names)}
    assert space.values(space.vector(values)) == values
    assert space.names[:5] == ("offset_x_m", "offset_y_m", "rotation_rad", "sensor_x_m", "sensor_y_m")
    reg = vicon.Registration.from_values(values, ["a", "b"])
    assert reg.lags_samples == {"a": 5.0, "b": 6.0} and reg.sensor_y_m == 4.0
    lo, hi = RESPONSE_SPACE.lower_upper()
    assert all(a < b for a, b in zip(lo, hi, strict=True)) and "gain_left" in RESPONSE_SPACE.names
    with pytest.raises(KeyError, match="offset_y_m"):
        space.vector({"offset_x_m": 0.0})


@pytest.fixture(scope="module")
def ground_fit():
    return vicon.fit_ground_model(DATA)


@pytest.mark.slow
def test_replaying_true_poses_through_the_sensor_model_reproduces_the_recorded_traces(ground_fit):
    gf = ground_fit
    for name in gf.rmse_loo:
        print(
            f"{name}: RMSE {gf.rmse_loo[name]:.1f} (Enki params {gf.rmse_enki[name]:.1f}, trace sd "
            f"{gf.level_std[name]:.1f}), corr {gf.corr_loo[name]:.3f}"
        )
    rmse = np.array(list(gf.rmse_loo.values()))
    sd = np.array(list(gf.level_std.values()))
    corr = np.array(list(gf.corr_loo.values()))
    assert np.median(corr) > 0.9
    assert np.median(rmse / sd) < 0.4
    assert all(gf.rmse_loo[n] < gf.rmse_enki[n] for n in gf.rmse_loo), "the fit must beat Enki's parameters"


@pytest.mark.slow
def test_the_registration_finds_the_sensors_where_the_thymio_has_them(ground_fit):
    reg = ground_fit.registration
    assert reg.sensor_x_m == pytest.approx(0.072, abs=0.002)
    assert reg.sensor_y_m == pytest.approx(0.0115, abs=0.002)
    assert all(abs(lag) < 5 for lag in reg.lags_samples.values())


@pytest.mark.slow
def test_the_fitted_levels_match_the_real_robots_black_and_white(ground_fit):
    from opencsi.twin.sensors import response

    p = ground_fit.params
    black, white = response(np.array([[0.0, 0.0]]), p)[0], response(np.array([[1.0, 1.0]]), p)[0]
    # docs/reference.md, "Thymio II": black 84 / 94, white 728 / 827 (sd 50-90)
    assert black == pytest.approx([84, 94], abs=60)
    assert white == pytest.approx([728, 827], abs=100)


@pytest.mark.slow
def test_the_fitted_odometry_model_reproduces_the_real_straight_runs_shortfall_and_endpoint_error():
    of = vicon.fit_odometry(DATA)
    rng = np.random.default_rng(1)
    print(
        f"k_s {of.k_s:.4f}, drift {np.degrees(of.k_drift_rad_per_m):.2f} deg/m, "
        f"speed noise {of.speed_noise_sd_units:.1f} units"
    )
    for name, real in of.real.items():
        if not name.startswith("forward"):
            continue
        gt = vicon.load_run(DATA, name).gt
        sims = [vicon.endpoint_error(gt, vicon.simulate_odometry(gt, of, rng)) for _ in range(20)]
        short = float(np.median([s.shortfall_pct for s in sims]))
        end = float(np.median([s.endpoint_m for s in sims]))
        print(
            f"{name}: real {real.shortfall_pct:.2f} % short, end {real.endpoint_m * 100:.1f} cm; "
            f"twin {short:.2f} %, {end * 100:.1f} cm"
        )
        assert 1.0 <= real.shortfall_pct <= 2.1  # the data: 1.2-2 % short (docs/reference.md, "Thymio II")
        assert short == pytest.approx(real.shortfall_pct, abs=0.8)
        assert end < 0.06


@pytest.mark.slow
def test_the_spin_model_fitted_without_a_spinning_run_brackets_its_real_endpoint_and_heading():
    """Fitted on the three straight runs and random_1, random_2's real odometry endpoint and heading
    errors fall inside the replay's 90 % bands, where the straight-run model's band misses it."""
    from studies.thymio_vicon.odometry import _replays, fit_spins

    base = vicon.fit_odometry(DATA)
    gts = {n: vicon.load_run(DATA, n).gt for n in vicon.RUNS}
    fit = fit_spins(base, {n: g for n, g in gts.items() if n != "random_2"})
    real = base.real["random_2"]
    sims = _replays(gts["random_2"], fit, 200, 1)
    plain = _replays(gts["random_2"], base, 200, 1)
    for f, got in (("endpoint_m", real.endpoint_m), ("heading_deg", real.heading_deg)):
        lo, hi = np.percentile([getattr(s, f) for s in sims], [5, 95])
        print(f"random_2 {f}: real {got:.3f}, spin model's 90 % band {lo:.3f}-{hi:.3f}")
        assert lo <= got <= hi
    lo, hi = np.percentile([s.endpoint_m for s in plain], [5, 95])
    assert not lo <= real.endpoint_m <= hi  # the straight-run model alone: 22.7-26.1 cm against 11.0


def test_the_urdf_inertia_flag_moves_the_twin_far_less_than_the_twin_is_off_the_real_robot():
    from studies.thymio_vicon.inertia import compare_inertia

    (row,) = compare_inertia(DATA, runs=("random_1",))
    print(row)
    assert row.max_apart_m < 0.002 and row.heading_apart_deg < 0.5
    assert min(row.end_off_vicon_m) > 2 * row.end_apart_m
