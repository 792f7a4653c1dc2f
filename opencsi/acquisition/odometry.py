"""Dead reckoning from measured wheel speeds (the host integrates what the robot reports)."""

from __future__ import annotations

import math

from opencsi.rig import Pose2D, WheelSpeeds


class Odometry:
    """Integrates measured wheel speeds into a pose and a travelled distance.

    Args:
        start: the pose it starts from (the line's first point in a survey).
        speed_mm_s_per_unit: wheel speed per Thymio unit the host believes (``[robot]`` config).
        wheel_base_m: axle track the host believes.

    Each :meth:`update` integrates the previous reading's speeds over the time since it (a zero-order
    hold: the robot reports speeds, the host only knows them at its reads), exact arc of a differential drive.
    """

    def __init__(self, start: Pose2D, speed_mm_s_per_unit: float, wheel_base_m: float) -> None:
        self.pose = start
        self.distance_m = 0.0
        self.scale_m_s = speed_mm_s_per_unit / 1000.0
        self.wheel_base_m = wheel_base_m
        self._last: WheelSpeeds | None = None

    def update(self, speeds: WheelSpeeds) -> Pose2D:
        """Integrate up to ``speeds.t_s``; returns the new pose."""
        last, self._last = self._last, speeds
        if last is None:
            return self.pose
        dt = speeds.t_s - last.t_s
        if dt <= 0:
            return self.pose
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
