"""The Gymnasium environment opencsi/LineFollow-v0 on the twin."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")


def test_the_environment_passes_gymnasiums_checker_and_renders():
    from gymnasium.utils.env_checker import check_env

    import opencsi.workbench.gym  # noqa: F401  (registers the environment)

    env = gymnasium.make("opencsi/LineFollow-v0", floor="bend-20cm", render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 5
    env.close()


def test_driving_straight_on_a_bend_is_rewarded_for_progress_then_lost():
    import opencsi.workbench.gym  # noqa: F401

    env = gymnasium.make("opencsi/LineFollow-v0", floor="bend-10cm", measured_speeds=True)
    obs, info = env.reset(seed=1)
    assert obs.shape == (4,) and info["along_m"] == pytest.approx(0.0, abs=1e-6)
    total, steps, terminated = 0.0, 0, False
    while not terminated and steps < 500:
        obs, reward, terminated, truncated, info = env.step(np.array([100.0, 100.0]))
        total, steps = total + reward, steps + 1
    assert terminated and abs(info["cross_track_m"]) > 0.05  # it drove off at the bend
    assert 30 < info["along_m"] * 100 < 45 and total > 20  # about 30 cm of progress rewarded before the bend
    env.close()


def test_it_works_under_make_vec():
    import opencsi.workbench.gym  # noqa: F401

    vec = gymnasium.make_vec("opencsi/LineFollow-v0", num_envs=2, vectorization_mode="sync", floor="gap-2cm")
    obs, _ = vec.reset(seed=4)
    assert obs.shape == (2, 2)
    obs, reward, term, trunc, _ = vec.step(np.full((2, 2), 100.0, dtype=np.float32))
    assert reward.shape == (2,) and (reward > 0).all()
    vec.close()
