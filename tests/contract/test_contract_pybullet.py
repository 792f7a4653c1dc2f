"""The robot contract on the PyBullet Thymio (``sim://``)."""

import pytest

from opencsi.rig import Rig
from tests.contract.robot_contract import RobotContract, contract_config


@pytest.fixture
def rig() -> Rig:
    from opencsi.rig import WorldClock
    from twin.robot import PyBulletRobot
    from twin.world import PyBulletWorld

    config = contract_config("sim://")
    world = PyBulletWorld.from_config(config)
    clock = WorldClock(world)
    robot = PyBulletRobot.from_config(config, clock=clock, world=world)
    r = Rig(robot=robot, radio=None, clock=clock, world=world)  # the robot contract needs no radio
    yield r
    r.close()


class TestPyBulletRobotContract(RobotContract):
    pass
