"""The robot contract on the real Thymio driver talking to a Thymio in Aseba Playground (socket://)."""

from __future__ import annotations

import math
import time

import pytest

from opencsi.hardware.thymio import ThymioRobot
from opencsi.parts.clock import WallClock
from opencsi.parts.rig import Rig
from opencsi.parts.robot import Pose2D
from tests.contract.robot_contract import OFF_TAPE, RobotContract

pytestmark = [pytest.mark.hil, pytest.mark.slow]


@pytest.fixture
def rig(playground):
    clock = WallClock()
    # watchdog_s above the contract's longest pause between calls; truth from the playground's D-Bus
    robot = ThymioRobot(playground.url() + "?watchdog_s=2", clock=clock, truth=playground.truth())
    r = Rig(robot=robot, radio=None, clock=clock)
    yield r
    r.close()


class TestThymioInPlaygroundContract(RobotContract):
    pass


def _drive_until_prox_events(robot, n: int, *, timeout_s: float) -> None:
    """Keep both targets at 200 (a host that keeps talking, as a control loop does) until ``n`` more prox
    events have arrived. The simulated Thymio fires prox every 10th tick of its 100 Hz timer in simulated
    time (aseba targets/playground/robots/thymio2/Thymio2.cpp, timer100HzTimeout), so the events are the
    playground's own clock: it falls behind the wall clock when the CPU is busy."""
    start, t0, renewed = robot.pushed["ground"], time.monotonic(), 0.0
    while robot.pushed["ground"] < start + n:
        now = time.monotonic()
        assert now - t0 < timeout_s, f"{robot.pushed['ground'] - start} of {n} prox events in {timeout_s} s"
        if now - renewed > 0.05:
            robot.set_targets(200, 200)
            renewed = now
        time.sleep(0.002)


def test_a_target_of_200_for_3_s_moves_about_20_cm_in_the_playground(rig) -> None:
    """Enki's 0.332 mm/s per unit (docs/reference.md §2), timed by the playground's simulated clock (prox
    events at 10 Hz of simulated time), so a playground that lags behind real time on a busy CPU (0.301 of
    the wall-clock speed measured in one CI run) does not fail it. Both ends are sampled the same way just
    after a prox event arrives; the truth moves in 30 ms physics ticks (2 mm of the 200), hence 5 %."""
    prox_hz = 10.0  # Thymio2.cpp: EVENT_PROX every 10 ticks of timer100Hz
    rig.robot.place(OFF_TAPE)
    _drive_until_prox_events(rig.robot, 3, timeout_s=5.0)  # up to speed, and in step with the events
    p0 = rig.robot.truth()
    n_events = 30
    _drive_until_prox_events(rig.robot, n_events, timeout_s=15.0)
    p1 = rig.robot.truth()
    rig.robot.stop()
    speed_mm_s = math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m) * 1000 / (n_events / prox_hz)
    assert speed_mm_s / 200 == pytest.approx(0.332, rel=0.05)


def test_ground_and_speeds_arrive_from_the_robot_at_its_own_rates(rig) -> None:
    # judged by the playground's own clock: ground readings come with the prox event, every 10th tick of
    # the 100 Hz timer (10 Hz of simulated time), speeds with the motor event on every tick (100 Hz;
    # aseba targets/playground/robots/thymio2/Thymio2.cpp, timer100HzTimeout): about 10 speed events per
    # prox event (9.6 and 9.9 measured), however far the playground lags real time.
    robot = rig.robot
    s0 = robot.pushed["speeds"]
    _drive_until_prox_events(robot, 10, timeout_s=30.0)
    speeds = robot.pushed["speeds"] - s0
    robot.stop()
    assert 6.0 <= speeds / 10 <= 14.0, f"{speeds} speed events per 10 prox events, expected ~100"
    print(f"speed events per prox event: {speeds / 10:.1f}")


def test_the_robot_stops_itself_when_the_host_dies(playground) -> None:
    """The lease program: no renewal (a dead host) → both targets 0 within watchdog_s, robot-side."""
    robot = ThymioRobot(playground.url() + "?watchdog_s=0.5", clock=WallClock(), truth=playground.truth())
    robot.place(Pose2D(1.5, 1.5, 0.0))
    robot._stop_guard.set()  # the host process 'dies': nothing renews the lease any more
    robot._guard.join()
    robot.set_targets(200, 200)
    p0 = robot.truth()
    time.sleep(1.0)
    targets = robot._node.get("motor.left.target", "motor.right.target")
    p1 = robot.truth()
    time.sleep(0.3)
    p2 = robot.truth()
    robot.close()
    assert targets == [0, 0]
    assert p1.x_m - p0.x_m < 0.55 * 0.066 + 0.01, "drove longer than the 0.5 s lease"
    assert abs(p2.x_m - p1.x_m) < 0.002, "still moving after the lease ran out"
