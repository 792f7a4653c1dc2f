"""The robot contract on the ideal kinematic robot (``sim://ideal``)."""

import pytest

from opencsi.rig import Rig
from tests.contract.robot_contract import RobotContract, contract_config


@pytest.fixture
def rig() -> Rig:
    from opencsi.rig import WorldClock
    from twin.ideal import IdealRobot, IdealWorld

    config = contract_config("sim://ideal")
    world = IdealWorld.from_config(config)
    clock = WorldClock(world)
    robot = IdealRobot.from_config(config, clock=clock, world=world)
    r = Rig(robot=robot, radio=None, clock=clock, world=world)  # the robot contract needs no radio
    yield r
    r.close()


class TestIdealRobotContract(RobotContract):
    pass
