"""A short survey on Aseba Playground with ``backend = "hardware"``: stop spacing, true positions through
the playground's D-Bus, srsue recordings per stop, and a survey that survives the playground being killed.

The survey here is ``tests/hil/drive_along_tape.py`` (the original host loop, 19 mm tape): it tests the
driver independently of the project's follower. The same faults through the project's survey loop
(``opencsi.acquisition.survey``) are in ``test_survey_acquisition_playground.py``.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RadioConfig, RobotConfig, SurveyConfig
from opencsi.errors import RobotError
from opencsi.parts.robot import Pose2D
from opencsi.registry import make_rig
from tests.hil.conftest import TAPE, check_true_gaps
from tests.hil.drive_along_tape import DriveState, drive, spacing_m

pytestmark = [pytest.mark.hil, pytest.mark.slow]
#: the channel twin's stand-in srsue (twin/srsue.py), as the driver runs srsue
STANDIN = ("-m", "opencsi.twin.srsue")
STEP_M = 0.02


def hardware_config(url: str, tmp_path: Path) -> Config:
    """What a user of the real rig writes, pointed at the playground and the stand-in srsue."""
    conf = tmp_path / "ue.conf"
    conf.write_text("[twin]\nrate_hz = 1000\n")
    return Config(
        backend="hardware",
        robot=RobotConfig(url=url),
        floor=FloorConfig(lines=(LineConfig(points=TAPE, name="tape"),)),
        survey=SurveyConfig(step_m=STEP_M, subframes_per_stop=20, speed=100),
        radio=RadioConfig(
            kind="srsue", srsue_command=(sys.executable, *STANDIN), ue_conf=str(conf), timeout_s=5.0, tries=2
        ),
    )


def check_spacing(state: DriveState) -> None:
    """True stop spacing; see test_survey_acquisition_playground.check_true_gaps for the tolerances (the
    playground falls behind real time under CPU load while the odometry runs on the wall clock)."""
    check_true_gaps(spacing_m(state), STEP_M)
    for stop in state.stops:
        assert abs(stop["true_pose"][1] - TAPE[0][1]) < 0.01, f"stop {stop['id']} is off the tape"


def test_a_short_survey_with_the_hardware_backend_stops_every_step_on_the_tape(
    playground, tmp_path, monkeypatch
) -> None:
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", playground.bus_address)
    config = hardware_config(playground.url() + "?truth=playground", tmp_path)
    with make_rig(config) as rig:
        state = drive(
            rig,
            tmp_path / "state.json",
            n_stops=6,
            step_m=STEP_M,
            subframes=config.survey.subframes_per_stop,
            record_dir=tmp_path / "map",
        )
    assert [s["id"] for s in state.stops] == list(range(6))
    check_spacing(state)
    for i in range(6):
        assert (tmp_path / "map" / f"stop_{i}" / "ce.txt").stat().st_size >= 20 * 400 * 44


def test_the_playground_killed_mid_survey_stops_the_driver_and_the_resumed_survey_loses_nothing(
    playground_factory, tmp_path, monkeypatch
) -> None:
    pg = playground_factory()
    port = pg.robots[0].port
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg.bus_address)
    url = pg.url() + "?truth=playground&reconnect_s=1&watchdog_s=0.5"
    state_path = tmp_path / "state.json"

    def kill_after_stop_3(stop_id: int) -> None:
        if stop_id == 3:
            # the robot starts towards stop 4, then the simulator dies under it
            threading.Timer(0.25, pg.kill).start()

    with make_rig(hardware_config(url, tmp_path)) as rig:
        with pytest.raises(RobotError, match=r"unreachable.*reconnect_s=1.*resume the survey"):
            drive(rig, state_path, n_stops=8, step_m=STEP_M, on_stop=kill_after_stop_3)
    saved = DriveState.load(state_path)
    assert [s["id"] for s in saved.stops] == [0, 1, 2, 3]
    assert saved.failures and "unreachable" in saved.failures[0]

    # the operator restarts the simulator and puts the robot back on the last stop's mark
    last = saved.stops[-1]["true_pose"]
    pg2 = playground_factory(pose=Pose2D(*last), port=port)
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg2.bus_address)
    with make_rig(hardware_config(url, tmp_path)) as rig:
        state = drive(rig, state_path, n_stops=8, step_m=STEP_M)
    assert [s["id"] for s in state.stops] == list(range(8))
    check_spacing(state)


class FollowingTruth:
    """The D-Bus truth of whichever playground is running now (the test restarts it)."""

    def __init__(self, pg) -> None:
        self.pg = pg

    def pose(self) -> Pose2D:
        return self.pg.pose()

    def place(self, pose: Pose2D) -> None:
        self.pg.place(pose)


def test_an_unplug_within_the_reconnect_window_is_ridden_out_and_no_stop_is_lost(
    playground_factory, tmp_path
) -> None:
    from opencsi.hardware.thymio import ThymioRobot
    from opencsi.parts.clock import WallClock
    from opencsi.parts.rig import Rig

    pg = playground_factory()
    port = pg.robots[0].port
    truth = FollowingTruth(pg)
    outage: dict[str, float] = {}

    def unplug_and_replug() -> None:
        outage["pose"] = pg.pose()
        pg.kill()  # the cable out: the link drops, the robot (stopped by its lease) stays where it is
        t0 = time.monotonic()
        time.sleep(1.0)
        truth.pg = playground_factory(pose=outage["pose"], port=port)  # plugged back in
        outage["down_s"] = time.monotonic() - t0

    def on_stop(stop_id: int) -> None:
        if stop_id == 2:
            threading.Timer(0.25, unplug_and_replug).start()

    clock = WallClock()
    robot = ThymioRobot(pg.url() + "?reconnect_s=8&watchdog_s=0.5", clock=clock, truth=truth)
    with Rig(robot=robot, radio=None, clock=clock) as rig:
        state = drive(rig, tmp_path / "state.json", n_stops=6, step_m=STEP_M, on_stop=on_stop)
        reconnects = robot.reconnects
    assert reconnects == 1 and outage["down_s"] >= 1.0
    assert [s["id"] for s in state.stops] == list(range(6)) and not state.failures
    for stop in state.stops:
        assert abs(stop["true_pose"][1] - TAPE[0][1]) < 0.01, f"stop {stop['id']} is off the tape"
