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

    env = gymnasium.make(
        "opencsi/LineFollow-v0", floor="bend-10cm", measured_speeds=True, normalised_actions=False
    )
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
    obs, reward, term, trunc, _ = vec.step(np.full((2, 2), 0.2, dtype=np.float32))  # 100 Thymio units
    assert reward.shape == (2,) and (reward > 0).all()
    vec.close()


def test_actions_are_normalised_by_default_and_the_default_floor_bends():
    import opencsi.workbench.gym  # noqa: F401
    from opencsi.workbench.gym import DEFAULT_FLOOR

    env = gymnasium.make("opencsi/LineFollow-v0", robot_url="sim://ideal")
    assert env.action_space.low.tolist() == [-1.0, -1.0] and env.action_space.high.tolist() == [1.0, 1.0]
    inner = env.unwrapped
    assert DEFAULT_FLOOR == "bend-20cm" and inner.config.floor.lines[0].name == "bend"
    env.reset(seed=0)
    env.step(np.array([0.2, 0.3], dtype=np.float32))
    assert inner._rig.robot.targets == (100, 150)  # scaled by 500 inside
    # a constant action does not finish the default floor: it drives off at the bend
    total, done, info = 0.0, False, {}
    while not done:
        _, reward, term, trunc, info = env.step(np.array([0.2, 0.2], dtype=np.float32))
        total, done = total + reward, term or trunc
    assert info["along_m"] < 0.5 * info["line_length_m"]
    env.close()
