"""The ideal kinematic Thymio: exact differential drive over the floor's tape raster, no physics, no noise.

A real backend (real ground-sensor readings computed from the tape layout), fast enough for unit tests of
everything above the :class:`~opencsi.parts.robot.Robot` seam. The wheels follow their targets instantly; the
measured speeds are the targets; the pose integrates the exact arc of a differential drive.
"""

from __future__ import annotations

import math

import numpy as np

from opencsi.config import Config
from opencsi.core.thymio import GEOMETRY
from opencsi.parts.clock import BuildContext, Clock
from opencsi.parts.robot import Pose2D, Robot
from opencsi.twin.floor import Floor
from opencsi.twin.sensors import subtract_ambient

#: ground sensors 72 mm ahead of the axle midpoint, ±11.5 mm to the sides (assets/thymio/twin.toml [geometry])
GROUND_SENSOR_X_M = GEOMETRY.ground_sensor_x_m
GROUND_SENSOR_Y_M = GEOMETRY.ground_sensor_y_m
#: Enki's ground-sensor response levels on white and black (docs/reference.md, "Thymio II")
WHITE_DELTA = 938
BLACK_DELTA = 77
#: Enki's ground sensor sees a Gaussian-weighted patch with 0.4 cm spatial sd (docs/reference.md, "Thymio II")
PATCH_SD_M = 0.004


def _patch_kernel(sd_m: float, n: int = 7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (x, y) in metres and normalised Gaussian weights of an ``n × n`` patch over ±2 sd."""
    u = np.linspace(-2 * sd_m, 2 * sd_m, n)
    dx, dy = np.meshgrid(u, u)
    w = np.exp(-(dx**2 + dy**2) / (2 * sd_m**2))
    return dx.ravel(), dy.ravel(), (w / w.sum()).ravel()


class IdealWorld:
    """A floor, one kinematic robot state, and simulated time."""

    def __init__(self, floor: Floor, wheel_base_m: float, speed_mm_s_per_unit: float) -> None:
        self.floor = floor
        self.wheel_base_m = wheel_base_m
        self.speed_m_s_per_unit = speed_mm_s_per_unit / 1000.0
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.targets = (0, 0)
        self._now_s = 0.0
        self._kernel = _patch_kernel(PATCH_SD_M)

    @classmethod
    def from_config(cls, config: Config) -> IdealWorld:
        return cls(
            Floor.from_config(config.floor), config.robot.wheel_base_m, config.robot.speed_mm_s_per_unit
        )

    @property
    def now_s(self) -> float:
        return self._now_s

    def advance(self, dt_s: float) -> None:
        """Move the robot along the exact arc its wheel speeds give for ``dt_s`` seconds."""
        vl = self.targets[0] * self.speed_m_s_per_unit
        vr = self.targets[1] * self.speed_m_s_per_unit
        v = 0.5 * (vl + vr)
        w = (vr - vl) / self.wheel_base_m
        p = self.pose
        if abs(w) < 1e-12:
            x = p.x_m + v * dt_s * math.cos(p.yaw_rad)
            y = p.y_m + v * dt_s * math.sin(p.yaw_rad)
        else:
            r = v / w
            yaw1 = p.yaw_rad + w * dt_s
            x = p.x_m + r * (math.sin(yaw1) - math.sin(p.yaw_rad))
            y = p.y_m - r * (math.cos(yaw1) - math.cos(p.yaw_rad))
        yaw = math.remainder(p.yaw_rad + w * dt_s, math.tau)
        self.pose = Pose2D(x, y, yaw)
        self._now_s += dt_s

    def ground_delta(self) -> tuple[int, int]:
        """``prox.ground.delta`` of the left and right sensor at the current pose."""
        dx, dy, w = self._kernel
        out = []
        for side in (+1, -1):  # left is +y in the robot frame
            cx, cy = self.pose.offset(GROUND_SENSOR_X_M, side * GROUND_SENSOR_Y_M)
            refl = float(np.dot(w, self.floor.reflectance(cx + dx, cy + dy)))
            delta = BLACK_DELTA + (WHITE_DELTA - BLACK_DELTA) * refl
            amb = self.floor.ambient(np.array([cx, cy]))
            out.append(int(round(float(subtract_ambient(np.float64(delta), amb)))))
        return out[0], out[1]

    def close(self) -> None:
        """Nothing to release."""


class IdealRobot(Robot):
    """The kinematic Thymio as a :class:`~opencsi.parts.robot.Robot` (``url = "sim://ideal"``)."""

    def __init__(self, clock: Clock, world: IdealWorld) -> None:
        super().__init__(clock)
        self.world = world
        self.speed_scale_mm_s_per_unit = world.speed_m_s_per_unit * 1000.0

    world_class = "opencsi.twin.ideal:IdealWorld"

    @classmethod
    def from_config(cls, config: Config, ctx: BuildContext) -> IdealRobot:
        world = ctx.world if ctx.world is not None else IdealWorld.from_config(config)
        return cls(ctx.clock, world)

    def _read_ground(self) -> tuple[int, int]:
        return self.world.ground_delta()

    def _write_targets(self, left: int, right: int) -> None:
        self.world.targets = (left, right)

    def _read_speeds(self) -> tuple[int, int]:
        return self.world.targets

    def _truth(self) -> Pose2D:
        return self.world.pose

    def _place(self, pose: Pose2D) -> None:
        self.world.pose = pose
