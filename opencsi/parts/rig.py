"""The seams: :class:`Robot`, :class:`Radio`, :class:`Clock`, their value types, and :class:`Rig`.

Everything that surveys, converts and localizes talks to these and never knows whether the rig is the
PyBullet twin, the kinematic twin, or a real Thymio with an SDR. The base classes own the bookkeeping
(time stamps from the injected clock, argument checks, lifecycle); a backend overrides small protected
hooks (``_read_ground``, ``_write_targets``, ...). Units are in the names.
"""

from __future__ import annotations

import abc
import dataclasses
import logging
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, Protocol

from opencsi.core.lifecycle import Closeable
from opencsi.errors import RadioError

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


@dataclasses.dataclass(frozen=True, slots=True)
class Recording:
    """The three files the modified srsLTE UE wrote for one stop, and when."""

    ce_path: Path
    else_path: Path
    info_path: Path
    n_subframes: int
    t_start_s: float
    t_end_s: float


# --------------------------------------------------------------------------------------------- clocks


class Clock(Closeable, abc.ABC):
    """Time, injected. The sim clock advances the physics; the wall clock sleeps. Seconds throughout."""

    def now(self) -> float:
        """Current time in seconds (monotonic; the origin is the backend's)."""
        self._check_open("now")
        return float(self._now())

    def sleep(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds pass (advancing the world in a twin; a twin's loop sleeps every step, so
        the checks are comparisons, not calls)."""
        if self._closed:
            self._check_open("sleep")
        if not 0.0 <= dt_s < math.inf:  # NaN, negative or infinite
            raise ValueError(f"sleep duration must be a finite number of seconds >= 0, got {dt_s!r}")
        if dt_s > 0:
            self._sleep(float(dt_s))

    @abc.abstractmethod
    def _now(self) -> float: ...

    @abc.abstractmethod
    def _sleep(self, dt_s: float) -> None: ...


class WallClock(Clock):
    """Real time: ``time.monotonic`` and ``time.sleep`` (the only place the project sleeps for real)."""

    def _now(self) -> float:
        return time.monotonic()

    def _sleep(self, dt_s: float) -> None:
        time.sleep(dt_s)


class World(Protocol):
    """A simulated world that a :class:`WorldClock` drives: it knows its time and can advance it."""

    @property
    def now_s(self) -> float: ...

    def advance(self, dt_s: float) -> None: ...


class WorldClock(Clock):
    """A twin's clock: ``sleep(dt)`` advances the shared world by ``dt`` of simulated time."""

    def __init__(self, world: World) -> None:
        self.world = world

    def now(self) -> float:
        """The world's time in seconds (:meth:`Clock.now`, read every loop step: one call less)."""
        if self._closed:
            self._check_open("now")
        return self.world.now_s

    def _now(self) -> float:
        return self.world.now_s

    def _sleep(self, dt_s: float) -> None:
        self.world.advance(dt_s)


@dataclasses.dataclass(frozen=True)
class BuildContext:
    """What :func:`opencsi.registry.make_rig` hands a part's ``from_config``: the rig's clock, the
    simulated world (``None`` on real hardware), the robot (for the radio: a twin's radio measures at its
    true pose), the channel model (for a radio that sets :attr:`Radio.USES_CHANNEL`: built from
    ``[channel]``, so that a backend never builds its own parts), and the keys of the part's config table
    that are not fields (a plugin's parameters)."""

    clock: Clock
    world: World | None = None
    robot: Robot | None = None
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    #: the channel model of ``[channel] model`` (see :mod:`opencsi.twin.channel.model`), or None
    channel: Any = None


def _construct_from_context(cls: type, config: Any, ctx: BuildContext, table: str) -> Any:
    """``cls(**given, **ctx.params)``: ``given`` the context's parts the class names in
    ``FROM_CONFIG_GIVES``, the parameters checked against the constructor first."""
    from opencsi.parts.plugins import PluginError, construct

    where = f"{config.source or '<config>'}: {table}"
    parts = {"clock": ctx.clock, "world": ctx.world, "robot": ctx.robot, "channel": ctx.channel}
    unknown = [name for name in cls.FROM_CONFIG_GIVES if name not in parts]
    if unknown:
        raise PluginError(
            f"{where}: {cls.__name__}.FROM_CONFIG_GIVES names {unknown[0]!r}; "
            f"a context has {', '.join(parts)}"
        )
    return construct(cls, ctx.params, where=where, **{name: parts[name] for name in cls.FROM_CONFIG_GIVES})


# --------------------------------------------------------------------------------------------- robot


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
        return _construct_from_context(cls, config, ctx, "robot")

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


# --------------------------------------------------------------------------------------------- radio


class Radio(Closeable, abc.ABC):
    """Records consecutive 1 ms subframes into a folder as the modified srsLTE's three files."""

    FILES = ("ce.txt", "else.txt", "info.txt")
    #: True for a radio that records what arrives in real time until it is stopped (srsue): a recording
    #: may hold more subframes than asked for, and checks of a recording's size allow for it
    realtime: ClassVar[bool] = False
    #: what :meth:`from_config` passes the constructor itself, by name, from the :class:`BuildContext`
    #: (``"clock"``, ``"world"``, ``"robot"``, ``"channel"``); a config cannot set these
    FROM_CONFIG_GIVES: ClassVar[tuple[str, ...]] = ("clock",)
    #: True for a radio that measures through the channel model: ``make_rig`` builds the model
    #: ``[channel]`` names and hands it over as ``BuildContext.channel``
    USES_CHANNEL: ClassVar[bool] = False

    def __init__(self, clock: Clock) -> None:
        self.clock = clock

    @classmethod
    def from_config(cls, config: Any, ctx: BuildContext) -> Radio:
        """Build the radio a :class:`~opencsi.config.Config` describes (``ctx.robot`` is the rig's robot).

        The default calls ``cls(clock=..., **params)`` with the ``[radio]`` table's extra keys, plus the
        rig's robot (or world) where the class lists ``"robot"`` (``"world"``) in :attr:`FROM_CONFIG_GIVES`.
        """
        return _construct_from_context(cls, config, ctx, "radio")

    def record(self, n_subframes: int, out_dir: Path | str, *, recording_id: int | None = None) -> Recording:
        """Record ``n_subframes`` into ``out_dir/ce.txt``, ``else.txt`` and ``info.txt``.

        Existing files of those names in ``out_dir`` are replaced. ``recording_id`` is a stable label of
        this recording (the survey passes the location id); a twin seeds the recording's noise and faults
        from it, so that a resumed survey records exactly what an uninterrupted one would have.
        """
        self._check_open("record")
        if isinstance(n_subframes, bool) or not isinstance(n_subframes, int) or n_subframes <= 0:
            raise ValueError(f"n_subframes must be a positive integer, got {n_subframes!r}")
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for name in self.FILES:
            (out / name).unlink(missing_ok=True)
        t0 = self.clock.now()
        self._record(n_subframes, out, recording_id)
        t1 = self.clock.now()
        missing = [name for name in self.FILES if not (out / name).is_file()]
        if missing:
            raise RadioError(f"{type(self).__name__} did not write {', '.join(missing)} in {out}")
        return Recording(out / "ce.txt", out / "else.txt", out / "info.txt", n_subframes, t0, t1)

    @abc.abstractmethod
    def _record(self, n_subframes: int, out_dir: Path, recording_id: int | None) -> None:
        """Hook: write the three files of ``n_subframes`` subframes into ``out_dir`` (``recording_id``: the
        stable label :meth:`record` was given, or None)."""


# --------------------------------------------------------------------------------------------- rig


@dataclasses.dataclass
class Rig(Closeable):
    """A robot, a radio and the clock they share. A context manager; ``close()`` stops the motors."""

    robot: Robot
    radio: Radio | None
    clock: Clock
    world: World | None = None

    @property
    def closed(self) -> bool:
        return self.robot.closed

    def _close(self) -> None:
        """Stop the motors, then release robot, radio, clock and world."""
        errors: list[BaseException] = []
        for part in (self.robot, self.radio, self.clock, self.world):
            close = getattr(part, "close", None)
            if close is None:
                continue
            try:
                close()
            except Exception as exc:
                errors.append(exc)
        if errors:
            raise errors[0]
