"""Link faults between the real driver and Aseba Playground, injected by a TCP proxy in between."""

from __future__ import annotations

import socket
import struct
import time

import pytest

from opencsi.errors import RobotTimeout
from opencsi.hardware.aseba_peer import FaultProxy
from opencsi.hardware.thymio import ThymioRobot
from opencsi.parts.clock import WallClock
from opencsi.parts.robot import Pose2D

pytestmark = [pytest.mark.hil, pytest.mark.slow]

#: bytes that look like the start of Aseba frames but are not: a huge length, a Variables header whose
#: offset is past the node's memory, half a NodePresent
GARBAGE = (
    struct.pack("<HHH", 0xFFF0, 1, 0x9005)
    + struct.pack("<HHHH", 4, 1, 0x9005, 0x7FFF)
    + b"\x02\x00\x01\x00\x0c"
)


@pytest.mark.parametrize("program", [0, 1], ids=["polled", "pushed"])
def test_garbage_injected_on_the_link_is_skipped_and_every_read_still_succeeds(playground, program) -> None:
    """Polled: every read is a GetVariables answered through the garbage. Pushed: the lease program's
    events come through it."""
    with FaultProxy(playground.robots[0].port) as proxy:
        robot = ThymioRobot(
            proxy.url + f"?tries=3&program={program}", clock=WallClock(), truth=playground.truth()
        )
        try:
            robot.place(Pose2D(1.5, 1.5, 0.0))
            robot.set_targets(120, -120)
            time.sleep(0.3)
            proxy.garbage, proxy.garbage_every = GARBAGE, 1
            speeds, grounds = [], []
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.5:  # a 100 Hz control loop
                speeds.append(robot.speeds())
                grounds.append(robot.ground())
                robot.set_targets(120, -120)
                time.sleep(0.01)
            proxy.garbage = b""
            robot.stop()
            stats = robot._link.stats
        finally:
            robot.close()
    assert proxy.injected_bytes >= 10 * len(GARBAGE)
    assert len(speeds) >= 10  # the playground answers slowly (~30 ms) in its first seconds
    assert all(abs(s.left - 120) <= 25 and abs(s.right + 120) <= 25 for s in speeds)
    assert all(0 <= g.left <= 1023 and 0 <= g.right <= 1023 for g in grounds)
    assert stats.dropped_bytes >= 0.9 * proxy.injected_bytes and stats.resyncs >= 10


def test_a_request_with_no_answer_times_out_naming_the_variable_and_stops_the_motors(playground) -> None:
    with FaultProxy(playground.robots[0].port) as proxy:
        # program=0: no pushed speeds, so speeds() is a GetVariables that the blackhole leaves unanswered
        robot = ThymioRobot(
            proxy.url + "?timeout_s=0.3&tries=2&program=0", clock=WallClock(), truth=playground.truth()
        )
        try:
            robot.place(Pose2D(1.5, 1.5, 0.0))
            robot.set_targets(150, 150)
            time.sleep(0.2)
            proxy.blackhole = True
            t0 = time.monotonic()
            with pytest.raises(RobotTimeout, match=r"'motor\.left\.speed\+motor\.right\.speed'"):
                robot.speeds()
            waited_s = time.monotonic() - t0
            proxy.blackhole = False
            p0 = robot.truth()
            time.sleep(0.3)
            p1 = robot.truth()
        finally:
            robot.close()
    assert 0.5 < waited_s < 1.5
    assert abs(p1.x_m - p0.x_m) < 0.002, "the motors kept running after the timeout"


def test_another_client_taking_the_robot_port_is_reported_as_such(playground) -> None:
    robot = ThymioRobot(playground.url() + "?reconnect_s=0", clock=WallClock())
    try:
        other = socket.create_connection(("127.0.0.1", playground.robots[0].port))  # e.g. Aseba Studio
        deadline = time.monotonic() + 3
        while robot._link.lost is None and time.monotonic() < deadline:
            time.sleep(0.02)
        lost = str(robot._link.lost)
        other.close()
    finally:
        robot.close()
    assert "another client took this robot's port" in lost
