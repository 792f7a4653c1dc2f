"""The project's survey loop (``opencsi.acquisition.survey.Survey``) on Aseba Playground, unchanged:
``backend = "hardware"``, the robot at ``socket://...``, the stand-in srsue as the radio.

Uses the Survey API (``Survey(robot, radio, clock, config, out_dir, resume=..., on_stop=...)``, ``.run()``,
the original folder layout with ``locations.json`` and the manifest's per-stop true positions); skipped
where that module is absent.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
from pathlib import Path

import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RadioConfig, RobotConfig, SurveyConfig
from opencsi.parts.clock import BuildContext
from opencsi.parts.robot import Pose2D
from opencsi.registry import load, make_rig
from tests.hil.conftest import check_true_gaps

pytestmark = [pytest.mark.hil, pytest.mark.slow]
#: the channel twin's stand-in srsue (twin/srsue.py), as the driver runs srsue
STANDIN = ("-m", "opencsi.twin.srsue")
TAPE = ((0.5, 1.0), (0.8, 1.0))
STEP_M = 0.05


# 19 mm: Enki's narrow ground-sensor patch reads ~0.88 of white on both sensors when centred; the survey's
# line watch takes its "no tape" level from the start-up calibration's centred reading
@pytest.mark.parametrize("tape_width_m", [0.019, 0.030])
def test_the_survey_loop_runs_unchanged_on_the_playground_and_stops_every_step(
    playground_factory, tmp_path, monkeypatch, tape_width_m
) -> None:
    import opencsi.acquisition.survey as survey_mod

    pg = playground_factory(pose=Pose2D(0.4, 1.0, 0.0), tape_width_m=tape_width_m)
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg.bus_address)
    conf = tmp_path / "ue.conf"
    conf.write_text("[twin]\nrate_hz = 1000\n")
    config = Config(
        backend="hardware",
        robot=RobotConfig(url=pg.url() + "?truth=playground"),
        floor=FloorConfig(tape_width_m=tape_width_m, lines=(LineConfig(points=TAPE, name="tape"),)),
        survey=SurveyConfig(step_m=STEP_M, subframes_per_stop=20, speed=100),
        radio=RadioConfig(
            kind="srsue", srsue_command=(sys.executable, *STANDIN), ue_conf=str(conf), timeout_s=5.0, tries=2
        ),
    )
    out = tmp_path / "map"
    with make_rig(config) as rig:
        survey_mod.Survey(rig.robot, rig.radio, rig.clock, config, out).run()
    locations = json.loads((out / "locations.json").read_text())
    ids = sorted(int(k) for k in locations)
    assert ids == list(range(len(ids))) and len(ids) >= 6
    manifest = json.loads((out / "manifest.json").read_text())
    true_cm = [manifest["stops"][str(i)]["true_position_cm"] for i in ids]
    gaps = [math.dist(a, b) / 100 for a, b in zip(true_cm, true_cm[1:], strict=False)]
    check_true_gaps(gaps, STEP_M)
    for _x_cm, y_cm in true_cm:
        assert abs(y_cm / 100 - TAPE[0][1]) < 0.02, "a stop's true position is off the tape"
    for i in ids:
        assert (out / "ce" / f"ce_{i}_raw.txt").stat().st_size >= 20 * 400 * 44


def survey_config(url: str, tmp_path: Path, tape_width_m: float = 0.019) -> Config:
    conf = tmp_path / "ue.conf"
    conf.write_text("[twin]\nrate_hz = 1000\n")
    return Config(
        backend="hardware",
        robot=RobotConfig(url=url),
        floor=FloorConfig(tape_width_m=tape_width_m, lines=(LineConfig(points=TAPE, name="tape"),)),
        survey=SurveyConfig(step_m=STEP_M, subframes_per_stop=20, speed=100),
        radio=RadioConfig(
            kind="srsue", srsue_command=(sys.executable, *STANDIN), ue_conf=str(conf), timeout_s=5.0, tries=2
        ),
    )


def test_the_playground_killed_mid_survey_stops_it_and_the_resumed_survey_loses_nothing(
    playground_factory, tmp_path, monkeypatch
) -> None:
    import threading

    import opencsi.acquisition.survey as survey_mod
    from opencsi.errors import RobotError

    pg = playground_factory(pose=Pose2D(0.4, 1.0, 0.0), tape_width_m=0.019)
    port = pg.robots[0].port
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg.bus_address)
    url = pg.url() + "?truth=playground&reconnect_s=1&watchdog_s=0.5"
    config = survey_config(url, tmp_path)
    out = tmp_path / "map"

    def on_stop(loc_id: int, n_planned: int) -> None:
        if loc_id == 2:
            threading.Timer(0.3, pg.kill).start()  # dies while the robot drives to stop 3

    with make_rig(config) as rig:
        with pytest.raises(RobotError, match=r"unreachable.*resume the survey"):
            survey_mod.Survey(rig.robot, rig.radio, rig.clock, config, out, on_stop=on_stop).run()
    committed = sorted(int(k) for k in json.loads((out / "locations.json").read_text()))
    assert committed == [0, 1, 2]

    pg2 = playground_factory(pose=Pose2D(0.4, 1.0, 0.0), port=port, tape_width_m=0.019)  # restarted
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg2.bus_address)
    with make_rig(config) as rig:
        result = survey_mod.Survey(rig.robot, rig.radio, rig.clock, config, out, resume=True).run()
    locations = json.loads((out / "locations.json").read_text())
    ids = sorted(int(k) for k in locations)
    assert ids == list(range(len(ids))) and len(ids) >= 6
    assert sorted(result.recorded) == ids[3:], "only the stops not committed before were recorded again"
    for i in ids:
        assert (out / "ce" / f"ce_{i}_raw.txt").stat().st_size >= 20 * 400 * 44


def test_an_unplug_within_reconnect_s_is_ridden_out_by_the_survey_loop(
    playground_factory, tmp_path, monkeypatch
) -> None:
    import threading
    import time

    import opencsi.acquisition.survey as survey_mod
    from opencsi.hardware.thymio import ThymioRobot
    from opencsi.parts.clock import WallClock
    from opencsi.parts.rig import Rig

    pg = playground_factory(pose=Pose2D(0.4, 1.0, 0.0), tape_width_m=0.019)
    port = pg.robots[0].port

    class FollowingTruth:
        current = pg

        def pose(self):
            return self.current.pose()

        def place(self, pose):
            self.current.place(pose)

    truth = FollowingTruth()

    def unplug_and_replug() -> None:
        pose = pg.pose()
        pg.kill()
        time.sleep(1.0)
        truth.current = playground_factory(pose=pose, port=port, tape_width_m=0.019)

    def on_stop(loc_id: int, n_planned: int) -> None:
        if loc_id == 2:
            threading.Timer(0.3, unplug_and_replug).start()

    config = survey_config(pg.url() + "?reconnect_s=8&watchdog_s=0.5", tmp_path)
    clock = WallClock()
    robot = ThymioRobot(config.robot.url, clock=clock, truth=truth)
    radio = load("radio", "srsue").from_config(config, BuildContext(clock=clock))
    out = tmp_path / "map"
    with Rig(robot=robot, radio=radio, clock=clock):
        survey_mod.Survey(robot, radio, clock, config, out, on_stop=on_stop).run()
        reconnects = robot.reconnects
    ids = sorted(int(k) for k in json.loads((out / "locations.json").read_text()))
    assert reconnects == 1
    assert ids == list(range(len(ids))) and len(ids) >= 6
    manifest = json.loads((out / "manifest.json").read_text())
    true_cm = [manifest["stops"][str(i)]["true_position_cm"] for i in ids]
    for _x_cm, y_cm in true_cm:
        assert abs(y_cm / 100 - TAPE[0][1]) < 0.02
    gaps = [round(math.dist(a, b), 1) for a, b in zip(true_cm, true_cm[1:], strict=False)]
    print(f"true gaps (cm) with a 1 s outage after stop 2: {gaps}")
    # the odometry held the last speed over the outage for the robot's coast (its 0.5 s lease) only. A
    # killed playground does not coast, so that is an overcount here of up to speed x coast (100 units x
    # 0.332 mm/s x 0.5 s = 1.7 cm; a real unplugged robot drives on until its lease runs out). Holding the
    # speed over the whole gap (~1.9 s) left this step 0.9 cm long instead of 5.
    # Scaled by how far this run's playground fell behind real time (the other gaps' median, as in
    # check_true_gaps).
    coast_cm = config.survey.speed * 0.0332 * robot.coast_s
    lag = statistics.median(gaps[:2] + gaps[3:]) / (100 * STEP_M)
    assert gaps[2] >= lag * (100 * STEP_M - coast_cm) - 0.5, gaps
