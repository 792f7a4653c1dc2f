"""The robot contract on the ideal kinematic robot (``sim://ideal``)."""

import pytest

from opencsi.parts.rig import Rig
from tests.contract.robot_contract import RobotContract, twin_rig


@pytest.fixture
def rig() -> Rig:
    r = twin_rig("sim://ideal")
    yield r
    r.close()


class TestIdealRobotContract(RobotContract):
    def watch(self, rig: Rig):
        return lambda: rig.robot.world.pose
