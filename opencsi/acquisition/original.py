"""The original OpenCSI line follower, as the built-in ``[follower] kind = "original"``.

Reproduced from the public thymio-radio-map host loop (``thymio.py``, ``followLine`` and ``updatePose``;
``docs/reference.md``, "The original OpenCSI line follower"): every 10 ms it reads ``prox.ground.delta``
and sets both targets to the base speed 100, then

- if the left reading is above 300: ``delta = min(|left - 900| * 1.0, 100)``, left += delta, right -= delta;
- else if the right reading is above 300: ``delta = min(|right - 950| * 2, 100)``, left -= delta,
  right += delta.

Its thresholds are fixed ``prox.ground.delta`` levels, not calibrated ones: the calibration it is given is
ignored, as the original had none (which is what makes it fragile on a grey floor or worn tape). The reading
it steers by is the one its previous tick asked for (the host read the sensors with an asynchronous D-Bus
call whose reply arrived after that tick's targets were set; the first tick sees ``[0, 0]``). The targets
are whole Thymio units (the D-Bus ``SetVariable`` takes 16-bit integers: the float ``delta`` is truncated).

It also keeps the original's own dead reckoning (:class:`OriginalDeadReckoning`), for comparison only: the
survey and the workbench keep their own odometry around every follower.
"""

from __future__ import annotations

import math

from opencsi.acquisition.follower import Calibration
from opencsi.parts.robot import GroundReading

#: the original host loop's period (thymio.py ``TIMESTEP = 10`` ms)
TIMESTEP_S = 0.010
#: its dead-reckoning constants (thymio.py): wheel radius 1.91 cm, axle length 10.1 cm, 9.53 rad/s per 500
#: units (taken there from the Webots Thymio2 page)
WHEEL_RADIUS_CM = 1.91
AXLE_LENGTH_CM = 10.1
RAD_S_PER_UNIT = 9.53 / 500


class OriginalDeadReckoning:
    """The original's pose estimate: the *commanded* targets integrated over one fixed 10 ms tick each,
    heading rate ``r / (4 L) * (wl - wr)`` (its factor 4, and left-faster counted as a positive turn,
    kept as published). Position in cm from where it started, heading in rad."""

    def __init__(self) -> None:
        self.x_cm = 0.0
        self.y_cm = 0.0
        self.heading_rad = 0.0

    def update(self, left: float, right: float) -> None:
        wl, wr = left * RAD_S_PER_UNIT, right * RAD_S_PER_UNIT
        v_cm_s = WHEEL_RADIUS_CM * (wl + wr) / 2
        w_rad_s = WHEEL_RADIUS_CM / (4 * AXLE_LENGTH_CM) * (wl - wr)
        self.x_cm += math.cos(self.heading_rad) * v_cm_s * TIMESTEP_S
        self.y_cm += math.sin(self.heading_rad) * v_cm_s * TIMESTEP_S
        self.heading_rad += w_rad_s * TIMESTEP_S


class OriginalFollower:
    """The original OpenCSI follower (``[follower] kind = "original"``); its parameters default to the
    published constants.

    Args:
        base_speed: both targets before steering (``SPEED = 100``).
        threshold_left, threshold_right: a reading above this steers (``MOTOR_*_TRESH = 300``).
        level_left, level_right: the levels the steering is measured from (900 and 950).
        gain: ``P_GAIN = 1.0``; the right sensor's term is doubled (``right_factor = 2``).
        max_delta: the steering term's cap (100).
    """

    def __init__(
        self,
        base_speed: int = 100,
        threshold_left: int = 300,
        threshold_right: int = 300,
        level_left: int = 900,
        level_right: int = 950,
        gain: float = 1.0,
        right_factor: float = 2.0,
        max_delta: float = 100.0,
    ) -> None:
        self.base_speed = base_speed
        self.threshold_left, self.threshold_right = threshold_left, threshold_right
        self.level_left, self.level_right = level_left, level_right
        self.gain, self.right_factor, self.max_delta = gain, right_factor, max_delta
        self.reset(None)

    def reset(self, calibration: Calibration | None) -> None:
        """Start a line: no reading yet (the original's ``ground_sensors = [0, 0]``), dead reckoning at 0."""
        self.ground = (0, 0)
        self.dead_reckoning = OriginalDeadReckoning()

    def step(self, reading: GroundReading) -> tuple[int, int]:
        left_delta, right_delta = self.ground
        left = right = float(self.base_speed)
        if left_delta > self.threshold_left:
            d = min(abs(left_delta - self.level_left) * self.gain, self.max_delta)
            left, right = left + d, right - d
        elif right_delta > self.threshold_right:
            d = min(abs(right_delta - self.level_right) * self.gain * self.right_factor, self.max_delta)
            left, right = left - d, right + d
        # the reply to this tick's read arrives after its targets are set
        self.ground = (reading.left, reading.right)
        self.dead_reckoning.update(left, right)
        return int(left), int(right)
