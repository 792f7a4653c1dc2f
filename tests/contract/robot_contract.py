"""The robot contract: the same assertions for every backend (ideal, PyBullet, Aseba Playground, ...).

A backend's test file subclasses :class:`RobotContract` and provides the ``rig`` fixture: a
:class:`~opencsi.parts.rig.Rig` (robot + clock) on :data:`CONTRACT_FLOOR` — one straight 19 mm tape from
(0.5, 1.0) to (2.5, 1.0) m. Backends that cannot teleport or know no truth skip the cases that need it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RadioConfig, RobotConfig
from opencsi.errors import LifecycleError
from opencsi.parts.rig import Rig
from opencsi.parts.robot import GroundReading, Pose2D, WheelSpeeds
from opencsi.testing import check_robot

CONTRACT_FLOOR = FloorConfig(lines=(LineConfig(points=((0.5, 1.0), (2.5, 1.0)), name="contract"),))
TAPE_Y_M = 1.0
#: a pose whose two ground sensors (72 mm ahead, ±11.5 mm aside) lie on the tape's centreline
ON_TAPE = Pose2D(1.5, TAPE_Y_M - 0.072, math.pi / 2)
#: a pose 30 cm off the tape, sensors over bare floor
OFF_TAPE = Pose2D(1.5, TAPE_Y_M + 0.3, 0.0)


def contract_config(url: str, backend: str = "sim") -> Config:
    """A config with the contract floor and the given robot URL."""
    return Config(backend=backend, floor=CONTRACT_FLOOR, robot=RobotConfig(url=url))


def twin_rig(url: str) -> Rig:
    """A rig of the twin robot at ``url`` (``sim://``, ``sim://ideal``) on the contract floor, no radio."""
    from opencsi.registry import make_rig

    # the robot contract needs no radio
    return make_rig(dataclasses.replace(contract_config(url), radio=RadioConfig(kind="none")))


def settle_ground(rig: Rig, seconds: float = 0.3) -> GroundReading:
    """Wait long enough for a 10 Hz sensor to refresh, then read it."""
    rig.clock.sleep(seconds)
    return rig.robot.ground()


class RobotContract:
    """Subclass and provide a ``rig`` fixture. A backend whose world can be watched without the robot
    object (a twin's world, a simulator's D-Bus) overrides :meth:`watch` so that the case "closing the rig
    stops the motors" also checks that the robot stands still after its driver closed."""

    def watch(self, rig: Rig) -> Callable[[], Pose2D] | None:
        """The robot's true pose read past the driver's lifecycle, or None where nothing can watch it."""
        return None

    def test_the_checker_passes(self, rig: Rig) -> None:
        check_robot(rig, start=OFF_TAPE if rig.robot.truth() is not None else None)

    def test_closing_the_rig_stops_the_motors(self, rig: Rig) -> None:
        robot = rig.robot
        if robot.truth() is not None:
            robot.place(OFF_TAPE)
        written: list[tuple[int, int]] = []
        hook = robot._write_targets
        robot._write_targets = lambda left, right: (written.append((left, right)), hook(left, right))
        robot.set_targets(200, 200)
        rig.clock.sleep(0.5)
        watch = self.watch(rig)
        if watch is None:
            rig.close()
        else:
            robot.close()  # the driver only: the world (and its clock) keeps running
            rig.clock.sleep(0.5)  # the wheels spin down
            p0 = watch()
            rig.clock.sleep(1.0)
            p1 = watch()
            moved_mm = 1000 * math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m)
            assert moved_mm < 1.0, f"the robot moved {moved_mm:.1f} mm in the 1 s after its driver closed"
            rig.close()
        assert written[-1] == (0, 0), f"targets written: {written}; closing must write (0, 0)"

    def test_readings_are_stamped_by_the_rig_clock(self, rig: Rig) -> None:
        a = rig.robot.ground()
        rig.clock.sleep(0.2)
        b = rig.robot.ground()
        assert isinstance(a, GroundReading) and isinstance(b, GroundReading)
        assert b.t_s >= a.t_s + 0.2 - 1e-6
        s = rig.robot.speeds()
        assert isinstance(s, WheelSpeeds) and s.t_s >= b.t_s

    def test_ground_sensors_read_white_off_the_tape_and_black_on_it(self, rig: Rig) -> None:
        if rig.robot.truth() is None:
            pytest.skip("this backend cannot be placed on a known pose")
        rig.robot.place(OFF_TAPE)
        white = settle_ground(rig)
        rig.robot.place(ON_TAPE)
        black = settle_ground(rig)
        for side in ("left", "right"):
            w, b = getattr(white, side), getattr(black, side)
            assert w > 500, f"{side} sensor off the tape reads {w}, not white"
            assert b < 0.3 * w, f"{side} sensor on the tape reads {b}, not black (white {w})"

    def test_driving_straight_for_1s_at_speed_100_advances_by_speed_times_scale_within_1_percent(
        self, rig: Rig
    ) -> None:
        robot = rig.robot
        if robot.truth() is None or robot.speed_scale_mm_s_per_unit is None:
            pytest.skip("this backend knows no true pose or speed scale")
        robot.place(OFF_TAPE)
        robot.set_targets(100, 100)
        rig.clock.sleep(0.5)  # let the on-robot speed loop settle
        p0 = robot.truth()
        rig.clock.sleep(1.0)
        p1 = robot.truth()
        robot.stop()
        moved_m = math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m)
        expected_m = 100 * robot.speed_scale_mm_s_per_unit / 1000.0
        assert moved_m == pytest.approx(expected_m, rel=0.01)
        assert abs(math.remainder(p1.yaw_rad - p0.yaw_rad, math.tau)) < math.radians(2)

    def test_measured_speeds_follow_the_targets(self, rig: Rig) -> None:
        rig.robot.place(OFF_TAPE) if rig.robot.truth() is not None else None
        rig.robot.set_targets(150, -150)
        rig.clock.sleep(0.6)
        s = rig.robot.speeds()
        rig.robot.stop()
        assert s.left == pytest.approx(150, abs=25)
        assert s.right == pytest.approx(-150, abs=25)

    def test_placing_the_robot_sets_its_true_pose(self, rig: Rig) -> None:
        if rig.robot.truth() is None:
            pytest.skip("this backend knows no true pose")
        target = Pose2D(1.2, 1.3, 0.5)
        rig.robot.place(target)
        got = rig.robot.truth()
        assert got.x_m == pytest.approx(target.x_m, abs=0.005)
        assert got.y_m == pytest.approx(target.y_m, abs=0.005)
        assert math.remainder(got.yaw_rad - target.yaw_rad, math.tau) == pytest.approx(0, abs=0.02)

    def test_targets_are_checked_and_clipped(self, rig: Rig) -> None:
        with pytest.raises(ValueError):
            rig.robot.set_targets(float("nan"), 0)
        with pytest.raises(ValueError):
            rig.robot.set_targets(0, 40000)
        rig.robot.set_targets(900, -900)
        assert rig.robot.targets == (500, -500)
        rig.robot.stop()
        assert rig.robot.targets == (0, 0)

    def test_closing_twice_is_fine_and_a_closed_robot_refuses_work(self, rig: Rig) -> None:
        rig.robot.set_targets(100, 100)
        rig.close()
        rig.close()
        assert rig.robot.closed
        with pytest.raises(LifecycleError):
            rig.robot.ground()
        with pytest.raises(LifecycleError):
            rig.robot.set_targets(1, 1)
