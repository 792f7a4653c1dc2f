"""The twin's radio: srsLTE's files at the antenna's true pose on the robot."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from opencsi.config import ChannelConfig, Config, FloorConfig, LineConfig, RobotConfig
from opencsi.errors import LifecycleError, RadioError
from opencsi.formats.srsfiles import CE_RECORD_BYTES
from opencsi.parts.clock import WorldClock
from opencsi.parts.robot import Pose2D
from opencsi.registry import make_rig
from opencsi.twin.channel.twin import generate_snapshots
from opencsi.twin.ideal import IdealRobot, IdealWorld
from opencsi.twin.radio import SimRadio

CLEAN = dataclasses.replace(ChannelConfig(), torn_records=False)


def _config(channel: ChannelConfig = CLEAN) -> Config:
    return Config(
        robot=RobotConfig(url="sim://ideal"),
        channel=channel,
        floor=FloorConfig(lines=(LineConfig(points=((0.5, 1.0), (4.5, 1.0))),)),
    )


def test_make_rig_builds_the_sim_radio_and_a_recording_writes_the_three_files_in_simulated_time(tmp_path):
    with make_rig(_config()) as rig:
        assert isinstance(rig.radio, SimRadio)
        rig.robot.place(Pose2D(1.5, 1.0, 0.0))
        t0 = rig.clock.now()
        rec = rig.radio.record(25, tmp_path)
        assert rig.clock.now() - t0 == pytest.approx(0.025)
        assert rec.ce_path.stat().st_size == 25 * 400 * CE_RECORD_BYTES
        assert rec.else_path.stat().st_size == 25 * 21 * 4
        assert rec.info_path.stat().st_size == 25 * 5 * 4


def test_the_radio_records_at_the_robots_true_pose_plus_the_antenna_offset(tmp_path):
    channel = dataclasses.replace(CLEAN, antenna_offset_m=(0.05, 0.02, 0.12))
    world = IdealWorld.from_config(_config(channel))
    clock = WorldClock(world)
    robot = IdealRobot(clock, world)
    radio = SimRadio(clock, channel, robot=robot)
    robot.place(Pose2D(2.0, 1.0, math.pi / 2))
    radio.record(4, tmp_path)
    np.testing.assert_allclose(radio.last.antenna_m, [2.0 - 0.02, 1.0 + 0.05, 0.12], atol=1e-12)
    assert radio.last.pose == robot.truth()


def test_a_recording_is_the_generators_location_with_the_same_index(tmp_path):
    clock = WorldClock(IdealWorld.from_config(_config()))
    radio = SimRadio(clock, CLEAN)
    radio.set_position(3.0, 2.0)
    radio.record(10, tmp_path / "a")
    radio.record(10, tmp_path / "b")
    chunk = next(generate_snapshots(CLEAN, np.array([[3.0, 2.0], [3.0, 2.0]]), 10))
    ce = np.frombuffer((tmp_path / "b" / "ce.txt").read_bytes(), "<f4").reshape(10, 400, 11)
    np.testing.assert_allclose(ce[:, :, 2], np.abs(chunk.csi[1, :, 0]), rtol=1e-6)
    np.testing.assert_array_equal(ce[:, 0, 0], chunk.tti[1])


def test_two_radios_with_the_same_seed_at_the_same_pose_write_identical_files(tmp_path):
    files = []
    for name in ("one", "two"):
        with make_rig(_config(ChannelConfig())) as rig:  # faults on
            rig.robot.place(Pose2D(1.2, 1.0, 0.3))
            rec = rig.radio.record(200, tmp_path / name)
            files.append([p.read_bytes() for p in (rec.ce_path, rec.else_path, rec.info_path)])
    assert files[0] == files[1]


def test_a_radio_without_a_robot_or_a_position_says_what_to_do(tmp_path):
    radio = SimRadio(WorldClock(IdealWorld.from_config(_config())), CLEAN)
    with pytest.raises(RadioError, match="set_position"):
        radio.record(2, tmp_path)
    radio.set_position(40.0, 0.0)
    with pytest.raises(RadioError, match="outside room"):
        radio.record(2, tmp_path)


def test_a_closed_radio_refuses_to_record(tmp_path):
    radio = SimRadio(WorldClock(IdealWorld.from_config(_config())), CLEAN)
    radio.set_position(1.0, 1.0)
    radio.close()
    radio.close()
    with pytest.raises(LifecycleError):
        radio.record(2, tmp_path)


def test_a_recording_labelled_with_its_location_id_is_the_same_whatever_was_recorded_before(tmp_path):
    """What a resumed survey relies on: stop 7 recorded fresh equals stop 7 recorded after stops 0..6."""
    first = SimRadio(WorldClock(IdealWorld.from_config(_config())), ChannelConfig())
    first.set_position(2.0, 1.0)
    for i in range(7):
        first.record(20, tmp_path / f"a{i}", recording_id=i)
    a = first.record(20, tmp_path / "a7", recording_id=7)
    resumed = SimRadio(WorldClock(IdealWorld.from_config(_config())), ChannelConfig())
    resumed.set_position(2.0, 1.0)
    b = resumed.record(20, tmp_path / "b7", recording_id=7)
    assert a.ce_path.read_bytes() == b.ce_path.read_bytes()
    assert a.else_path.read_bytes() == b.else_path.read_bytes()
    c = resumed.record(20, tmp_path / "c", recording_id=8)
    assert c.ce_path.read_bytes() != b.ce_path.read_bytes()
