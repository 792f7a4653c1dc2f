"""The line follower: a pure function of a ground reading and a state -> wheel targets.

The two ground sensors straddle the 19 mm tape (±11.5 mm): centred, each sees part of it. Each reading is
normalised with the start-up calibration (0 = black, 1 = white, per sensor: the firmware's running-maximum
rescaling means fixed thresholds do not carry over); the error is ``left - right`` (positive: the tape is to
the right), and a PID on it steers: ``left = base + u``, ``right = base - u``.
"""

from __future__ import annotations

import dataclasses

from opencsi.core.rig import GroundReading

#: a reading this long after the last one follows a pause (a survey stop): :class:`PidFollower`'s derivative
#: starts afresh instead of kicking on the error's change over the pause (longer than 2.5 ``prox`` periods of
#: 100 ms, shorter than the survey's 0.3 s settle)
PAUSE_S = 0.25
#: bounds of the "no tape" level: never below 0.6 (a centred reading that dark is a calibration off the
#: tape's centre) nor above 0.97 (the noise of white readings)
GONE_LEVEL_MIN = 0.6
GONE_LEVEL_MAX = 0.97


@dataclasses.dataclass(frozen=True)
class Calibration:
    """White and black ``prox.ground.delta`` per sensor, ``(left, right)``, from the start-up calibration.

    ``centred`` is each sensor's normalised reading with the robot centred on the tape: how much of the tape
    a sensor sees there depends on the tape's width and the sensor's patch (0.6 in the twin with 19 mm
    tape, 0.9 in Aseba Playground's narrower patch), so the level at which "both white" means the tape is
    gone sits half way between it and white (:meth:`gone_level`), never at a fixed value.
    """

    white: tuple[float, float]
    black: tuple[float, float]
    centred: tuple[float, float] = (0.5, 0.5)

    def __post_init__(self) -> None:
        for i, side in enumerate(("left", "right")):
            if not self.white[i] - self.black[i] > 1.0:
                from opencsi.errors import SurveyError

                raise SurveyError(
                    f"{side} ground sensor calibration has white {self.white[i]} not above black "
                    f"{self.black[i]}: the sweep did not cross the tape; place the robot on it"
                )

    def gone_level(self) -> tuple[float, float]:
        """Per sensor, the normalised level above which it sees no tape (half way from centred to white)."""
        lv = [min(max(c + 0.5 * (1.0 - c), GONE_LEVEL_MIN), GONE_LEVEL_MAX) for c in self.centred]
        return lv[0], lv[1]

    def sees_no_tape(self, reading: GroundReading) -> bool:
        """Both sensors above their :meth:`gone_level`."""
        n = self.normalise(reading)
        g = self.gone_level()
        return n[0] > g[0] and n[1] > g[1]

    def normalise(self, reading: GroundReading) -> tuple[float, float]:
        """Readings as 0 (black) .. 1 (white) per sensor, clipped."""
        (b0, b1), (w0, w1) = self.black, self.white
        x0 = (reading.left - b0) / (w0 - b0)
        x1 = (reading.right - b1) / (w1 - b1)
        # (clamps as comparisons, not min/max calls: a follower normalises every 10 ms)
        return (
            1.0 if x0 > 1.0 else 0.0 if x0 < 0.0 else x0,
            1.0 if x1 > 1.0 else 0.0 if x1 < 0.0 else x1,
        )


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
