"""The Aseba link against a real peer over TCP (opencsi.hardware.aseba_peer), faults injected, and real
ptys."""

from __future__ import annotations

import os
import time

import pytest

from opencsi.errors import RobotError, RobotTimeout
from opencsi.hardware.aseba import AsebaLink, AsebaNode, Msg, open_port
from opencsi.hardware.aseba_peer import AsebaPeer


@pytest.fixture
def peer():
    with AsebaPeer() as p:
        yield p


@pytest.fixture
def node(peer):
    link = AsebaLink(peer.url, timeout_s=0.3, keepalive_s=0.1)
    yield AsebaNode(link, tries=2)
    link.close()


def test_list_nodes_finds_the_node_and_its_protocol_version(peer) -> None:
    link = AsebaLink(peer.url, timeout_s=0.5)
    try:
        assert link.list_nodes() == {1: 5}
    finally:
        link.close()


def test_variable_offsets_come_from_the_description_by_name(node, peer) -> None:
    desc = node.description
    assert desc.name == "thymio-II"
    # the peer lays variables out like the firmware, not like the playground (delta at 55 there)
    assert desc.variable("prox.ground.delta").offset == peer.layout["prox.ground.delta"][0] != 55
    assert desc.local_events[:2] == ("button.backward", "prox")
    assert desc.native_functions == ("math.fill",)
    with pytest.raises(RobotError, match="no variable 'motor.middle.target'"):
        desc.variable("motor.middle.target")


def test_reading_variables_returns_the_node_memory_as_int16(node, peer) -> None:
    peer.write("prox.ground.delta", [77, 1023])
    peer.write("acc", [-3, 0, 21])
    assert node.get("prox.ground.delta") == [77, 1023]
    assert node.get("acc") == [-3, 0, 21]


def test_both_motor_targets_go_in_one_set_variables_message(node, peer) -> None:
    node.set(["motor.left.target", "motor.right.target"], [120, -120])
    deadline = time.monotonic() + 1
    while peer.read("motor.left.target") != [120] and time.monotonic() < deadline:
        time.sleep(0.01)
    frames = peer.set_variable_frames()
    assert len(frames) == 1
    assert frames[0].words() == [1, peer.layout["motor.left.target"][0], 120, -120]


def test_variables_that_are_not_adjacent_cannot_be_set_in_one_message(node) -> None:
    with pytest.raises(RobotError, match="not adjacent"):
        node.set(["motor.left.target", "acc"], [0, 0, 0, 0])


def test_garbage_before_a_reply_is_skipped_and_the_reply_still_read(node, peer) -> None:
    peer.faults.garbage = bytes([0x07, 0xFF, 0x90, 0x05, 0x12, 0x00, 0x00, 0xA0, 0x33])
    peer.faults.garbage_every_reply = True
    peer.write("prox.ground.delta", [500, 501])
    for _ in range(5):
        assert node.get("prox.ground.delta") == [500, 501]
    assert node.link.decoder.dropped_bytes >= 5 * 9
    assert node.link.stats.timeouts == 0


def test_a_reply_torn_in_two_with_a_pause_is_reassembled(node, peer) -> None:
    peer.faults.tear_pause_s = 0.05
    peer.write("prox.ground.delta", [10, 20])
    assert node.get("prox.ground.delta") == [10, 20]


def test_a_request_without_answer_times_out_naming_the_variable(node, peer) -> None:
    peer.faults.mute_offsets = {peer.layout["motor.left.speed"][0]}
    t0 = time.monotonic()
    with pytest.raises(RobotTimeout, match=r"motor\.left\.speed\+motor\.right\.speed"):
        node.get("motor.left.speed", "motor.right.speed")
    waited_s = time.monotonic() - t0
    # judged by the link's own counts: two tries, each timed out; the wait only bounds them from below (a
    # loaded machine may take longer, never shorter than the two 0.3 s timeouts)
    assert waited_s >= 0.55, f"2 tries x 0.3 s cannot take {waited_s:.2f} s"
    assert node.link.stats.retries == 1 and node.link.stats.timeouts == 2
    assert node.get("prox.ground.delta")  # the link is still usable


def test_a_dropped_connection_is_detected_and_later_writes_fail(node, peer) -> None:
    peer.drop_client()
    deadline = time.monotonic() + 2
    while node.link.lost is None and time.monotonic() < deadline:
        time.sleep(0.01)
    assert node.link.lost is not None and "lost" in str(node.link.lost)
    with pytest.raises(RobotError):
        node.set(["motor.left.target", "motor.right.target"], [0, 0])


def _keepalives(peer: AsebaPeer) -> list:
    return [f for f in peer.frames if f.type == Msg.INVALID]


def _wait_until(done, what: str, timeout_s: float = 10.0) -> None:
    """Wait for an event the reader threads bring about; the bound only catches one that never comes."""
    deadline = time.monotonic() + timeout_s
    while not done():
        assert time.monotonic() < deadline, f"{what} did not happen within {timeout_s} s"
        time.sleep(0.005)


def test_an_idle_link_sends_keepalives_by_its_clock_that_the_node_ignores(peer) -> None:
    """The keep-alive follows the link's own clock (driven by hand here), not the wall clock: one per
    ``keepalive_s`` of it without a write, none while it stands still."""
    now_s = [0.0]
    link = AsebaLink(peer.url, timeout_s=1.0, keepalive_s=0.1, clock=lambda: now_s[0])
    try:
        node = AsebaNode(link, tries=2)
        assert node.get("prox.ground.delta") is not None  # a round trip: the reader thread is running
        assert _keepalives(peer) == [] and link.stats.keepalives == 0
        for n in (1, 2):
            now_s[0] += 0.15  # idle for more than keepalive_s of the link's clock
            _wait_until(
                lambda n=n: link.stats.keepalives == n and len(_keepalives(peer)) == n, f"keepalive {n}"
            )
        # the clock stands still: a request and its answer (a turn of the reader loop after the last
        # keep-alive) bring no third one, and the node ignores the two it got
        assert node.get("prox.ground.delta") is not None
        assert len(_keepalives(peer)) == 2 and link.stats.keepalives == 2
        assert all(f.payload == b"" for f in _keepalives(peer))
    finally:
        link.close()


def test_a_socket_with_no_listener_gives_an_error_naming_the_address() -> None:
    from opencsi.hardware.playground import free_tcp_port

    port = free_tcp_port()
    with pytest.raises(RobotError, match=f"socket://127.0.0.1:{port}.*listening"):
        AsebaLink(f"socket://127.0.0.1:{port}")


# ------------------------------------------------------------------------------------ real ttys


def test_a_serial_port_that_does_not_exist_gives_the_plug_in_hint() -> None:
    with pytest.raises(RobotError, match=r"/dev/ttyACM_opencsi_absent does not exist.*0617:000a"):
        open_port("serial:///dev/ttyACM_opencsi_absent")


def test_a_serial_port_held_by_another_program_gives_a_clear_error_naming_it() -> None:
    import serial

    master, slave = os.openpty()
    path = os.ttyname(slave)
    holder = serial.Serial()
    holder.port, holder.exclusive = path, True
    holder.open()  # another program holding the port exclusively, as Thymio Suite would
    try:
        with pytest.raises(RobotError) as err:
            open_port(f"serial://{path}")
        text = str(err.value)
        assert path in text and "held by another program" in text
        assert "ModemManager" in text and "fuser" in text
    finally:
        holder.close()
        os.close(master)
        os.close(slave)


def test_the_link_talks_over_a_real_tty_with_the_serial_scheme() -> None:
    """A pty is a real tty: frames written on its master side reach the link through serial://."""
    import threading

    from opencsi.hardware.aseba import encode_frame, encode_words

    master, slave = os.openpty()
    path = os.ttyname(slave)
    link = AsebaLink(f"serial://{path}", timeout_s=1.0, keepalive_s=0)
    try:

        def answer() -> None:
            data = b""
            while len(data) < 12:
                data += os.read(master, 64)
            os.write(master, encode_frame(Msg.VARIABLES, encode_words([55, 321, -321]), source=1))

        t = threading.Thread(target=answer, daemon=True)
        t.start()
        assert link.get_variables(1, 55, 2, name="prox.ground.delta") == [321, -321]
        t.join(1)
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_bytes_left_in_a_tty_before_opening_are_flushed_not_decoded() -> None:
    """What a previous program or a replug left half-read must not be taken for an answer (pyserial's open
    flushes the input queue and open_port flushes again after taking the lock)."""
    import tty

    from opencsi.hardware.aseba import encode_frame, encode_words

    master, slave = os.openpty()
    tty.setraw(slave)  # a raw line, as a CDC-ACM port is: bytes wait in the input queue, unechoed
    path = os.ttyname(slave)
    os.write(master, encode_frame(Msg.VARIABLES, encode_words([55, 1, 2]), source=1))  # stale
    time.sleep(0.05)
    link = AsebaLink(f"serial://{path}", timeout_s=0.2, keepalive_s=0)
    try:
        time.sleep(0.1)
        assert link.stats.frames_in == 0
        assert link.decoder.pending_bytes == 0
    finally:
        link.close()
        os.close(master)
        os.close(slave)
