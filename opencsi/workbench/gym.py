"""The Gymnasium environment ``opencsi/LineFollow-v0``: learn a line follower on the twin.

Registered on ``import opencsi.workbench.gym`` (needs the ``gym`` extra:
``pip install 'opencsi-twin[gym]'``)::

    import gymnasium, opencsi.workbench.gym
    env = gymnasium.make("opencsi/LineFollow-v0", render_mode="rgb_array")   # floor: bend-20cm

- observation: the two ground readings normalised by the start-up calibration (0 = black, 1 = white), and
  with ``measured_speeds=True`` the two measured wheel speeds / 500; float32.
- action: the two wheel targets. With ``normalised_actions=True`` (the default) each in ``[-1, 1]``, scaled
  by 500 inside to Thymio units (Stable-Baselines3's advice for a Box action: a symmetric, normalised
  range; a Gaussian policy starts with unit spread, which over a ±500 box is all clipping); with
  ``normalised_actions=False`` in Thymio units, ``[-500, 500]``. Rounded to integers either way.
- reward per step: progress of the point between the sensors along the tape in cm, minus
  ``cross_track_weight`` times its cross-track error in cm times the step's seconds while the sample is
  scored; along-track, cross-track and "scored" are the workbench's one definition
  (:class:`~opencsi.workbench.drive.Projector`, :func:`~opencsi.workbench.drive.on_line`), so the reward's
  cross-track is the one ``opencsi follow`` reports.
- terminated at the line's end, or when that point is ``LOST_M`` from the tape (lost); truncated after
  ``max_episode_s`` (default: the line at a third of the base speed).
- one step is ``action_period_s`` (default 0.1 s: one ground-sensor update, 10 Hz) of simulated time.
- floors: a built-in floor by name or a floor file (``floor=``, as ``opencsi follow --floor``: every
  suite floor, ``curve``, a painted floor's TOML, ...), or any config file (``config=``); with neither,
  :data:`DEFAULT_FLOOR` (a bend: a straight line is finished by a constant action); ``line=None`` draws a line
  of the floor per episode. Seeded: ``reset(seed=...)`` seeds the line choice and the twin's noise.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from opencsi.parts.robot import MOTOR_TARGET_LIMIT
from opencsi.workbench.drive import LOST_M, Projector, calibrate, driving_config, on_line

ENV_ID = "opencsi/LineFollow-v0"
#: the floor of an environment made with neither ``config`` nor ``floor``: a 90° bend of 20 cm radius
#: between straights (the follower suite's), which a constant action does not finish
DEFAULT_FLOOR = "bend-20cm"


class LineFollowEnv(gym.Env):
    """Follow one taped line of a floor in the twin (see the module)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        config: Any = None,
        floor: str | None = None,
        line: int | None = 0,
        robot_url: str = "sim://",
        render_mode: str | None = None,
        measured_speeds: bool = False,
        action_period_s: float = 0.1,
        max_episode_s: float | None = None,
        cross_track_weight: float = 1.0,
        normalised_actions: bool = True,
    ) -> None:
        from opencsi.config import Config, load_config

        if floor is None and config is None:
            floor = DEFAULT_FLOOR
        if floor is not None:
            from opencsi.core.paths import resolve
            from opencsi.errors import ConfigError

            try:
                floor_path = resolve("floor", floor)
            except ConfigError as exc:
                raise ValueError(str(exc)) from None
            if isinstance(config, Config):  # a built config: its floor replaced, its survey kept
                config = dataclasses.replace(config, floor=load_config(None, floor=floor_path).floor)
            else:
                config = load_config(config, floor=floor_path, environ={})
        elif not isinstance(config, Config):
            config = load_config(config, environ={})
        config = dataclasses.replace(config, robot=dataclasses.replace(config.robot, url=robot_url))
        self.config = driving_config(config)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}; supported: {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.line = line
        self.measured_speeds = measured_speeds
        self.action_period_s = float(action_period_s)
        self.cross_track_weight = float(cross_track_weight)
        n = 4 if measured_speeds else 2
        low = np.array([0, 0, -1.2, -1.2][:n], dtype=np.float32)
        high = np.array([1, 1, 1.2, 1.2][:n], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.normalised_actions = bool(normalised_actions)
        #: Thymio units per unit of action
        self.action_scale = float(MOTOR_TARGET_LIMIT) if self.normalised_actions else 1.0
        lim = 1.0 if self.normalised_actions else float(MOTOR_TARGET_LIMIT)
        self.action_space = spaces.Box(-lim, lim, shape=(2,), dtype=np.float32)
        v_m_s = max(self.config.survey.speed, 1) * self.config.robot.speed_mm_s_per_unit / 1000.0
        lengths = [Projector(np.asarray(ln.points)).length_m for ln in self.config.floor.lines]
        self.max_episode_s = max_episode_s or 3.0 * (max(lengths) + 0.1) / v_m_s
        self._rig = None
        self._cal = None
        self._renderer = None

    # ---------------------------------------------------------------------------------------- gym API

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        from opencsi.acquisition.survey import line_start_pose
        from opencsi.registry import make_rig

        if self._rig is None:
            self._rig = make_rig(self.config)
            self._cal = calibrate(self._rig, self.config)
        n_lines = len(self.config.floor.lines)
        idx = int(self.np_random.integers(n_lines)) if self.line is None else int(self.line) % n_lines
        self._index = idx
        pts = np.asarray(self.config.floor.lines[idx].points, dtype=np.float64)
        self._proj = Projector(pts)
        world = self._rig.world
        if world is not None and hasattr(world, "seed"):
            world.seed = int(self.np_random.integers(2**31 - 1))  # the twin's noise of this episode
        self._rig.robot.place(line_start_pose(pts, self.config.robot.ground_sensor_x_m))
        self._t0 = self._rig.clock.now()
        self._steps = 0
        self._along, self._cross = self._measure()
        self._trail: list[tuple[float, float]] = []
        return self._obs(), self._info()

    def step(self, action):
        a = np.asarray(action, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action {action!r} is not two finite targets")
        a = a * self.action_scale
        lim = MOTOR_TARGET_LIMIT
        left, right = (int(round(min(max(v, -lim), lim))) for v in a)
        rig = self._rig
        rig.robot.set_targets(left, right)
        rig.clock.sleep(self.action_period_s)
        self._steps += 1
        along, cross = self._measure()
        progress_cm = 100.0 * (along - self._along)
        scored = on_line(along, self._proj.length_m)
        reward = progress_cm - scored * self.cross_track_weight * 100.0 * abs(cross) * self.action_period_s
        self._along, self._cross = along, cross
        terminated = bool(along >= self._proj.length_m or abs(cross) > LOST_M)
        truncated = bool(not terminated and self._steps * self.action_period_s >= self.max_episode_s)
        if terminated or truncated:
            rig.robot.stop()
        return self._obs(), float(reward), terminated, truncated, self._info()

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from opencsi.workbench.video import VideoRecorder

        if self._renderer is None:
            self._renderer = VideoRecorder(".", "env", width=320, height=240)
        p = self._rig.robot.truth()
        self._trail.append((p.x_m, p.y_m))
        self._renderer._trail = self._trail
        frame = self._renderer.frame(self._rig, p.x_m, p.y_m, p.yaw_rad)
        self._renderer._overlay(frame, self._steps * self.action_period_s, self._cross)
        return frame

    def close(self) -> None:
        if self._rig is not None:
            self._rig.close()
            self._rig = None

    # ---------------------------------------------------------------------------------------- helpers

    def _measure(self) -> tuple[float, float]:
        truth = self._rig.robot.truth()
        if truth is None:
            raise RuntimeError("LineFollow-v0 needs a world that knows the true pose (the twin)")
        sx, sy = truth.offset(self.config.robot.ground_sensor_x_m)
        return self._proj.project(sx, sy)

    def _obs(self) -> np.ndarray:
        g = self._rig.robot.ground()
        nl, nr = self._cal.normalise(g)
        obs = [nl, nr]
        if self.measured_speeds:
            sp = self._rig.robot.speeds()
            obs += [min(max(sp.left / 500.0, -1.2), 1.2), min(max(sp.right / 500.0, -1.2), 1.2)]
        return np.asarray(obs, dtype=np.float32)

    def _info(self) -> dict[str, Any]:
        return {
            "line": self._index,
            "along_m": self._along,
            "cross_track_m": self._cross,
            "line_length_m": self._proj.length_m,
            "t_s": round(self._steps * self.action_period_s, 9),
        }


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="opencsi.workbench.gym:LineFollowEnv")
