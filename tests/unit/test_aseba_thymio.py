"""ThymioRobot against the in-process Aseba peer: the robot contract, URL options, safety and reconnects."""

from __future__ import annotations

import time

import pytest

from opencsi.config import Config, RobotConfig
from opencsi.errors import ConfigError, RobotError, RobotTimeout
from opencsi.hardware.aseba import Msg
from opencsi.hardware.aseba_peer import AsebaPeer
from opencsi.hardware.thymio import ThymioRobot, lease_program, parse_robot_url
from opencsi.parts.clock import WallClock
from opencsi.parts.rig import Rig
from tests.contract.robot_contract import RobotContract


def wait_for(predicate, timeout_s: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


@pytest.fixture
def peer():
    with AsebaPeer() as p:
        yield p


@pytest.fixture
def rig(peer):
    clock = WallClock()
    # watchdog_s above the contract's longest pause between calls (0.6 s)
    robot = ThymioRobot(peer.url + "?timeout_s=0.3&watchdog_s=0.8&reconnect_s=0.5", clock=clock)
    r = Rig(robot=robot, radio=None, clock=clock)
    yield r
    r.close()


class TestThymioOnAsebaPeerContract(RobotContract):
    """The same contract as the twins; the peer knows no true pose, so those cases skip."""


def test_the_url_carries_driver_options_and_rejects_unknown_ones() -> None:
    transport, opts = parse_robot_url("socket://localhost:33334?timeout_s=0.2&tries=3&truth=playground")
    assert transport == "socket://localhost:33334"
    assert (opts.timeout_s, opts.tries, opts.truth) == (0.2, 3, "playground")
    assert parse_robot_url("serial:///dev/ttyACM0")[0] == "serial:///dev/ttyACM0"
    with pytest.raises(ConfigError, match="unknown option 'speed'"):
        parse_robot_url("socket://localhost:1?speed=3")
    with pytest.raises(ConfigError, match="not a float"):
        parse_robot_url("socket://localhost:1?timeout_s=fast")


def test_the_registry_builds_a_thymio_rig_from_a_hardware_config(peer) -> None:
    from opencsi.parts.clock import BuildContext
    from opencsi.registry import load, robot_spec

    config = Config(backend="hardware", robot=RobotConfig(url=peer.url))
    assert robot_spec(config) == "thymio"
    cls = load("robot", "thymio")
    robot = cls.from_config(config, BuildContext(clock=WallClock()))
    try:
        assert robot.ground().left == 900
    finally:
        robot.close()


def test_one_set_variables_carries_both_targets(rig, peer) -> None:
    rig.robot.set_targets(100, 90)
    offset = peer.layout["motor.left.target"][0]
    assert wait_for(lambda: peer.read("motor.left.target") == [100])
    target_writes = [f.words() for f in peer.set_variable_frames() if f.words()[1] == offset]
    assert target_writes[-1] == [1, offset, 100, 90]


def test_the_lease_program_is_loaded_and_renewed_while_the_host_talks(rig, peer) -> None:
    assert wait_for(lambda: any(f.type == Msg.RUN for f in peer.frames))
    assert any(f.type == Msg.SET_BYTECODE for f in peer.frames)
    lease_at = sum(size for _, size in peer.layout.values())
    for _ in range(4):
        rig.robot.ground()
    # watchdog_s x the 100 Hz motor event
    assert wait_for(lambda: peer.memory[lease_at] == round(0.8 * 100)), peer.memory[lease_at]


def test_the_lease_program_follows_the_node_description() -> None:
    from opencsi.hardware.aseba import NodeDescription, Variable

    names = [
        ("a", 3),
        ("prox.ground.delta", 2),
        ("motor.left.target", 1),
        ("motor.right.target", 1),
        ("motor.left.speed", 1),
        ("motor.right.speed", 1),
    ]
    offset, variables = 0, {}
    for name, size in names:
        variables[name] = Variable(name, offset, size)
        offset += size
    desc = NodeDescription(1, "thymio-II", 5, 1534, 32, 600, variables, ("x", "motor", "prox"), ())
    code, lease = lease_program(desc)
    assert lease == 9  # the first word after the named variables
    assert code[0] == 5 and code[1] == 0xFFFE - 1 and code[3] == 0xFFFE - 2  # events by description index
    assert code[2] == 5 and code[code[2]] == 0x3000 | lease  # motor handler starts by loading the lease
    assert code[code[4]] == 0xB000 and code[code[4] + 1 : code[4] + 3] == [3, 2]  # emit delta, 2 words
    motor = code[code[2] : code[4]]
    assert motor[-4:] == [0xB001, 7, 2, 0x0000]  # ... then emit both speeds and stop
    for at in (2, 10):  # both conditional branches land on that emit
        assert motor[at] >> 12 == 0xA and at + motor[at + 1] == len(motor) - 4
    stores = {w & 0xFFF for w in code[5:] if w >> 12 == 0x4}
    assert stores == {lease, 5, 6}  # it writes only the lease and the two motor targets


def test_the_host_side_watchdog_stops_the_motors_when_the_host_goes_silent(rig, peer) -> None:
    rig.robot.set_targets(200, 200)
    assert wait_for(lambda: peer.read("motor.left.target") == [200])
    assert wait_for(lambda: peer.read("motor.left.target") == [0], timeout_s=2.0)
    assert rig.robot.watchdog_stops == 1


def test_a_request_that_times_out_stops_the_motors_and_names_the_variable(rig, peer) -> None:
    rig.robot.set_targets(150, 150)
    peer.faults.mute_offsets = {peer.layout["motor.left.speed"][0]}
    with pytest.raises(RobotTimeout, match="motor.left.speed"):
        rig.robot.speeds()
    assert wait_for(lambda: peer.read("motor.left.target") == [0] and peer.read("motor.right.target") == [0])


def test_ground_is_polled_when_no_prox_events_arrive(rig, peer) -> None:
    peer.write("prox.ground.delta", [81, 92])
    g = rig.robot.ground()
    assert (g.left, g.right) == (81, 92)


def test_a_dropped_link_is_reopened_on_the_next_call_with_the_motors_stopped(rig, peer) -> None:
    rig.robot.set_targets(100, 100)
    peer.drop_client()
    assert wait_for(lambda: rig.robot._link.lost is not None)
    s = rig.robot.speeds()  # reconnects, then reads
    assert peer.connections == 2 and rig.robot.reconnects == 1
    assert (s.left, s.right) == (0, 0)


def test_a_link_that_stays_down_raises_after_reconnect_s_and_close_still_works(peer) -> None:
    robot = ThymioRobot(peer.url + "?timeout_s=0.2&reconnect_s=0.4", clock=WallClock())
    peer.close()
    assert wait_for(lambda: robot._link.lost is not None)
    t0 = time.monotonic()
    with pytest.raises(RobotError, match=r"unreachable.*reconnect_s=0.4.*resume the survey"):
        robot.set_targets(50, 50)
    # it gave up after trying for reconnect_s (a lower bound: a busy machine may take longer, never less)
    assert time.monotonic() - t0 >= 0.35
    robot.close()
    assert robot.closed
