"""``check_robot``: does a :class:`~opencsi.parts.robot.Robot` keep the contract the survey relies on?

The contract (``docs/extending.md``, "The robot contract"):

- ``ground()`` returns a :class:`~opencsi.parts.robot.GroundReading` of two ``prox.ground.delta`` values in
  0..1023, stamped by the rig's clock (a later reading after ``clock.sleep(dt)`` is at least ``dt`` later);
- ``speeds()`` returns :class:`~opencsi.parts.robot.WheelSpeeds` stamped the same way;
- ``set_targets`` rejects a non-finite or out-of-int16 target with ``ValueError``, clips to ±500 and
  remembers what it set; ``stop()`` sets (0, 0);
- with ``drive=True``: the measured speeds follow the targets within ``speed_tolerance`` units;
- where the robot knows its true pose: ``place(pose)`` puts it there, and driving straight at 100 units
  moves it forward (by ``speed_scale_mm_s_per_unit`` within 5 % where the robot declares a scale);
- where the robot claims to be :attr:`~opencsi.parts.robot.Robot.repeatable`: placed at the same pose and
  given the same commands again, later, it reads and moves exactly as the first time;
- ``close()`` writes zero targets to the backend (the motors stop), is safe twice, and a closed robot
  refuses work with :class:`~opencsi.errors.LifecycleError`.

A check that fails raises :class:`~opencsi.testing.ContractError` naming the robot, the call and the value.
"""

from __future__ import annotations

import math
from typing import Any

from opencsi.errors import LifecycleError
from opencsi.parts.clock import Clock
from opencsi.parts.rig import Rig
from opencsi.parts.robot import (
    GROUND_DELTA_MAX,
    MOTOR_TARGET_LIMIT,
    GroundReading,
    Pose2D,
    Robot,
    WheelSpeeds,
)
from opencsi.testing import ContractError, door

#: slack on time stamps: a clock's float arithmetic, not a tolerance on behaviour
_TIME_EPS_S = 1e-6


def _fail(robot: Any, call: str, what: str) -> ContractError:
    return ContractError(f"robot {type(robot).__name__}: {call}: {what}")


def _rig_parts(rig_or_robot: Rig | Robot, clock: Clock | None) -> tuple[Robot, Clock, Rig | None]:
    if isinstance(rig_or_robot, Rig):
        return rig_or_robot.robot, clock or rig_or_robot.clock, rig_or_robot
    if not isinstance(rig_or_robot, Robot):
        raise ContractError(
            f"check_robot: {rig_or_robot!r} is neither a Rig, a Robot, a robot spec nor a Robot class "
            "(opencsi.parts.robot.Robot)"
        )
    return rig_or_robot, clock or rig_or_robot.clock, None


def _check_reading(robot: Robot, call: str, value: Any, kind: type, lo: int, hi: int) -> None:
    if not isinstance(value, kind):
        raise _fail(robot, call, f"returned {value!r}, not a {kind.__name__}")
    for side in ("left", "right"):
        v = getattr(value, side)
        if isinstance(v, bool) or not isinstance(v, int):
            raise _fail(robot, call, f"{side} = {v!r} is not an int")
        if not lo <= v <= hi:
            raise _fail(robot, call, f"{side} = {v} is outside {lo}..{hi}")
    if not math.isfinite(value.t_s):
        raise _fail(robot, call, f"time stamp t_s = {value.t_s!r} is not finite")


def _check_readings(robot: Robot, clock: Clock) -> None:
    t_before = clock.now()
    a = robot.ground()
    _check_reading(robot, "ground()", a, GroundReading, 0, GROUND_DELTA_MAX)
    if a.t_s < t_before - _TIME_EPS_S:
        raise _fail(robot, "ground()", f"stamped {a.t_s} s, before the clock's {t_before} s when asked")
    clock.sleep(0.2)
    b = robot.ground()
    _check_reading(robot, "ground()", b, GroundReading, 0, GROUND_DELTA_MAX)
    if b.t_s < a.t_s + 0.2 - _TIME_EPS_S:
        raise _fail(
            robot,
            "ground() after clock.sleep(0.2)",
            f"stamped {b.t_s} s, less than 0.2 s after the previous reading's {a.t_s} s: "
            "readings must be stamped by the rig's clock",
        )
    s = robot.speeds()
    _check_reading(robot, "speeds()", s, WheelSpeeds, -(2**15), 2**15 - 1)
    if s.t_s < b.t_s - _TIME_EPS_S:
        raise _fail(robot, "speeds()", f"stamped {s.t_s} s, before the ground reading's {b.t_s} s")


def _check_targets(robot: Robot) -> None:
    for bad in (float("nan"), float("inf")):
        try:
            robot.set_targets(bad, 0)
        except ValueError:
            pass
        else:
            raise _fail(robot, f"set_targets({bad}, 0)", "accepted a non-finite target")
    try:
        robot.set_targets(0, 40000)
    except ValueError:
        pass
    else:
        raise _fail(robot, "set_targets(0, 40000)", "accepted a target outside int16")
    limit = MOTOR_TARGET_LIMIT
    robot.set_targets(2 * limit, -2 * limit)
    if robot.targets != (limit, -limit):
        raise _fail(
            robot, f"set_targets({2 * limit}, {-2 * limit})", f"targets = {robot.targets}, not clipped"
        )
    robot.stop()
    if robot.targets != (0, 0):
        raise _fail(robot, "stop()", f"targets = {robot.targets}, not (0, 0)")


def _check_speeds_follow(robot: Robot, clock: Clock, tolerance: int, settle_s: float) -> None:
    robot.set_targets(150, -150)
    clock.sleep(settle_s)
    s = robot.speeds()
    robot.stop()
    if abs(s.left - 150) > tolerance or abs(s.right + 150) > tolerance:
        raise _fail(
            robot,
            f"speeds() {settle_s} s after set_targets(150, -150)",
            f"measured ({s.left}, {s.right}), more than {tolerance} units from the targets",
        )
    clock.sleep(settle_s)


def _check_truth(robot: Robot, clock: Clock, start: Pose2D, settle_s: float) -> None:
    robot.place(start)
    got = robot.truth()
    if not isinstance(got, Pose2D):
        raise _fail(robot, "truth() after place()", f"returned {got!r}, not a Pose2D")
    if math.hypot(got.x_m - start.x_m, got.y_m - start.y_m) > 0.005:
        raise _fail(robot, f"place({start})", f"truth() is {got}, more than 5 mm away")
    if abs(math.remainder(got.yaw_rad - start.yaw_rad, math.tau)) > 0.02:
        raise _fail(robot, f"place({start})", f"truth() heads {got.yaw_rad:.3f} rad, not {start.yaw_rad:.3f}")
    if robot.targets != (0, 0):
        raise _fail(robot, "place()", f"left the targets at {robot.targets}; placing stops the motors")
    robot.set_targets(100, 100)
    clock.sleep(settle_s)  # let an on-robot speed loop settle
    p0 = robot.truth()
    clock.sleep(1.0)
    p1 = robot.truth()
    robot.stop()
    dx, dy = p1.x_m - p0.x_m, p1.y_m - p0.y_m
    ahead_m = dx * math.cos(p0.yaw_rad) + dy * math.sin(p0.yaw_rad)
    call = "truth() over 1 s at set_targets(100, 100)"
    if ahead_m <= 0:
        raise _fail(robot, call, f"moved {ahead_m * 1000:.1f} mm forward: positive targets drive forward")
    scale = robot.speed_scale_mm_s_per_unit
    if scale is not None:
        expected_m = 100 * scale / 1000.0
        if abs(ahead_m - expected_m) > 0.05 * expected_m:
            raise _fail(
                robot,
                call,
                f"moved {ahead_m * 1000:.1f} mm, not 100 units x {scale} mm/s per unit = "
                f"{expected_m * 1000:.1f} mm (within 5 %)",
            )


def _repeat_run(robot: Robot, clock: Clock, start: Pose2D) -> list[tuple]:
    """Readings and true poses (no time stamps) of a short drive from ``start``: a curve, then a stop."""
    robot.place(start)
    out = []
    for targets, steps in (((120, 80), 30), ((0, 0), 20)):
        robot.set_targets(*targets)
        for _ in range(steps):
            clock.sleep(0.01)
            g, s, t = robot.ground(), robot.speeds(), robot.truth()
            out.append((g.left, g.right, s.left, s.right, t.x_m, t.y_m, t.yaw_rad))
    return out


def _check_repeatable(robot: Robot, clock: Clock, start: Pose2D) -> None:
    first = _repeat_run(robot, clock, start)
    clock.sleep(0.37)  # the second run starts at another time, with the clock's history behind it
    second = _repeat_run(robot, clock, start)
    for i, (a, b) in enumerate(zip(first, second, strict=True)):
        if a != b:
            raise _fail(
                robot,
                f"place({start}) and the same commands again (repeatable = True)",
                f"step {i} read/moved {b}, the first time {a}: a repeatable robot repeats exactly",
            )


def _check_close(robot: Robot, rig: Rig | None) -> None:
    """Closing stops the motors: the last targets written to the backend are (0, 0)."""
    written: list[tuple[int, int]] = []
    hook = robot._write_targets

    def spy(left: int, right: int) -> None:
        written.append((left, right))
        hook(left, right)

    robot.set_targets(100, 100)
    robot._write_targets = spy  # an instance attribute over the class's hook, for this check only
    try:
        (rig or robot).close()
    finally:
        del robot._write_targets
    call = "rig.close()" if rig is not None else "close()"
    if not written or written[-1] != (0, 0):
        raise _fail(
            robot,
            call,
            f"the targets written while closing were {written or 'none'}: closing must stop the motors",
        )
    if not robot.closed:
        raise _fail(robot, call, "robot.closed is False after close()")
    try:
        (rig or robot).close()
    except Exception as exc:
        raise _fail(robot, f"{call} twice", f"raised {type(exc).__name__}: {exc}") from exc
    for name, args in (("ground", ()), ("speeds", ()), ("set_targets", (1, 1)), ("truth", ())):
        try:
            getattr(robot, name)(*args)
        except LifecycleError:
            continue
        except Exception as exc:
            raise _fail(
                robot, f"{name}() after close()", f"raised {type(exc).__name__}, not LifecycleError"
            ) from exc
        raise _fail(robot, f"{name}() after close()", "worked; a closed robot must refuse work")


def check_robot(
    rig_or_robot: Rig | Robot | str | type,
    *,
    clock: Clock | None = None,
    drive: bool = True,
    start: Pose2D | None = None,
    speed_tolerance: int = 25,
    settle_s: float = 0.6,
    close: bool = True,
) -> None:
    """Exercise a robot's contract; raise :class:`~opencsi.testing.ContractError` on the first breach.

    Args:
        rig_or_robot: a :class:`~opencsi.parts.rig.Rig` (its robot and clock are checked, and closing the rig
            must stop the motors), a :class:`~opencsi.parts.robot.Robot` (its own ``clock``), or a
            built-in name, a spec (``"myrobot.py:MyRobot"``) or a Robot class, built into a rig on the
            default config (the PyBullet twin's world and clock, no radio).
        clock: the clock the readings are stamped by, if not the rig's or robot's.
        drive: drive the wheels (150 / -150 units for ``settle_s``: the robot turns on the spot; with a
            true pose also 1 s straight ahead at 100 units). Leave False for a robot on a desk.
        start: where to place a robot that knows its true pose before driving straight (default: the
            pose it stands in).
        speed_tolerance: how far, in Thymio units, measured speeds may be from their targets.
        settle_s: how long the wheels get to reach a target (the Thymio's speed loop: about 0.5 s).
        close: finish by closing it (checks that closing stops the motors; the robot is unusable after).
    """
    if isinstance(rig_or_robot, str | type):
        with door.default_rig("robot", rig_or_robot, "check_robot") as built:
            check_robot(
                built,
                clock=clock,
                drive=drive,
                start=start,
                speed_tolerance=speed_tolerance,
                settle_s=settle_s,
                close=close,
            )
        return
    robot, clock, rig = _rig_parts(rig_or_robot, clock)
    if robot.closed:
        raise _fail(robot, "closed", "the robot is closed before the check")
    _check_readings(robot, clock)
    _check_targets(robot)
    if drive:
        _check_speeds_follow(robot, clock, speed_tolerance, settle_s)
        truth = robot.truth()
        if truth is not None:
            _check_truth(robot, clock, start or truth, settle_s)
            if robot.repeatable:
                _check_repeatable(robot, clock, start or truth)
    if close:
        _check_close(robot, rig)
