"""Time, injected: the :class:`Clock` every reading is stamped by, and the :class:`BuildContext` a robot or
radio is built in (the rig's clock, the simulated world, the robot for a radio, the channel model).

The sim clock advances the physics; the wall clock sleeps: no ``time.sleep`` anywhere else. Seconds
throughout.
"""

from __future__ import annotations

import abc
import dataclasses
import math
import time
from collections.abc import Mapping
from typing import Any, Protocol

from opencsi.core.lifecycle import Closeable
from opencsi.parts.params import PluginError, construct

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
    #: the rig's robot (an :class:`opencsi.parts.robot.Robot`), for a radio
    robot: Any = None
    params: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    #: the channel model of ``[channel] model`` (see :mod:`opencsi.twin.channel.model`), or None
    channel: Any = None


def construct_from_context(cls: type, config: Any, ctx: BuildContext, table: str) -> Any:
    """``cls(**given, **ctx.params)``: ``given`` the context's parts the class names in
    ``FROM_CONFIG_GIVES``, the parameters checked against the constructor first."""
    where = f"{config.source or '<config>'}: {table}"
    parts = {"clock": ctx.clock, "world": ctx.world, "robot": ctx.robot, "channel": ctx.channel}
    unknown = [name for name in cls.FROM_CONFIG_GIVES if name not in parts]
    if unknown:
        raise PluginError(
            f"{where}: {cls.__name__}.FROM_CONFIG_GIVES names {unknown[0]!r}; "
            f"a context has {', '.join(parts)}"
        )
    return construct(cls, ctx.params, where=where, **{name: parts[name] for name in cls.FROM_CONFIG_GIVES})
