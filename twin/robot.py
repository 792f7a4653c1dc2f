"""The PyBullet Thymio II as a :class:`~opencsi.parts.robot.Robot` (``url = "sim://"``).

The body is ``assets/thymio/thymio.urdf`` (two velocity-driven wheels, a frictionless caster) on the
world's floor. Parameters come from ``assets/thymio/twin.toml`` (each with its source; several fitted to
the real robot by :mod:`studies.thymio_vicon`).

Motors, every 10 ms motor tick (firmware motor.c: 100 Hz):
  target (Thymio units) -> saturation -> times ``1 + U(-0.027, 0.027)`` (Enki's noise) -> the on-robot PI
  loop on a first-order motor -> the wheel's angular velocity in PyBullet. The measured speed is the
  wheel's true speed times a per-wheel measurement gain plus white noise (back-EMF), averaged over 40 ms,
  in Thymio units: the source of odometry error, fitted to the real robot.

Ground sensors, every 100 ms (``prox`` event: 10 Hz): :class:`opencsi.twin.sensors.GroundSensorModel` at the
true pose, over the floor's reflectance raster.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from opencsi.config import Config
from opencsi.core.paths import asset
from opencsi.core.thymio import GEOMETRY
from opencsi.parts.clock import BuildContext, Clock
from opencsi.parts.robot import MOTOR_TARGET_LIMIT, GroundReading, Pose2D, Robot, WheelSpeeds
from opencsi.twin.sensors import GroundSensorModel, GroundSensorParams, blur_reflectance
from opencsi.twin.world import PyBulletWorld

URDF = asset("thymio/thymio.urdf")
#: the axle stands one wheel radius above the floor (ros-thymio URDF: 22 mm)
AXLE_HEIGHT_M = GEOMETRY.axle_height_m
ORIGIN = Pose2D(0.0, 0.0, 0.0)
#: the wheel's rolling radius (ros-thymio URDF; the collision sphere has exactly this radius)
WHEEL_RADIUS_M = GEOMETRY.wheel_radius_m
#: whether PyBullet takes the URDF's inertia tensors (``URDF_USE_INERTIA_FROM_FILE``) rather than
#: computing them from the collision shapes (decided by the Vicon spins: assets/thymio/README.md)
USE_URDF_INERTIA = False
#: with zero targets, a motor slower than this has stopped (0.3 Thymio units)
REST_SPEED_M_S = 1e-4
#: with the motors stopped, a body slower than this (m/s or rad/s) is put at rest
SETTLE_SPEED_M_S = 5e-3


def ground_params_from_table(t: dict[str, Any]) -> GroundSensorParams:
    """:class:`GroundSensorParams` from the ``[ground]`` table of ``twin.toml``."""
    return GroundSensorParams(
        x_m=GEOMETRY.ground_sensor_x_m,
        y_m=GEOMETRY.ground_sensor_y_m,
        patch_m=float(t["patch_m"]),
        spatial_sd_m=float(t["spatial_sd_m"]),
        centre=float(t["centre"]),
        slope=float(t["slope"]),
        gain=(float(t["gain"][0]), float(t["gain"][1])),
        offset=(float(t["offset"][0]), float(t["offset"][1])),
        noise_sd=float(t["noise_sd"]),
        rate_hz=float(t["rate_hz"]),
        rescale_ref=None if t.get("rescale_ref") is None else float(t["rescale_ref"]),
    )


class MotorModel:
    """Both wheels' speed loop: targets -> actual wheel surface speeds (m/s), and measured speeds (units).

    Stateful, one :meth:`tick` per 10 ms motor event. Plain Python floats for the two wheels (numpy's
    per-call overhead on two-element arrays would cost more than the physics step); the noise comes from
    ``rng`` in blocks, so a given seed gives the same sequence whatever the block size.

    Turning, the measured speeds may carry a scrub and a slip (the study
    :func:`studies.thymio_vicon.odometry.hold_out` fits them to the real robot's spins; off unless the
    table sets ``turn_gain`` != 1 or ``turn_slip_sd`` > 0): the rotation they report is the wheels' true
    rotation times ``g (1 + s)``, ``g`` = ``turn_gain`` at a yaw rate of ``turn_gain_rate_rad_s`` and
    above (linear to 1 at rest), and their forward speed is off by
    ``turn_slip_forward_m_per_rad`` times the yaw rate times ``s / sd``, where ``s`` is an
    Ornstein-Uhlenbeck process over the turned angle (sd ``turn_slip_sd``, correlation angle
    ``turn_slip_corr_rad``). Only the measurement slips (the odometry drifts in spins as the real robot's
    does); the wheels' true motion, and so a follower's true trajectory, are unchanged. Its noise comes
    from ``slip_rng``, apart from the motor noise, so that the motor's sequence is the same with and
    without it.

    Args:
        table: the ``[motor]`` table of ``twin.toml``.
        rng: source of the speed and measurement noise.
        slip_rng: source of the turn slip's noise (default: a generator spawned from nothing, seed 0).
    """

    BLOCK = 4096
    CONVERT = 256

    def __init__(
        self, table: dict[str, Any], rng: np.random.Generator, slip_rng: np.random.Generator | None = None
    ) -> None:
        self.scale_m_s = float(table["speed_mm_s_per_unit"]) / 1000.0
        self.saturation_units = float(table["saturation_units"])
        self.noise_uniform = float(table["noise_uniform"])
        self.dt_s = 1.0 / float(table["rate_hz"])
        self.tau_s = float(table["motor_time_constant_s"])
        self.kp = float(table["pi_kp"])
        self.ki = float(table["pi_ki"])
        self.measure_gain = [float(g) for g in table["measure_gain"]]
        self.measure_noise_units = float(table["measure_noise_units"])
        self.window = max(int(round(float(table["measure_window_s"]) / self.dt_s)), 1)
        # per tick, computed once: the first-order motor's step factor, the speed limit (m/s) and the
        # measured speed per true speed (Thymio units per m/s)
        self._alpha = self.dt_s / self.tau_s
        self._lim = self.saturation_units * self.scale_m_s
        self._gain_units = (self.measure_gain[0] / self.scale_m_s, self.measure_gain[1] / self.scale_m_s)
        self.rng = rng
        self.turn_slip_sd = float(table.get("turn_slip_sd", 0.0))
        self.turn_slip_corr_rad = float(table.get("turn_slip_corr_rad", math.pi))
        self.turn_slip_forward_m_per_rad = float(table.get("turn_slip_forward_m_per_rad", 0.0))
        self.turn_gain = float(table.get("turn_gain", 1.0))
        self.turn_gain_rate_rad_s = float(table.get("turn_gain_rate_rad_s", 0.5))
        self._track_m = GEOMETRY.axle_track_m
        self.slip_rng = slip_rng if slip_rng is not None else np.random.default_rng(0)
        self.slip = 0.0
        self._slip_noise: list[float] = []
        self._slip_next = 0
        self.targets = [0.0, 0.0]
        self.speed_m_s = [0.0, 0.0]  # the motor's actual wheel surface speed
        self.integral = [0.0, 0.0]
        self.history: list[list[float]] = [[0.0, 0.0] for _ in range(self.window)]
        self.measured_units = (0, 0)
        self._noise: list[tuple[float, float, float, float]] = []
        self._next = 0
        self._block = np.zeros((0, 4))  # drawn at the first tick
        self._block_row = 0

    def _draw_block(self) -> None:
        """The next :data:`BLOCK` ticks' noise drawn, and its first rows made plain floats."""
        u = self.rng.uniform(-self.noise_uniform, self.noise_uniform, size=(self.BLOCK, 2))
        n = self.rng.normal(0.0, self.measure_noise_units, size=(self.BLOCK, 2))
        self._block = np.concatenate([u, n], axis=1)
        self._block_row = 0
        self._convert_noise()

    def _convert_noise(self) -> None:
        """The block's next :data:`CONVERT` rows as plain floats for :meth:`tick` (a line drives a few
        hundred ticks between placements, and a placement draws a fresh block: converting all of it
        would cost more than drawing it)."""
        if self._block_row >= len(self._block):
            self._draw_block()
            return
        r = self._block_row
        self._noise = self._block[r : r + self.CONVERT].tolist()
        self._block_row = r + self.CONVERT
        self._next = 0

    def set_targets(self, left: float, right: float) -> None:
        self.targets = [float(left), float(right)]

    def reset(self) -> None:
        """Wheels still, loop state cleared (a placement)."""
        self.targets = [0.0, 0.0]
        self.speed_m_s = [0.0, 0.0]
        self.integral = [0.0, 0.0]
        self.history = [[0.0, 0.0] for _ in range(self.window)]
        self.measured_units = (0, 0)
        self.slip = 0.0

    def tick(self, wheel_speed_m_s: tuple[float, float] | None = None) -> tuple[float, float]:
        """Advance the speed loop one motor tick; returns the commanded wheel surface speeds (m/s).

        Args:
            wheel_speed_m_s: the wheels' speeds the physics reports (for the measurement); defaults to the
                motor's own speed.

        Both wheels written out (no loop, no per-tick lists beyond the state's): this runs every physics
        step, and the same operations in the same order give the same floats as the loop did.
        """
        if self._next >= len(self._noise):
            self._convert_noise()
        nu0, nu1, nm0, nm1 = self._noise[self._next]
        self._next += 1
        sat = self.saturation_units
        scale = self.scale_m_s
        dt, kp, ki = self.dt_s, self.kp, self.ki
        alpha, lim = self._alpha, self._lim
        t0, t1 = self.targets
        s0, s1 = self.speed_m_s
        i0, i1 = self.integral
        # (clamps written as comparisons: min/max are calls, and this runs every physics step)
        # left wheel
        goal = (sat if t0 > sat else -sat if t0 < -sat else t0) * scale * (1.0 + nu0)
        err = goal - s0
        # a zero target brakes: the loop's integral is dropped (assumed firmware behaviour), so a
        # stopped wheel comes to rest within about 0.2 s instead of creeping on the integral's tail
        i0 = 0.0 if t0 == 0.0 else i0 + err * dt
        drive = goal + kp * err + ki * i0  # PI output: the motor's set speed
        drive = lim if drive > lim else -lim if drive < -lim else drive
        s0 += alpha * (drive - s0)
        # right wheel
        goal = (sat if t1 > sat else -sat if t1 < -sat else t1) * scale * (1.0 + nu1)
        err = goal - s1
        i1 = 0.0 if t1 == 0.0 else i1 + err * dt
        drive = goal + kp * err + ki * i1
        drive = lim if drive > lim else -lim if drive < -lim else drive
        s1 += alpha * (drive - s1)
        if t0 == 0.0 and t1 == 0.0 and abs(s0) < REST_SPEED_M_S and abs(s1) < REST_SPEED_M_S:
            s0 = s1 = i0 = i1 = 0.0
        self.speed_m_s = [s0, s1]
        self.integral = [i0, i1]
        if wheel_speed_m_s is None:
            seen0, seen1 = s0, s1
        else:
            seen0, seen1 = wheel_speed_m_s
        if self.turn_slip_sd > 0.0 or self.turn_gain != 1.0:
            seen0, seen1 = self._slipped(seen0, seen1)
        # back-EMF sample: gain times the true speed plus white noise, then the firmware's 40 ms average
        # (same low-frequency noise density as white noise of this sd on the readings: odometry sees the
        # fitted noise, a single reading about half of it)
        h0, h1 = self._hist
        del h0[0], h1[0]
        g0, g1 = self._gain_units
        h0.append(g0 * seen0 + nm0)
        h1.append(g1 * seen1 + nm1)
        w = self.window
        self.measured_units = (math.floor(sum(h0) / w + 0.5), math.floor(sum(h1) / w + 0.5))
        return s0, s1

    def _slipped(self, v0: float, v1: float) -> tuple[float, float]:
        """The wheel speeds (m/s) as the measurement sees them through the turn slip (see the class)."""
        if self._slip_next >= len(self._slip_noise):
            self._slip_noise = self.slip_rng.normal(size=self.BLOCK).tolist()
            self._slip_next = 0
        e = self._slip_noise[self._slip_next]
        self._slip_next += 1
        mean, half = 0.5 * (v0 + v1), 0.5 * (v1 - v0)
        rate = abs(2.0 * half / self._track_m)  # rad/s
        gain = 1.0 - (1.0 - self.turn_gain) * min(rate / self.turn_gain_rate_rad_s, 1.0)
        sd = self.turn_slip_sd
        fwd, s = mean, 0.0
        if sd > 0.0:
            a = math.exp(-rate * self.dt_s / self.turn_slip_corr_rad)
            s = a * self.slip + math.sqrt(max(1.0 - a * a, 0.0)) * sd * e
            self.slip = s
            fwd = mean + self.turn_slip_forward_m_per_rad * rate * s / sd
        h = half * gain * (1.0 + s)
        return fwd - h, fwd + h

    @property
    def history(self) -> list[list[float]]:
        """The back-EMF samples of the averaging window, oldest first: ``[[left, right], ...]``."""
        return [[a, b] for a, b in zip(*self._hist, strict=True)]

    @history.setter
    def history(self, rows: list[list[float]]) -> None:
        self._hist = ([float(r[0]) for r in rows], [float(r[1]) for r in rows])

    def at_rest(self) -> bool:
        return (
            self.targets[0] == 0.0
            and self.targets[1] == 0.0
            and self.speed_m_s[0] == 0.0
            and self.speed_m_s[1] == 0.0
        )


class ThymioBody:
    """The Thymio in a :class:`PyBulletWorld`: URDF body, motor model, ground sensors (an actor).

    The ground sensors refresh every ``rate_hz`` worth of physics steps, and everything random is drawn
    once per physics step: the simulation is a function of the commands and the steps run, not of idle
    time. Placing the robot (:meth:`place`) starts a new episode: the body is loaded afresh (no stale
    contacts) and the noise generators are re-seeded from the world's seed and the pose, so that driving
    a line from the same placement gives the same run.
    """

    def __init__(self, world: PyBulletWorld, pose: Pose2D = ORIGIN) -> None:
        self.world = world
        self.max_torque_nm = float(world.params["motor"]["max_torque_nm"])
        self.ground_params = params = ground_params_from_table(world.params["ground"])
        floor = world.floor
        corner = (floor.origin_m[0] - 0.5 * floor.resolution_m, floor.origin_m[1] - 0.5 * floor.resolution_m)

        def blur() -> np.ndarray:
            out = blur_reflectance(floor.raster.astype(np.float32) / 255.0, floor.resolution_m, params)
            out.setflags(write=False)  # shared by the floor's worlds
            return out

        blurred = floor.derived(("ground sensor patch", params.patch_m, params.spatial_sd_m), blur)
        self.ground_model = GroundSensorModel(
            None,
            corner,
            floor.resolution_m,
            params,
            np.random.default_rng(0),
            ambient=floor.ambient if floor.ambient_patches else None,
            blurred=blurred,
        )
        self.ground_every_steps = max(int(round(1.0 / (self.ground_params.rate_hz * world.time_step_s))), 1)
        self.body_id: int | None = None
        self.motor = MotorModel(world.params["motor"], np.random.default_rng(0))
        world.actors.append(self)
        self.place(pose)

    def _load(self, pose: Pose2D) -> None:
        p = self.world.p
        if self.body_id is not None:
            p.removeBody(self.body_id)
        self.body_id = p.loadURDF(
            str(URDF),
            [pose.x_m, pose.y_m, AXLE_HEIGHT_M],
            p.getQuaternionFromEuler([0, 0, pose.yaw_rad]),
            flags=p.URDF_USE_INERTIA_FROM_FILE if USE_URDF_INERTIA else 0,
        )
        names = {p.getJointInfo(self.body_id, j)[1].decode(): j for j in range(p.getNumJoints(self.body_id))}
        self.wheel_joints = (names["left_wheel_joint"], names["right_wheel_joint"])
        info = p.getDynamicsInfo(self.body_id, -1)
        self._inertial_pos = np.asarray(info[3])
        self._inertial_orn = info[4]
        # the axle frame from the centre of mass: constant, so inverted once; the URDF's inertial frame is
        # not rotated, so the axle's orientation is the body's and pose() rotates one offset in Python
        offset, orn = p.invertTransform(list(info[3]), info[4])
        if max(abs(orn[0]), abs(orn[1]), abs(orn[2])) > 1e-9:
            raise ValueError(
                f"{URDF}: base_link's inertial frame is rotated ({orn}); the twin assumes it is not"
            )
        self._com_to_axle = tuple(float(v) for v in offset)
        self._get_base_pose = p.getBasePositionAndOrientation
        for j in self.wheel_joints:
            p.setJointMotorControl2(
                self.body_id, j, p.VELOCITY_CONTROL, targetVelocity=0.0, force=self.max_torque_nm
            )
        # bound once: BulletClient's attribute lookup costs more than a motor tick
        self._get_joint_states = p.getJointStates
        self._set_motors = p.setJointMotorControlArray
        self._get_base_velocity = p.getBaseVelocity
        self._velocity_control = p.VELOCITY_CONTROL
        self._forces = (self.max_torque_nm, self.max_torque_nm)
        self.wheel_joints = list(self.wheel_joints)

    # ------------------------------------------------------------------------------------------ pose

    def pose(self) -> Pose2D:
        """The axle midpoint's true pose on the floor (queried once per physics step: the body moves
        only when the world steps)."""
        if self._pose_step == self._steps:
            return self._pose
        (cx, cy, _), (qx, qy, qz, qw) = self._get_base_pose(self.body_id)
        # the centre of mass plus the axle offset rotated by the body's quaternion (v + w t + u x t with
        # t = 2 u x v, u the quaternion's vector part); the heading as PyBullet's getEulerFromQuaternion
        # computes its yaw (in Python: two more C calls, multiplyTransforms and getEuler..., cost more).
        ox, oy, oz = self._com_to_axle
        tx, ty, tz = 2.0 * (qy * oz - qz * oy), 2.0 * (qz * ox - qx * oz), 2.0 * (qx * oy - qy * ox)
        x = cx + ox + qw * tx + (qy * tz - qz * ty)
        y = cy + oy + qw * ty + (qz * tx - qx * tz)
        yaw = math.atan2(2.0 * (qx * qy + qw * qz), qw * qw + qx * qx - qy * qy - qz * qz)
        self._pose = Pose2D(x, y, yaw)
        self._pose_step = self._steps
        return self._pose

    def place(self, pose: Pose2D) -> None:
        """Start a new episode at ``pose``: fresh body, wheels and motor loop at rest, noise re-seeded."""
        self._load(pose)
        key = [int(round(v * 1e6)) % (2**32) for v in (pose.x_m, pose.y_m, pose.yaw_rad)]
        seq = np.random.SeedSequence([int(self.world.seed), *key])
        # (spawn's children are numbered: the motor's and the ground's are the same with a third beside)
        rng_motor, rng_ground, rng_slip = (np.random.default_rng(s) for s in seq.spawn(3))
        self.motor = MotorModel(self.world.params["motor"], rng_motor, rng_slip)
        self.motor.reset()
        self.ground_model.rng = rng_ground
        self.ground_model.rescaler.running_max[:] = 0.0
        self._steps = 0
        self._pose_step = -1  # the cached pose is the old body's
        self._update_ground()

    # ----------------------------------------------------------------------------------------- actor

    def before_step(self) -> None:
        states = self._get_joint_states(self.body_id, self.wheel_joints)
        cmd0, cmd1 = self.motor.tick((states[0][1] * WHEEL_RADIUS_M, states[1][1] * WHEEL_RADIUS_M))
        self._set_motors(
            self.body_id,
            self.wheel_joints,
            self._velocity_control,
            targetVelocities=(cmd0 / WHEEL_RADIUS_M, cmd1 / WHEEL_RADIUS_M),
            forces=self._forces,
        )

    def after_step(self) -> None:
        self._steps += 1
        if self._steps % self.ground_every_steps == 0:
            self._update_ground()
        if self.motor.at_rest():
            self._settle()

    def run_steps(self, step, n: int) -> int:
        """:meth:`before_step`, ``step()`` and :meth:`after_step` up to ``n`` times, stopping before a step
        when the body is at rest (what the world's loop does for one actor); returns the steps run.

        The world's single-actor path: the same operations in the same order as the three calls, in one
        frame with the names bound once (this is the twin's hot loop: a suite runs it ~50,000 times).
        """
        body, joints, mode, forces = self.body_id, self.wheel_joints, self._velocity_control, self._forces
        get_states, set_motors = self._get_joint_states, self._set_motors
        motor = self.motor
        tick, motor_at_rest = motor.tick, motor.at_rest
        every, r = self.ground_every_steps, WHEEL_RADIUS_M
        done = 0
        while done < n:
            if motor_at_rest() and self.at_rest():  # (the motor's test first: it is the cheap one)
                break
            states = get_states(body, joints)
            cmd0, cmd1 = tick((states[0][1] * r, states[1][1] * r))
            set_motors(body, joints, mode, targetVelocities=(cmd0 / r, cmd1 / r), forces=forces)
            step()
            done += 1
            self._steps += 1
            if self._steps % every == 0:
                self._update_ground()
            if motor_at_rest():
                self._settle()
        return done

    def _settle(self) -> None:
        """With the motors stopped and still: a body slower than ``SETTLE_SPEED_M_S`` is put at rest."""
        lin, ang = self._get_base_velocity(self.body_id)
        if max(abs(v) for v in (*lin, *ang)) < SETTLE_SPEED_M_S:
            # stopped motors hold the wheels: the body comes to rest (and the world stops stepping)
            p = self.world.p
            p.resetBaseVelocity(self.body_id, [0, 0, 0], [0, 0, 0])
            for j in self.wheel_joints:
                p.resetJointState(self.body_id, j, p.getJointState(self.body_id, j)[0], 0.0)
            self.motor.measured_units = (0, 0)  # still wheels give no back-EMF

    def at_rest(self) -> bool:
        if not self.motor.at_rest():
            return False
        lin, ang = self._get_base_velocity(self.body_id)
        return max(abs(v) for v in (*lin, *ang)) < 1e-4

    def _update_ground(self) -> None:
        pose = self.pose()
        self.ground_value = self.ground_model.read_xy(pose.x_m, pose.y_m, pose.yaw_rad)


class PyBulletRobot(Robot):
    """The PyBullet Thymio behind the :class:`~opencsi.parts.robot.Robot` seam.

    ``speed_scale_mm_s_per_unit`` is the twin's true scale (what the contract suite checks motion
    against); the host's odometry uses its own configured scale, as on a real robot.
    """

    def __init__(self, clock: Clock, world: PyBulletWorld, pose: Pose2D = ORIGIN) -> None:
        super().__init__(clock)
        self.world = world
        self.body = ThymioBody(world, pose)
        self.speed_scale_mm_s_per_unit = self.body.motor.scale_m_s * 1000.0

    world_class = "opencsi.twin.world:PyBulletWorld"
    #: a placement loads the body afresh and re-seeds the noise from the world's seed and the pose, and
    #: the world counts time in whole microseconds: the same placement and commands give the same run
    repeatable = True

    @classmethod
    def from_config(cls, config: Config, ctx: BuildContext) -> PyBulletRobot:
        """On the rig's world (a fresh one from the config when the context has none), before the first
        line's start."""
        world = ctx.world if ctx.world is not None else PyBulletWorld.from_config(config)
        clock = ctx.clock
        first = world.floor.lines[0]
        d = first[1] - first[0]
        yaw = math.atan2(d[1], d[0])
        return cls(
            clock,
            world,
            Pose2D(float(first[0][0]) - 0.2 * math.cos(yaw), float(first[0][1]) - 0.2 * math.sin(yaw), yaw),
        )

    def ground(self) -> GroundReading:
        """:meth:`Robot.ground` in one call (read every loop step)."""
        if self._closed:
            self._check_open("ground")
        left, right = self.body.ground_value
        return GroundReading(int(left), int(right), self.clock.now())

    def set_targets(self, left: float, right: float) -> None:
        """:meth:`Robot.set_targets` in one call for two in-range ints (what the guard lets through, set
        every loop step): the motor's targets written as :meth:`MotorModel.set_targets` writes them;
        anything else takes the general path (its checks and errors)."""
        if (
            type(left) is int
            and type(right) is int
            and -MOTOR_TARGET_LIMIT <= left <= MOTOR_TARGET_LIMIT
            and -MOTOR_TARGET_LIMIT <= right <= MOTOR_TARGET_LIMIT
            and not self._closed
        ):
            self.body.motor.targets = [float(left), float(right)]
            self._targets = (left, right)
        else:
            super().set_targets(left, right)

    def speeds(self) -> WheelSpeeds:
        """:meth:`Robot.speeds` in one call (read every loop step)."""
        if self._closed:
            self._check_open("speeds")
        left, right = self.body.motor.measured_units
        return WheelSpeeds(int(left), int(right), self.clock.now())

    def truth(self) -> Pose2D:
        """:meth:`Robot.truth` in one call (read every loop step)."""
        if self._closed:
            self._check_open("truth")
        return self.body.pose()

    def _read_ground(self) -> tuple[int, int]:
        return self.body.ground_value

    def _write_targets(self, left: int, right: int) -> None:
        self.body.motor.set_targets(left, right)

    def _read_speeds(self) -> tuple[int, int]:
        return self.body.motor.measured_units

    def _truth(self) -> Pose2D:
        return self.body.pose()

    def _place(self, pose: Pose2D) -> None:
        self.body.place(pose)

    def _close(self) -> None:
        self.body.motor.set_targets(0, 0)
