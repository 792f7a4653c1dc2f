"""The line follower: a pure function of a ground reading and a state -> wheel targets.

The two ground sensors straddle the 19 mm tape (±11.5 mm): centred, each sees part of it. Each reading is
normalised with the start-up calibration (0 = black, 1 = white, per sensor: the firmware's running-maximum
rescaling means fixed thresholds do not carry over); the error is ``left - right`` (positive: the tape is to
the right), and a PID on it steers: ``left = base + u``, ``right = base - u``.
"""

from __future__ import annotations

import dataclasses

from opencsi.rig import GroundReading


@dataclasses.dataclass(frozen=True)
class Calibration:
    """White and black ``prox.ground.delta`` per sensor, ``(left, right)``, from the start-up calibration."""

    white: tuple[float, float]
    black: tuple[float, float]

    def __post_init__(self) -> None:
        for i, side in enumerate(("left", "right")):
            if not self.white[i] - self.black[i] > 1.0:
                from opencsi.errors import SurveyError

                raise SurveyError(
                    f"{side} ground sensor calibration has white {self.white[i]} not above black "
                    f"{self.black[i]}: the sweep did not cross the tape; place the robot on it"
                )

    def normalise(self, reading: GroundReading) -> tuple[float, float]:
        """Readings as 0 (black) .. 1 (white) per sensor, clipped."""
        out = []
        for i, v in enumerate((reading.left, reading.right)):
            x = (v - self.black[i]) / (self.white[i] - self.black[i])
            out.append(min(max(x, 0.0), 1.0))
        return out[0], out[1]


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
    dt = 0.0 if state.t_s is None else max(reading.t_s - state.t_s, 0.0)
    integral = state.integral + e * dt
    deriv = 0.0 if state.last_error is None or dt <= 0 else (e - state.last_error) / dt
    u = params.kp * e + params.ki * integral + params.kd * deriv
    u = max(-params.max_turn, min(params.max_turn, u))
    targets = (int(round(params.base_speed + u)), int(round(params.base_speed - u)))
    return targets, FollowerState(integral, e, reading.t_s)


@dataclasses.dataclass(frozen=True)
class LineWatch:
    """Lost-line / line-end detection over travelled distance (pure; update with :func:`watch`).

    Attributes:
        off_since_m: odometric distance at which both sensors last turned white, ``None`` while on tape.
    """

    off_since_m: float | None = None


#: both sensors above this normalised level count as "no tape under the robot"
WHITE_LEVEL = 0.8


def watch(
    reading_norm: tuple[float, float], distance_m: float, state: LineWatch, off_tape_m: float = 0.03
) -> tuple[bool, LineWatch]:
    """Track whether the tape is gone: ``(gone, new state)``; gone after ``off_tape_m`` of white travel.

    Whether a gone tape is the line's end or a lost line is the caller's call (the survey knows how long
    the line is).
    """
    white = reading_norm[0] > WHITE_LEVEL and reading_norm[1] > WHITE_LEVEL
    if not white:
        return False, LineWatch(None)
    since = distance_m if state.off_since_m is None else state.off_since_m
    return distance_m - since >= off_tape_m, LineWatch(since)
