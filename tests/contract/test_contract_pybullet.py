"""The robot contract on the PyBullet Thymio (``sim://``)."""

import pytest

from opencsi.parts.rig import Rig
from tests.contract.robot_contract import RobotContract, twin_rig


@pytest.fixture
def rig() -> Rig:
    r = twin_rig("sim://")
    yield r
    r.close()


class TestPyBulletRobotContract(RobotContract):
    def watch(self, rig: Rig):
        return rig.robot.body.pose
