"""A careful reference follower: it slows into corners, steers on the sensors' ratio, and turns back to a
lost line.

Three things the PID follower (:mod:`opencsi.acquisition.follower`) does not do, each for a floor of the
follower suite it cannot pass:

- **Ratio error.** The error is the normalised left-right difference over the sum of the two readings,
  ``(l - r) / (l + r)``, clipped to ±1: a common dimming of both sensors (strong ambient infrared light
  saturates the receiver and squeezes both readings toward black, the suite's ``ambient-ir`` floor) leaves
  it as it was, where the plain difference shrinks with it.
- **Slowing into corners.** The forward speed falls with the error, ``base * (1 - slow * |e|)``: with the
  tape fully to one side the robot nearly turns on the spot (the suite's ``corner-90``).
- **Recovering a lost line.** With both sensors near white (each :data:`LOST_SHARE` of the way from its
  centred level to white) it drives straight on for ``gap_s`` where the tape was under both alike when it
  went (a gap in the tape, the suite's ``gap-2cm``), and otherwise turns on the spot toward the side the
  tape was last seen on, at ``search_speed``, until a sensor finds it.
"""

from __future__ import annotations

from opencsi.parts.follower import Calibration
from opencsi.parts.robot import GroundReading

#: the least sum of the normalised readings the ratio error divides by: both sensors on black (a crossing,
#: the tape's full width under both) read as no error, not as noise over nothing
MIN_SUM = 0.2
#: the tape lost with the error under this (it was under both sensors alike) is a gap in it: straight on
SIDE_ERROR = 0.3
#: both sensors this share of the way from their centred level to white: no tape under them (the line
#: watch's :meth:`~opencsi.parts.follower.Calibration.gone_level` is half way; a corner's edge reads between)
LOST_SHARE = 0.3


class CarefulFollower:
    """The careful reference follower (see the module): ``reset(calibration)``, then ``step(reading) ->
    (left, right)`` Thymio targets.

    Args:
        base_speed: forward speed on a straight (Thymio units, ≈0.33 mm/s each).
        kp: steering per unit of ratio error (units).
        kd: steering per unit of error per second (units·s).
        max_turn: the steering term clipped to ± this (units).
        slow: the share of the speed taken off at full error (0: none, 1: stop and turn).
        search_speed: the turn on the spot while the tape is lost (units per wheel).
    """

    def __init__(
        self,
        base_speed: int = 80,
        kp: float = 150.0,
        kd: float = 3.0,
        max_turn: float = 150.0,
        slow: float = 0.9,
        search_speed: int = 70,
        gap_s: float = 1.5,
    ) -> None:
        self.base_speed, self.kp, self.kd, self.max_turn = base_speed, kp, kd, max_turn
        self.slow, self.search_speed, self.gap_s = slow, search_speed, gap_s
        self.calibration: Calibration | None = None
        self.last_error, self.last_t, self.side, self.lost_s = 0.0, None, 0.0, None

    def reset(self, calibration: Calibration) -> None:
        """Start a line: the sensors' calibration, no memory of the last one."""
        self.calibration = calibration
        self.last_error, self.last_t, self.side, self.lost_s = 0.0, None, 0.0, None

    def step(self, reading: GroundReading) -> tuple[int, int]:
        cal = self.calibration
        if cal is None:
            raise RuntimeError("CarefulFollower.step() before reset(calibration)")
        nl, nr = cal.normalise(reading)
        (cl, cr), k = cal.centred, LOST_SHARE
        if nl > cl + k * (1.0 - cl) and nr > cr + k * (1.0 - cr):  # the tape is lost
            self.lost_s = (
                0.0
                if self.lost_s is None
                else self.lost_s + max(reading.t_s - (self.last_t or reading.t_s), 0.0)
            )
            self.last_t = reading.t_s
            if abs(self.side) < SIDE_ERROR and self.lost_s < self.gap_s:
                return self.base_speed, self.base_speed  # centred when it went: a gap, straight on
            turn = self.search_speed if self.side >= 0 else -self.search_speed
            return int(turn), int(-turn)  # gone to one side: a corner, turn toward it
        self.lost_s = None
        e = (nl - nr) / max(nl + nr, MIN_SUM)
        e = 1.0 if e > 1.0 else -1.0 if e < -1.0 else e
        # the side the tape was last seen on: the error, decaying over about a second (100 steps)
        self.side = e if abs(e) > abs(self.side) else 0.99 * self.side
        dt = 0.0 if self.last_t is None else reading.t_s - self.last_t
        deriv = (e - self.last_error) / dt if dt > 0 else 0.0
        self.last_error, self.last_t = e, reading.t_s
        u = self.kp * e + self.kd * deriv
        u = self.max_turn if u > self.max_turn else -self.max_turn if u < -self.max_turn else u
        v = self.base_speed * (1.0 - self.slow * abs(e))
        return int(round(v + u)), int(round(v - u))
