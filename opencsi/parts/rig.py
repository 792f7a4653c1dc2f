"""The rig: a :class:`~opencsi.parts.robot.Robot`, a :class:`~opencsi.parts.radio.Radio` and the
:class:`~opencsi.parts.clock.Clock` they share.

Everything that surveys, converts and localizes talks to a rig and never knows whether it is the PyBullet
twin, the kinematic twin, or a real Thymio with an SDR. Each part's own module says what it must do; the
names are importable from here too.
"""

from __future__ import annotations

import dataclasses

from opencsi.core.lifecycle import Closeable
from opencsi.parts.clock import BuildContext, Clock, WallClock, World, WorldClock, construct_from_context
from opencsi.parts.radio import Radio, Recording
from opencsi.parts.robot import (
    GROUND_DELTA_MAX,
    INT16_MAX,
    INT16_MIN,
    MOTOR_TARGET_LIMIT,
    GroundReading,
    Pose2D,
    Robot,
    WheelSpeeds,
)

__all__ = [
    "GROUND_DELTA_MAX",
    "INT16_MAX",
    "INT16_MIN",
    "MOTOR_TARGET_LIMIT",
    "BuildContext",
    "Clock",
    "GroundReading",
    "Pose2D",
    "Radio",
    "Recording",
    "Rig",
    "Robot",
    "WallClock",
    "WheelSpeeds",
    "World",
    "WorldClock",
    "construct_from_context",
]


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
