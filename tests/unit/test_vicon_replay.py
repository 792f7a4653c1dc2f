"""The twin's sensor and odometry models against the real Thymio's Vicon recordings (shared data).

Replays each run's true poses over its printed map through the ground sensor model and compares with the
recorded ``prox.ground.delta`` (leave-one-run-out), and checks the fitted odometry model against the real
robot's endpoint errors. The numbers are printed (``pytest -s``) and quoted in assets/thymio/README.md.
"""

import numpy as np
import pytest

from twin import vicon

DATA = vicon.default_data_dir()
pytestmark = pytest.mark.skipif(
    not (DATA / "map.png").is_file(), reason=f"the Vicon recordings are not at {DATA} (set OPENCSI_VICON)"
)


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
    from twin.sensors import response

    p = ground_fit.params
    black, white = response(np.array([[0.0, 0.0]]), p)[0], response(np.array([[1.0, 1.0]]), p)[0]
    # REFERENCE.md §2: black 84 / 94, white 728 / 827 (sd 50-90)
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
        assert 1.0 <= real.shortfall_pct <= 2.1  # the data: 1.2-2 % short (REFERENCE.md §2)
        assert short == pytest.approx(real.shortfall_pct, abs=0.8)
        assert end < 0.06
