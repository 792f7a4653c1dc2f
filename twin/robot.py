"""The PyBullet Thymio II as a :class:`~opencsi.rig.Robot` (``url = "sim://"``).

The body is ``assets/thymio/thymio.urdf`` (two velocity-driven wheels, a frictionless caster) on the
world's floor. Parameters come from ``assets/thymio/twin.toml`` (each with its source; several fitted to
the real robot by :mod:`twin.vicon`).

Motors, every 10 ms motor tick (firmware motor.c: 100 Hz):
  target (Thymio units) -> saturation -> times ``1 + U(-0.027, 0.027)`` (Enki's noise) -> the on-robot PI
  loop on a first-order motor -> the wheel's angular velocity in PyBullet. The measured speed is the
  wheel's true speed averaged over 40 ms (back-EMF), times a per-wheel measurement gain, plus white noise,
  in Thymio units: the source of odometry error, fitted to the real robot.

Ground sensors, every 100 ms (``prox`` event: 10 Hz): :class:`twin.sensors.GroundSensorModel` at the
true pose, over the floor's reflectance raster.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from opencsi.config import Config
from opencsi.paths import ASSETS
from opencsi.rig import Clock, Pose2D, Robot
from twin.sensors import GroundSensorModel, GroundSensorParams
from twin.world import PyBulletWorld

URDF = ASSETS / "thymio" / "thymio.urdf"
#: the axle stands one wheel radius above the floor (ros-thymio URDF: 22 mm)
AXLE_HEIGHT_M = 0.022
#: PyBullet's rolling radius of the wheel (21 mm cylinder + 1 mm collision margin; README)
WHEEL_RADIUS_M = 0.022


def ground_params_from_table(t: dict[str, Any]) -> GroundSensorParams:
    """:class:`GroundSensorParams` from the ``[ground]`` table of ``twin.toml``."""
    return GroundSensorParams(
        x_m=float(t["x_m"]), y_m=float(t["y_m"]), patch_m=float(t["patch_m"]),
        spatial_sd_m=float(t["spatial_sd_m"]), centre=float(t["centre"]), slope=float(t["slope"]),
        gain=(float(t["gain"][0]), float(t["gain"][1])), offset=(float(t["offset"][0]), float(t["offset"][1])),
        noise_sd=float(t["noise_sd"]), rate_hz=float(t["rate_hz"]),
        rescale_ref=None if t.get("rescale_ref") is None else float(t["rescale_ref"]),
    )


class MotorModel:
    """Both wheels' speed loop: targets -> actual wheel surface speeds (m/s), and measured speeds (units).

    Pure numpy and stateful; one :meth:`tick` per 10 ms motor event.

    Args:
        table: the ``[motor]`` table of ``twin.toml``.
        rng: source of the speed and measurement noise.
    """

    def __init__(self, table: dict[str, Any], rng: np.random.Generator) -> None:
        self.scale_m_s = float(table["speed_mm_s_per_unit"]) / 1000.0
        self.saturation_units = float(table["saturation_units"])
        self.noise_uniform = float(table["noise_uniform"])
        self.dt_s = 1.0 / float(table["rate_hz"])
        self.tau_s = float(table["motor_time_constant_s"])
        self.kp = float(table["pi_kp"])
        self.ki = float(table["pi_ki"])
        self.measure_gain = np.asarray(table["measure_gain"], dtype=np.float64)
        self.measure_noise_units = float(table["measure_noise_units"])
        self.window = max(int(round(float(table["measure_window_s"]) / self.dt_s)), 1)
        self.rng = rng
        self.targets = np.zeros(2)
        self.speed_m_s = np.zeros(2)       # the motor's actual wheel surface speed
        self.integral = np.zeros(2)
        self.history = np.zeros((self.window, 2))
        self.measured_units = (0, 0)

    def tick(self, wheel_speed_m_s: np.ndarray | None = None) -> np.ndarray:
        """Advance the speed loop one motor tick; returns the commanded wheel surface speeds ``[2]`` m/s.

        Args:
            wheel_speed_m_s: the wheels' speeds the physics reports (for the measurement); defaults to the
                motor's own speed.
        """
        goal = np.clip(self.targets, -self.saturation_units, self.saturation_units) * self.scale_m_s
        goal = goal * (1.0 + self.rng.uniform(-self.noise_uniform, self.noise_uniform, size=2))
        err = goal - self.speed_m_s
        self.integral += err * self.dt_s
        drive = goal + self.kp * err + self.ki * self.integral   # PI output as the motor's set speed
        drive = np.clip(drive, -self.saturation_units * self.scale_m_s, self.saturation_units * self.scale_m_s)
        self.speed_m_s = self.speed_m_s + (self.dt_s / self.tau_s) * (drive - self.speed_m_s)
        if not self.targets.any() and np.all(np.abs(self.speed_m_s) < 1e-5):
            self.speed_m_s[:] = 0.0
            self.integral[:] = 0.0
        seen = self.speed_m_s if wheel_speed_m_s is None else np.asarray(wheel_speed_m_s, dtype=np.float64)
        self.history = np.roll(self.history, -1, axis=0)
        self.history[-1] = seen
        mean_units = self.history.mean(axis=0) / self.scale_m_s
        meas = self.measure_gain * mean_units + self.rng.normal(0.0, self.measure_noise_units, size=2)
        self.measured_units = (int(round(meas[0])), int(round(meas[1])))
        return self.speed_m_s.copy()

    def at_rest(self) -> bool:
        return not self.targets.any() and not self.speed_m_s.any()

    def rest_reading(self) -> tuple[int, int]:
        """A measured-speed reading of still wheels (measurement noise only)."""
        self.history[:] = 0.0
        meas = self.rng.normal(0.0, self.measure_noise_units, size=2)
        self.measured_units = (int(round(meas[0])), int(round(meas[1])))
        return self.measured_units


class ThymioBody:
    """The Thymio in a :class:`PyBulletWorld`: URDF body, motor model, ground sensors (an actor)."""

    def __init__(self, world: PyBulletWorld, pose: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> None:
        self.world = world
        p = world.p
        self.body_id = p.loadURDF(str(URDF), [pose.x_m, pose.y_m, AXLE_HEIGHT_M],
                                  p.getQuaternionFromEuler([0, 0, pose.yaw_rad]))
        names = {p.getJointInfo(self.body_id, j)[1].decode(): j for j in range(p.getNumJoints(self.body_id))}
        self.wheel_joints = (names["left_wheel_joint"], names["right_wheel_joint"])
        info = p.getDynamicsInfo(self.body_id, -1)
        self._inertial_pos = np.asarray(info[3])
        self._inertial_orn = info[4]
        rng_motor, rng_ground = (np.random.default_rng(s) for s in world.seed_sequence.spawn(2))
        self.motor = MotorModel(world.params["motor"], rng_motor)
        self.max_torque_nm = float(world.params["motor"]["max_torque_nm"])
        self.ground_params = ground_params_from_table(world.params["ground"])
        refl = world.floor.raster.astype(np.float32) / 255.0
        corner = (world.floor.origin_m[0] - 0.5 * world.floor.resolution_m,
                  world.floor.origin_m[1] - 0.5 * world.floor.resolution_m)
        self.ground_model = GroundSensorModel(refl, corner, world.floor.resolution_m, self.ground_params,
                                              rng_ground)
        self.ground_period_s = 1.0 / self.ground_params.rate_hz
        self._ground_tick = -1
        self.ground_value = (0, 0)
        self._update_ground(world.now_s)
        world.actors.append(self)

    # ------------------------------------------------------------------------------------------ pose

    def pose(self) -> Pose2D:
        """The axle midpoint's true pose on the floor."""
        p = self.world.p
        com, orn = p.getBasePositionAndOrientation(self.body_id)
        inv_pos, inv_orn = p.invertTransform(self._inertial_pos.tolist(), self._inertial_orn)
        pos, orn_l = p.multiplyTransforms(com, orn, inv_pos, inv_orn)
        yaw = p.getEulerFromQuaternion(orn_l)[2]
        return Pose2D(float(pos[0]), float(pos[1]), float(yaw))

    def place(self, pose: Pose2D) -> None:
        """Teleport with the wheels stopped and the motor loop reset."""
        p = self.world.p
        orn = p.getQuaternionFromEuler([0, 0, pose.yaw_rad])
        com, _ = p.multiplyTransforms([pose.x_m, pose.y_m, AXLE_HEIGHT_M], orn,
                                      self._inertial_pos.tolist(), self._inertial_orn)
        p.resetBasePositionAndOrientation(self.body_id, com, orn)
        p.resetBaseVelocity(self.body_id, [0, 0, 0], [0, 0, 0])
        for j in self.wheel_joints:
            p.resetJointState(self.body_id, j, 0.0, 0.0)
            p.setJointMotorControl2(self.body_id, j, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                    force=self.max_torque_nm)
        self.motor.targets[:] = 0.0
        self.motor.speed_m_s[:] = 0.0
        self.motor.integral[:] = 0.0
        self.motor.rest_reading()
        # a fresh sensor reading at the new place on the next read
        self._ground_tick = -1
        self._update_ground(self.world.now_s)

    # ----------------------------------------------------------------------------------------- actor

    def before_step(self, t_s: float) -> None:
        p = self.world.p
        states = p.getJointStates(self.body_id, list(self.wheel_joints))
        wheel_m_s = np.array([s[1] for s in states]) * WHEEL_RADIUS_M
        cmd = self.motor.tick(wheel_m_s)
        for j, v in zip(self.wheel_joints, cmd, strict=True):
            p.setJointMotorControl2(self.body_id, j, p.VELOCITY_CONTROL, targetVelocity=float(v) / WHEEL_RADIUS_M,
                                    force=self.max_torque_nm)

    def after_step(self, t_s: float) -> None:
        self._update_ground(t_s)

    def at_rest(self) -> bool:
        if not self.motor.at_rest():
            return False
        lin, ang = self.world.p.getBaseVelocity(self.body_id)
        return max(abs(v) for v in (*lin, *ang)) < 1e-4

    def skipped(self, t_s: float) -> None:
        if int(t_s / self.ground_period_s + 1e-9) != self._ground_tick:
            self.motor.rest_reading()
        self._update_ground(t_s)

    def _update_ground(self, t_s: float) -> None:
        tick = int(math.floor(t_s / self.ground_period_s + 1e-9))
        if tick != self._ground_tick:
            self._ground_tick = tick
            pose = self.pose()
            self.ground_value = self.ground_model.read(np.array([pose.x_m, pose.y_m, pose.yaw_rad]))


class PyBulletRobot(Robot):
    """The PyBullet Thymio behind the :class:`~opencsi.rig.Robot` seam.

    ``speed_scale_mm_s_per_unit`` is the twin's true scale (what the contract suite checks motion
    against); the host's odometry uses its own configured scale, as on a real robot.
    """

    def __init__(self, clock: Clock, world: PyBulletWorld, pose: Pose2D = Pose2D(0.0, 0.0, 0.0)) -> None:
        super().__init__(clock)
        self.world = world
        self.body = ThymioBody(world, pose)
        self.speed_scale_mm_s_per_unit = self.body.motor.scale_m_s * 1000.0

    @classmethod
    def from_config(cls, config: Config, *, clock: Clock, world: PyBulletWorld | None = None,
                    robot=None) -> PyBulletRobot:
        if world is None:
            world = PyBulletWorld.from_config(config)
        first = world.floor.lines[0]
        d = first[1] - first[0]
        yaw = math.atan2(d[1], d[0])
        return cls(clock, world, Pose2D(float(first[0][0]) - 0.2 * math.cos(yaw),
                                        float(first[0][1]) - 0.2 * math.sin(yaw), yaw))

    def _read_ground(self) -> tuple[int, int]:
        return self.body.ground_value

    def _write_targets(self, left: int, right: int) -> None:
        self.body.motor.targets[:] = (left, right)

    def _read_speeds(self) -> tuple[int, int]:
        return self.body.motor.measured_units

    def _truth(self) -> Pose2D:
        return self.body.pose()

    def _place(self, pose: Pose2D) -> None:
        self.body.place(pose)

    def _close(self) -> None:
        self.body.motor.targets[:] = 0.0
