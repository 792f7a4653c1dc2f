"""The robot contract on the real Thymio driver talking to a Thymio in Aseba Playground (socket://)."""

from __future__ import annotations

import math
import time

import pytest

from hardware.thymio import ThymioRobot
from opencsi.rig import Pose2D, Rig, WallClock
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


def test_a_target_of_200_for_3_s_moves_about_20_cm_in_the_playground(rig) -> None:
    """Enki's 0.332 mm/s per unit (REFERENCE.md §2). The playground steps in 30 ms ticks and falls behind
    real time when the CPU is busy (0.309-0.328 measured here at load 3 on 2 cores), hence 8 %."""
    rig.robot.place(OFF_TAPE)
    rig.robot.set_targets(200, 200)
    time.sleep(0.3)
    p0, t0 = rig.robot.truth(), time.monotonic()
    while time.monotonic() - t0 < 3.0:
        rig.robot.set_targets(200, 200)  # a host that keeps talking, as a control loop does
        time.sleep(0.05)
    p1, t1 = rig.robot.truth(), time.monotonic()
    rig.robot.stop()
    speed_mm_s = math.hypot(p1.x_m - p0.x_m, p1.y_m - p0.y_m) * 1000 / (t1 - t0)
    assert speed_mm_s / 200 == pytest.approx(0.332, rel=0.08)


def test_ground_and_speeds_arrive_from_the_robot_at_its_own_rates(rig) -> None:
    robot = rig.robot
    g0, s0 = robot.pushed["ground"], robot.pushed["speeds"]
    time.sleep(1.0)
    ground, speeds = robot.pushed["ground"] - g0, robot.pushed["speeds"] - s0
    assert 8 <= ground <= 14, f"{ground} ground events in 1 s, expected ~10 (prox event)"
    # the firmware's motor event runs at 100 Hz; the playground's at its 30 ms physics tick
    assert speeds >= 25, f"{speeds} speed events in 1 s"
    print(f"pushed per second: ground {ground}, speeds {speeds}")


def test_the_robot_stops_itself_when_the_host_dies(playground) -> None:
    """The lease program: no renewal (a dead host) → both targets 0 within watchdog_s, robot-side."""
    robot = ThymioRobot(playground.url() + "?watchdog_s=0.5", clock=WallClock(), truth=playground.truth())
    robot.place(Pose2D(1.5, 1.5, 0.0))
    robot._stop_guard.set()  # the host process 'dies': nothing renews the lease any more
    robot._guard.join()
    robot.set_targets(200, 200)
    t0 = time.monotonic()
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
    assert time.monotonic() - t0 < 3
