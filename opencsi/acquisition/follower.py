"""The line follower: a pure function of a ground reading and a state -> wheel targets.

The two ground sensors straddle the 19 mm tape (±11.5 mm): centred, each sees part of it. Each reading is
normalised with the start-up calibration (0 = black, 1 = white, per sensor: the firmware's running-maximum
rescaling means fixed thresholds do not carry over); the error is ``left - right`` (positive: the tape is to
the right), and a PID on it steers: ``left = base + u``, ``right = base - u``.
"""

from __future__ import annotations

import dataclasses

from opencsi.parts.follower import Calibration
from opencsi.parts.robot import GroundReading

#: a reading this long after the last one follows a pause (a survey stop): :class:`PidFollower`'s derivative
#: starts afresh instead of kicking on the error's change over the pause (longer than 2.5 ``prox`` periods of
#: 100 ms, shorter than the survey's 0.3 s settle)
PAUSE_S = 0.25


@dataclasses.dataclass(frozen=True)
class FollowerParams:
    """PID gains on the normalised left-right difference, in Thymio units per unit error."""

    base_speed: int = 100
    kp: float = 60.0
    ki: float = 0.0
    kd: float = 3.0
    #: the steering term is clipped to ±max_turn units
    max_turn: float = 80.0


@dataclasses.dataclass(frozen=True)
class FollowerState:
    """The PID's memory: integral of the error (unit·s), last error, time of the last update (s)."""

    integral: float = 0.0
    last_error: float | None = None
    t_s: float | None = None


def follow(
    reading: GroundReading, cal: Calibration, state: FollowerState, params: FollowerParams
) -> tuple[tuple[int, int], FollowerState]:
    """One follower update: ``((left, right) targets in Thymio units, new state)``."""
    nl, nr = cal.normalise(reading)
    e = nl - nr
    # rounded to 1 ns as the odometry's (opencsi.acquisition.odometry): the same at any time of the run
    dt = 0.0 if state.t_s is None else max(round(reading.t_s - state.t_s, 9), 0.0)
    integral = state.integral + e * dt
    deriv = 0.0 if state.last_error is None or dt <= 0 else (e - state.last_error) / dt
    u = params.kp * e + params.ki * integral + params.kd * deriv
    m = params.max_turn
    u = m if u > m else -m if u < -m else u
    targets = (int(round(params.base_speed + u)), int(round(params.base_speed - u)))
    return targets, FollowerState(integral, e, reading.t_s)


@dataclasses.dataclass(frozen=True)
class LineWatch:
    """Lost-line / line-end detection over travelled distance (pure; update with :func:`watch`).

    Attributes:
        off_since_m: odometric distance at which both sensors last turned white, ``None`` while on tape.
    """

    off_since_m: float | None = None


def watch(
    no_tape: bool, distance_m: float, state: LineWatch, off_tape_m: float = 0.03
) -> tuple[bool, LineWatch]:
    """Track whether the tape is gone: ``(gone, new state)``; gone after ``off_tape_m`` of travel with
    ``no_tape`` (:meth:`Calibration.sees_no_tape`) true all along.

    Whether a gone tape is the line's end or a lost line is the caller's call (the survey knows how long
    the line is).
    """
    if not no_tape:
        return False, LineWatch(None)
    since = distance_m if state.off_since_m is None else state.off_since_m
    return distance_m - since >= off_tape_m, LineWatch(since)


class PidFollower:
    """The PID follower as a part (``[follower] kind = "pid"``): ``reset(calibration)``, then
    ``step(reading) -> (left, right)`` targets in Thymio units. Its parameters are :class:`FollowerParams`'s;
    left out of ``[follower]``, they come from the ``[survey]`` keys ``speed``, ``kp``, ``ki``, ``kd`` and
    ``max_turn`` (the first version's keys; see :func:`opencsi.registry.build_follower`).
    """

    def __init__(
        self,
        base_speed: int = 100,
        kp: float = 60.0,
        ki: float = 0.0,
        kd: float = 3.0,
        max_turn: float = 80.0,
    ) -> None:
        self.params = FollowerParams(base_speed=base_speed, kp=kp, ki=ki, kd=kd, max_turn=max_turn)
        self.calibration: Calibration | None = None
        self.state = FollowerState()

    def reset(self, calibration: Calibration) -> None:
        """Start a line: the sensors' calibration, a fresh PID memory."""
        self.calibration = calibration
        self.state = FollowerState()

    def step(self, reading: GroundReading) -> tuple[int, int]:
        if self.calibration is None:
            raise RuntimeError("PidFollower.step() before reset(calibration)")
        st = self.state
        if st.t_s is not None and reading.t_s - st.t_s > PAUSE_S:
            # after a stop: the derivative starts afresh (as at a line's start), the integral is kept
            st = FollowerState(st.integral, None, None)
        targets, self.state = follow(reading, self.calibration, st, self.params)
        return targets
