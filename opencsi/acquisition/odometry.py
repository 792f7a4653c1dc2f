"""Dead reckoning from measured wheel speeds (the host integrates what the robot reports)."""

from __future__ import annotations

import logging
import math

from opencsi.parts.robot import Pose2D, WheelSpeeds

log = logging.getLogger(__name__)


class Odometry:
    """Integrates measured wheel speeds into a pose and a travelled distance.

    Args:
        start: the pose it starts from (the line's first point in a survey).
        speed_mm_s_per_unit: wheel speed per Thymio unit the host believes (``[robot]`` config).
        wheel_base_m: axle track the host believes.
        max_hold_s: the longest a reading's speeds are held (``Robot.coast_s``: a robot whose lease ran
            out has stopped itself). A gap longer than that (a link outage the driver rode out) is
            integrated over ``max_hold_s`` only, and counted in :attr:`gaps`. None: no limit.

    Each :meth:`update` integrates the previous reading's speeds over the time since it (a zero-order
    hold: the robot reports speeds, the host only knows them at its reads), exact arc of a differential drive.
    """

    def __init__(
        self, start: Pose2D, speed_mm_s_per_unit: float, wheel_base_m: float, max_hold_s: float | None = None
    ) -> None:
        if max_hold_s is not None and max_hold_s <= 0:
            raise ValueError(f"max_hold_s must be > 0 or None, got {max_hold_s}")
        self.pose = start
        self.distance_m = 0.0
        self.scale_m_s = speed_mm_s_per_unit / 1000.0
        self.wheel_base_m = wheel_base_m
        self.max_hold_s = max_hold_s
        #: (start time s, length s) of every reading gap longer than ``max_hold_s``
        self.gaps: list[tuple[float, float]] = []
        self._last: WheelSpeeds | None = None

    def update(self, speeds: WheelSpeeds) -> Pose2D:
        """Integrate up to ``speeds.t_s``; returns the new pose."""
        last, self._last = self._last, speeds
        if last is None:
            return self.pose
        # the difference of two stamps rounded to 1 ns (finer than any clock here: the twin's counts whole
        # microseconds): the same interval then integrates to the same bits at any time of the run, so a
        # resumed survey, whose clock stands elsewhere, records the positions of an uninterrupted one
        dt = round(speeds.t_s - last.t_s, 9)
        if dt <= 0:
            return self.pose
        if self.max_hold_s is not None and dt > self.max_hold_s:
            log.warning(
                "no wheel speeds for %.2f s: the last ones held for %.2f s only (the robot stops "
                "itself then)",
                dt,
                self.max_hold_s,
            )
            self.gaps.append((last.t_s, dt))
            dt = self.max_hold_s
        vl, vr = last.left * self.scale_m_s, last.right * self.scale_m_s
        v, w = 0.5 * (vl + vr), (vr - vl) / self.wheel_base_m
        p = self.pose
        if abs(w * dt) < 1e-9:
            x, y = p.x_m + v * dt * math.cos(p.yaw_rad), p.y_m + v * dt * math.sin(p.yaw_rad)
        else:
            r = v / w
            yaw1 = p.yaw_rad + w * dt
            x = p.x_m + r * (math.sin(yaw1) - math.sin(p.yaw_rad))
            y = p.y_m - r * (math.cos(yaw1) - math.cos(p.yaw_rad))
        self.pose = Pose2D(x, y, p.yaw_rad + w * dt)
        self.distance_m += v * dt
        return self.pose
