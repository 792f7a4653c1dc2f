"""The playground helper's start: a try that crashes is started again with its output logged, a robot port
held by another socket is waited for, and the driver may connect the moment the helper returns."""

from __future__ import annotations

import logging
import socket
import threading

import pytest

import opencsi.hardware.playground as playground_mod
from opencsi.errors import BackendError
from opencsi.parts.clock import WallClock
from opencsi.parts.robot import Pose2D
from tests.hil.conftest import TAPE, TAPE_START

pytestmark = [pytest.mark.hil, pytest.mark.slow]


@pytest.fixture
def needs_playground():
    reason = playground_mod.playground_missing_reason()
    if reason:
        print(f"SKIP hardware-in-the-loop: {reason}")
        pytest.skip(reason)


def test_a_try_that_crashes_is_logged_with_its_output_and_started_again(
    needs_playground, tmp_path, monkeypatch, caplog
) -> None:
    mark = tmp_path / "crashed-once"
    wrapper = tmp_path / "asebaplayground-crashing-once"
    wrapper.write_text(
        "#!/bin/sh\n"
        f'if [ ! -e "{mark}" ]; then touch "{mark}"; echo "first start: crashing"; kill -SEGV $$; fi\n'
        f'exec {playground_mod.PLAYGROUND_BIN} "$@"\n'
    )
    wrapper.chmod(0o755)
    monkeypatch.setattr(playground_mod, "PLAYGROUND_BIN", str(wrapper))
    robot = playground_mod.PlaygroundRobot(TAPE_START, 0)
    with caplog.at_level(logging.WARNING, logger="opencsi.hardware.playground"):
        with playground_mod.Playground([robot], lines=[TAPE], workdir=tmp_path / "pg") as pg:
            assert len(pg.start_report) == 2, pg.start_report
            assert "exited with -11" in pg.start_report[0] and "up" in pg.start_report[1]
            assert pg.pose().x_m == pytest.approx(TAPE_START.x_m, abs=1e-3)
    assert "first start: crashing" in caplog.text and "trying again" in caplog.text


def test_a_robot_port_held_by_a_client_socket_is_waited_for_and_named_if_it_stays_held(
    needs_playground, tmp_path, caplog
) -> None:
    with socket.socket() as peer:
        peer.bind(("127.0.0.1", 0))
        peer.listen()
        client = socket.socket()
        client.bind(("127.0.0.1", 0))
        port = client.getsockname()[1]
        client.connect(peer.getsockname())
        conn, _ = peer.accept()

        def release() -> None:  # the peer closes first, so no TIME_WAIT is left on `port`
            conn.close()
            client.recv(1)
            client.close()

        robot = playground_mod.PlaygroundRobot(TAPE_START, port)
        with pytest.raises(BackendError, match=rf"TCP port\(s\) \[{port}\] still held.*ESTABLISHED"):
            playground_mod.Playground([robot], workdir=tmp_path / "held", start_timeout_s=0.5)
        threading.Timer(0.3, release).start()
        with caplog.at_level(logging.INFO, logger="opencsi.hardware.playground"):
            with playground_mod.Playground([robot], workdir=tmp_path / "released") as pg:
                assert pg.alive and pg.start_report[-1].startswith("try 1: up")
    assert "bindable after" in caplog.text


@pytest.mark.parametrize("n", range(3))
def test_the_driver_may_connect_the_moment_the_playground_is_up(playground_factory, n) -> None:
    """A connect probe by the helper before the driver's connection crashed 6 of 12 fresh playgrounds on a
    loaded machine; the helper now reads listening from the kernel, so this connection is the first."""
    from opencsi.hardware.thymio import ThymioRobot

    pg = playground_factory(pose=Pose2D(0.6, 1.0, 0.0))
    robot = ThymioRobot(pg.url() + "?reconnect_s=0", clock=WallClock())
    try:
        robot.speeds()
    finally:
        robot.close()
    assert pg.alive, f"the playground died when the driver connected: {pg.log_path.read_text()}"
