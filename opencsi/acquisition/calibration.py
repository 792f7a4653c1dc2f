"""Start-up calibration of the ground sensors: white and black level per sensor.

The firmware rescales ``prox.ground.delta`` from a running maximum (docs/reference.md §2), so the levels are
measured at start-up, never fixed: the robot stands on the tape and turns on the spot by ±``sweep_deg``
so that each sensor crosses the tape and the bare floor beside it (the sensors sit 72 mm ahead of the axle,
so ±25° moves them about ±30 mm sideways).

A sweep that sees no tape (the robot placed on a gap of the tape, or beside it) still yields a "black"
level: the darkest bare floor. Followed with such levels the robot drifts and the stops land far from
the tape (22.6 cm in one such run), so a sweep whose tape contrast ``(white - black) / white`` is below
:data:`MIN_TAPE_CONTRAST` on either sensor is refused with a :class:`~opencsi.errors.SurveyError`.
"""

from __future__ import annotations

import numpy as np

from opencsi.acquisition.follower import Calibration
from opencsi.acquisition.odometry import Odometry
from opencsi.errors import SurveyError
from opencsi.parts.clock import Clock
from opencsi.parts.robot import Pose2D, Robot

#: the least tape contrast ``(white - black) / white`` per sensor a start-up sweep must see. Black tape
#: on a white floor gives 0.88 on a real Thymio (black 84-94, white 728-827: docs/reference.md §2), 0.92
#: in Enki and Aseba Playground and 0.85-1.00 on the twin's floors (0.66 on the suite's worn tape, the
#: least); bare floor alone (a sweep over a gap of the tape) gave 0.20-0.25 (white 886-922, darkest
#: floor 669-741). Half the real robot's contrast lies between the two.
MIN_TAPE_CONTRAST = 0.5


def calibration_from_samples(
    samples: np.ndarray,
    low_pct: float = 2.0,
    high_pct: float = 98.0,
    centred_samples: np.ndarray | None = None,
    *,
    where: str = "",
    min_contrast: float = MIN_TAPE_CONTRAST,
) -> Calibration:
    """Levels from readings ``[n, 2]`` (left, right): black = low percentile, white = high percentile.

    ``centred_samples`` ``[m, 2]``: readings with the robot centred on the tape; their mean, normalised,
    is the calibration's ``centred`` level (default 0.5 each).

    Raises:
        SurveyError: a sensor's contrast ``(white - black) / white`` is below ``min_contrast`` (the sweep
            saw no tape); the message starts with ``where`` (the line calibrated on).
    """
    s = np.asarray(samples, dtype=np.float64)
    if s.size == 0:
        raise SurveyError(f"{where + ': ' if where else ''}the start-up sweep took no reading")
    black = np.percentile(s, low_pct, axis=0)
    white = np.percentile(s, high_pct, axis=0)
    for i, side in enumerate(("left", "right")):
        contrast = (white[i] - black[i]) / white[i] if white[i] > 0 else 0.0
        if not contrast >= min_contrast:
            raise SurveyError(
                f"{where + ': ' if where else ''}the start-up sweep saw no tape under the {side} ground "
                f"sensor: white {white[i]:.0f}, darkest {black[i]:.0f}, a contrast of {contrast:.2f} "
                f"below {min_contrast} (tape on a white floor gives about 0.9); place the robot on the "
                "tape (not on a gap of it) and run again"
            )
    centred = (0.5, 0.5)
    if centred_samples is not None and len(centred_samples):
        m = np.asarray(centred_samples, dtype=np.float64).reshape(-1, 2).mean(axis=0)
        c = np.clip((m - black) / np.maximum(white - black, 1e-9), 0.0, 1.0)
        centred = (float(c[0]), float(c[1]))
    return Calibration((float(white[0]), float(white[1])), (float(black[0]), float(black[1])), centred)


def sweep_calibration(
    robot: Robot,
    clock: Clock,
    *,
    speed_mm_s_per_unit: float,
    wheel_base_m: float,
    sweep_deg: float = 25.0,
    turn_speed: int = 60,
    period_s: float = 0.01,
    timeout_s: float = 30.0,
    centred_s: float = 0.5,
    where: str = "",
) -> tuple[Calibration, np.ndarray]:
    """Read the sensors centred on the tape for ``centred_s``, then turn left, right and back by
    ``sweep_deg`` (by odometry), reading the sensors all the while.

    Returns the calibration and the sweep's readings ``[n, 2]``. Uses only the Robot and Clock seams.
    """
    odo = Odometry(Pose2D(0.0, 0.0, 0.0), speed_mm_s_per_unit, wheel_base_m)
    odo.update(robot.speeds())
    centred = []
    t_centred = clock.now() + centred_s
    while clock.now() < t_centred - 1e-9:
        clock.sleep(period_s)
        g = robot.ground()
        centred.append((g.left, g.right))
    samples = []
    limit = np.radians(sweep_deg)
    t_end = clock.now() + timeout_s
    for goal in (limit, -limit, 0.0):
        sign = 1 if goal > odo.pose.yaw_rad else -1
        robot.set_targets(-sign * turn_speed, sign * turn_speed)
        while (odo.pose.yaw_rad - goal) * sign < 0 and clock.now() < t_end:
            clock.sleep(period_s)
            odo.update(robot.speeds())
            g = robot.ground()
            samples.append((g.left, g.right))
    robot.stop()
    clock.sleep(0.2)
    arr = np.asarray(samples, dtype=np.float64).reshape(-1, 2)
    cal = calibration_from_samples(arr, centred_samples=np.asarray(centred, dtype=np.float64), where=where)
    return cal, arr


def calibrate_for(robot: Robot, clock: Clock, config, where: str = "") -> tuple[Calibration, np.ndarray]:
    """:func:`sweep_calibration` with the robot's geometry from ``[robot]`` and the sweep from
    ``[survey]`` (what the survey and ``opencsi follow`` both run before a line, on line 0's tape);
    ``where`` names the line in an error (default: the config file and line 0)."""
    r, s = config.robot, config.survey
    where = where or f"{getattr(config, 'source', None) or '<config>'}: calibration on line 0"
    return sweep_calibration(
        robot,
        clock,
        speed_mm_s_per_unit=r.speed_mm_s_per_unit,
        wheel_base_m=r.wheel_base_m,
        sweep_deg=s.calibration_sweep_deg,
        turn_speed=s.calibration_turn_speed,
        period_s=s.loop_period_s,
        where=where,
    )
