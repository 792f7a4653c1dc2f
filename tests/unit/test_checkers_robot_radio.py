"""check_robot and check_radio pass the built-ins (tests/contract/) and fail, naming the part, the call and
the value, on parts that break the contract. The broken parts are the kinematic twin and the twin's radio
with one thing wrong each."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from opencsi.config import RadioConfig
from opencsi.parts.radio import Radio
from opencsi.testing import ContractError, check_radio, check_robot
from opencsi.twin.ideal import IdealRobot
from opencsi.twin.radio import SimRadio
from tests.contract.robot_contract import OFF_TAPE, contract_config


def ideal_rig(robot_cls=IdealRobot):
    from opencsi.parts.clock import WorldClock
    from opencsi.parts.rig import Rig
    from opencsi.twin.ideal import IdealWorld

    world = IdealWorld.from_config(contract_config("sim://ideal"))
    clock = WorldClock(world)
    robot = robot_cls(clock, world)
    robot.place(OFF_TAPE)
    return Rig(robot=robot, radio=None, clock=clock, world=world)


class SensorsOutOfRange(IdealRobot):
    def _read_ground(self):
        return 1500, 1500


class CloseKeepsDriving(IdealRobot):
    def close(self):
        self._closed = True  # forgets to stop the motors


class SlowWheels(IdealRobot):
    def _read_speeds(self):
        left, right = self.world.targets
        return left // 2, right // 2


class Backwards(IdealRobot):
    def _write_targets(self, left, right):
        self.world.targets = (-left, -right)

    def _read_speeds(self):
        left, right = self.world.targets
        return -left, -right


class Unrepeatable(IdealRobot):
    """Claims to repeat itself, but its readings' noise runs on across placements."""

    repeatable = True

    def __init__(self, clock, world):
        super().__init__(clock, world)
        self.rng = np.random.default_rng(0)

    def _read_ground(self):
        left, right = super()._read_ground()
        return left + int(self.rng.integers(0, 3)), right


@pytest.mark.parametrize(
    "cls, message",
    [
        (
            Unrepeatable,
            r"robot Unrepeatable: place\(.*\) and the same commands again \(repeatable = True\): step \d+ "
            r"read/moved \(\d+, ",
        ),
        (SensorsOutOfRange, r"robot SensorsOutOfRange: ground\(\): left = 1500 is outside 0..1023"),
        (
            CloseKeepsDriving,
            r"robot CloseKeepsDriving: rig.close\(\): the targets written while closing were "
            r"none: closing must stop the motors",
        ),
        (
            SlowWheels,
            r"robot SlowWheels: speeds\(\) 0.6 s after set_targets\(150, -150\): measured \(75, -75\)",
        ),
        (
            Backwards,
            r"robot Backwards: truth\(\) over 1 s at set_targets\(100, 100\): moved -33.2 mm forward",
        ),
    ],
)
def test_check_robot_names_the_broken_part_of_the_contract(cls, message):
    with ideal_rig(cls) as rig, pytest.raises(ContractError, match=message):
        check_robot(rig)


def test_check_robot_passes_the_kinematic_twin_without_driving_and_leaves_it_open():
    with ideal_rig() as rig:
        check_robot(rig, drive=False, close=False)
        assert not rig.robot.closed and rig.robot.world.pose == OFF_TAPE


def test_check_robot_refuses_what_is_not_a_robot():
    with pytest.raises(ContractError, match="neither a Rig, a Robot, a robot spec nor a Robot class"):
        check_robot(object())


def test_check_robot_and_check_radio_take_a_name_or_a_class_and_build_a_default_rig():
    from opencsi.twin.ideal import IdealRobot

    check_robot("ideal")
    check_robot(IdealRobot, drive=False)
    check_radio("sim", n_subframes=5)
    check_radio(SimRadio, n_subframes=5)


@pytest.mark.parametrize("check", [check_robot, check_radio])
def test_a_bad_spec_is_a_contract_error_naming_the_spec_as_written(check, tmp_path):
    with pytest.raises(ContractError, match=r"'nowhere\.py:Mine' cannot be built: .*no such file"):
        check("nowhere.py:Mine")
    with pytest.raises(ContractError, match=r"'os:system' cannot be built: .*the built-in function"):
        check("os:system")


def sim_radio(cls=SimRadio) -> Radio:
    from opencsi.registry import make_rig

    config = dataclasses.replace(contract_config("sim://ideal"), radio=RadioConfig(kind="none"))
    rig = make_rig(config)
    rig.robot.place(OFF_TAPE)
    return cls(rig.clock, config.channel, robot=rig.robot)


class Appends(SimRadio):
    def _record(self, n_subframes, out_dir, recording_id):
        keep = {n: (out_dir.parent / f"keep-{n}") for n in self.FILES}
        for n, p in keep.items():
            if p.exists():
                (out_dir / n).write_bytes(p.read_bytes())
        super()._record(n_subframes, out_dir, recording_id)
        for n, p in keep.items():
            p.write_bytes(
                p.read_bytes() + (out_dir / n).read_bytes() if p.exists() else (out_dir / n).read_bytes()
            )
            (out_dir / n).write_bytes(p.read_bytes())


class HalfTheSubframes(SimRadio):
    def _record(self, n_subframes, out_dir, recording_id):
        super()._record(n_subframes // 2, out_dir, recording_id)


class EmptyInfo(SimRadio):
    def _record(self, n_subframes, out_dir, recording_id):
        super()._record(n_subframes, out_dir, recording_id)
        (out_dir / "info.txt").write_bytes(b"")


@pytest.mark.parametrize(
    "cls, message",
    [
        (Appends, r"radio Appends: record\(20, .*\) again: ce.txt grew from 352000 to 704000 B"),
        (
            HalfTheSubframes,
            r"radio HalfTheSubframes: record\(20, .*\): .*ce.txt holds 10 subframes .* of the 20",
        ),
        (EmptyInfo, r"radio EmptyInfo: record\(20, .*\): .*info.txt holds no record"),
    ],
)
def test_check_radio_names_the_broken_part_of_the_contract(cls, message, tmp_path):
    radio = sim_radio(cls)
    with pytest.raises(ContractError, match=message):
        check_radio(radio, out_dir=tmp_path)


def test_check_radio_passes_the_twins_radio_and_closes_it(tmp_path):
    radio = sim_radio()
    check_radio(radio, out_dir=tmp_path)
    assert radio.closed
