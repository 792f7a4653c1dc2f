"""The robot seam: a differential-drive robot with two ground IR sensors (a Thymio II, real or simulated).

What it must do: read both ground sensors (``prox.ground.delta``, 0..1023, stamped by the rig's clock), set
both wheel targets at once (Thymio units, clipped to ±500), read the measured wheel speeds, stop, close;
optionally report its true pose (:meth:`Robot.truth`) where a world knows it. A backend subclasses
:class:`Robot` and overrides five small hooks (``_read_ground``, ``_write_targets``, ``_read_speeds``,
``_place``, optionally ``_truth``); the base owns the time stamps, the argument checks and the lifecycle.
Who calls it: the survey and the workbench, through a :class:`~opencsi.parts.rig.Rig` built by
:func:`opencsi.registry.make_rig` from ``[robot] url`` (its scheme, :data:`SCHEMES`) or ``[robot] kind``.
Its checker: :func:`opencsi.testing.check_robot`. Units are in the names.
"""

from __future__ import annotations

import abc
import dataclasses
import logging
import math
from typing import Any, ClassVar
from urllib.parse import urlsplit

from opencsi.core.lifecycle import Closeable
from opencsi.parts.clock import BuildContext, Clock, construct_from_context
from opencsi.parts.declaration import Declaration

log = logging.getLogger(__name__)

#: Aseba values are signed 16-bit (docs/reference.md, "Aseba protocol")
INT16_MIN, INT16_MAX = -32768, 32767
#: ``prox.ground.delta`` range (Thymio API: reflected - ambient, 0..1023)
GROUND_DELTA_MAX = 1023
#: Thymio motor targets beyond ±500 are clipped by the firmware (Thymio API: motor.*.target -500..500)
MOTOR_TARGET_LIMIT = 500


@dataclasses.dataclass(frozen=True, slots=True)
class Pose2D:
    """A planar pose on the floor: position in metres, heading in radians (counter-clockwise from +x)."""

    x_m: float
    y_m: float
    yaw_rad: float = 0.0

    def offset(self, forward_m: float, left_m: float = 0.0) -> tuple[float, float]:
        """The floor point ``forward_m`` ahead and ``left_m`` to the left of this pose, in metres."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return (self.x_m + c * forward_m - s * left_m, self.y_m + s * forward_m + c * left_m)


@dataclasses.dataclass(frozen=True, slots=True)
class GroundReading:
    """The two ground IR sensors' ``prox.ground.delta`` (0..1023, dark = low) stamped by the rig's clock."""

    left: int
    right: int
    t_s: float


@dataclasses.dataclass(frozen=True, slots=True)
class WheelSpeeds:
    """Measured (or commanded) wheel speeds in Thymio units (≈0.33 mm/s each), stamped by the clock."""

    left: int
    right: int
    t_s: float


def _check_target(name: str, value: object) -> int:
    if type(value) is int and -MOTOR_TARGET_LIMIT <= value <= MOTOR_TARGET_LIMIT:
        return value  # the common case (what the guard lets through), without the general path's cost
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name} motor target must be a finite number (Thymio units), got {value!r}")
    v = int(round(value))
    if not INT16_MIN <= v <= INT16_MAX:
        raise ValueError(f"{name} motor target {v} is outside the int16 range of an Aseba variable")
    return max(-MOTOR_TARGET_LIMIT, min(MOTOR_TARGET_LIMIT, v))


class Robot(Closeable, abc.ABC):
    """A differential-drive robot with two ground IR sensors (a Thymio II, real or simulated).

    Public methods stamp every reading with the injected clock, validate targets, and refuse to work
    after :meth:`close`. Backends override the ``_``-prefixed hooks only.
    """

    #: the wheel speed per Thymio unit of this robot where known (a twin knows its truth), else None
    speed_scale_mm_s_per_unit: float | None = None
    #: the longest the robot drives on with its last targets when it hears nothing from the host (a lease
    #: on the robot), else None: odometry holds a last measured speed over a reading gap no longer than it
    coast_s: float | None = None
    #: True for a robot whose run is a function of its config, the commands and the placements alone (a
    #: seeded twin on a simulated clock): placed at the same pose and given the same commands at the same
    #: clock steps it reads the same and moves the same, whatever ran before. The workbench then reuses a
    #: floor's start-up calibration instead of sweeping again; :func:`opencsi.testing.check_robot` checks
    #: the claim. False (the default) for anything real or in real time
    repeatable: ClassVar[bool] = False
    #: ``"package.module:Name"`` of the simulated world this robot lives in (built from the config first;
    #: its clock becomes the rig's), or None for a robot in the real world (the wall clock)
    world_class: ClassVar[str | None] = None
    #: what :meth:`from_config` passes the constructor itself, by name, from the :class:`BuildContext`
    #: (``"clock"``, ``"world"``); a config cannot set these
    FROM_CONFIG_GIVES: ClassVar[tuple[str, ...]] = ("clock",)

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self._targets = (0, 0)

    @classmethod
    def from_config(cls, config: Any, ctx: BuildContext) -> Robot:
        """Build the robot a :class:`~opencsi.config.Config` describes, on the rig's clock and world.

        The default calls ``cls(clock=..., **params)`` with the ``[robot]`` table's extra keys, plus the
        world where the class lists ``"world"`` in :attr:`FROM_CONFIG_GIVES` (a plugin robot that needs
        only these writes no ``from_config``); the built-ins read their fields.
        """
        return construct_from_context(cls, config, ctx, "robot")

    @property
    def targets(self) -> tuple[int, int]:
        """The last (left, right) wheel targets set, in Thymio units."""
        return self._targets

    def ground(self) -> GroundReading:
        """Read both ground sensors' ``prox.ground.delta``."""
        self._check_open("ground")
        left, right = self._read_ground()
        return GroundReading(int(left), int(right), self.clock.now())

    def set_targets(self, left: float, right: float) -> None:
        """Set both wheel targets at once (Thymio units; clipped to ±500, one message on real hardware)."""
        self._check_open("set_targets")
        targets = (_check_target("left", left), _check_target("right", right))
        self._write_targets(*targets)
        self._targets = targets

    def speeds(self) -> WheelSpeeds:
        """Measured wheel speeds (Thymio units)."""
        self._check_open("speeds")
        left, right = self._read_speeds()
        return WheelSpeeds(int(left), int(right), self.clock.now())

    def stop(self) -> None:
        """Set both targets to zero."""
        self.set_targets(0, 0)

    def truth(self) -> Pose2D | None:
        """The true pose where the world knows it (twin, simulator), ``None`` on a real floor."""
        self._check_open("truth")
        return self._truth()

    def place(self, pose: Pose2D) -> None:
        """Put the robot at ``pose`` with the motors stopped (teleport in a twin; an operator for real)."""
        self._check_open("place")
        self._write_targets(0, 0)
        self._targets = (0, 0)
        self._place(pose)

    def close(self) -> None:
        """Stop the motors and release the robot. Safe to call twice."""
        if self._closed:
            return
        try:
            self._write_targets(0, 0)
        except Exception as exc:  # a dead link must not prevent releasing the rest
            log.warning("could not stop the motors while closing %s: %s", type(self).__name__, exc)
        super().close()

    @abc.abstractmethod
    def _read_ground(self) -> tuple[int, int]: ...

    @abc.abstractmethod
    def _write_targets(self, left: int, right: int) -> None: ...

    @abc.abstractmethod
    def _read_speeds(self) -> tuple[int, int]: ...

    def _truth(self) -> Pose2D | None:
        return None

    @abc.abstractmethod
    def _place(self, pose: Pose2D) -> None: ...


#: the robot kind: its built-ins (chosen by ``[robot] url``'s scheme or ``[robot] kind``), entry-point
#: group ``opencsi.robots``
KIND = Declaration(
    "robot",
    {
        "pybullet": "opencsi.twin.robot:PyBulletRobot",
        "ideal": "opencsi.twin.ideal:IdealRobot",
        "thymio": "opencsi.hardware.thymio:ThymioRobot",
    },
    "an opencsi.parts.robot.Robot subclass",
    base="opencsi.parts.robot:Robot",
    checker="opencsi.testing.robot:check_robot",
    given=("clock", "world"),
    from_config=True,
)

#: URL scheme -> built-in robot; ``sim://`` picks a twin by its host part (:data:`SIM_ROBOTS`). A scheme
#: not here names a robot (an installed plugin's, or one given to :func:`opencsi.parts.plugins.register`).
SCHEMES: dict[str, str] = {"serial": "thymio", "socket": "thymio", "loop": "thymio", "rfc2217": "thymio"}
#: ``sim://`` (PyBullet) and ``sim://ideal`` (kinematic)
SIM_ROBOTS: dict[str, str] = {"": "pybullet", "pybullet": "pybullet", "ideal": "ideal"}


def robot_is_plugin(kind: str, url: str) -> bool:
    """Whether a ``[robot]`` table names a robot that is not built in (its extra keys are parameters)."""
    if kind:
        return kind not in KIND.builtins
    scheme = urlsplit(url).scheme
    return scheme not in SCHEMES and scheme != "sim"
