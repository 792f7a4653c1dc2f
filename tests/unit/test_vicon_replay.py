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
