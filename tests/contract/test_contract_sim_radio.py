"""The radio contract on the channel twin's radio (``[radio] kind = "sim"``), on the kinematic robot."""

import dataclasses

import pytest

from opencsi.config import RadioConfig
from opencsi.parts.radio import Radio
from tests.contract.radio_contract import RadioContract
from tests.contract.robot_contract import OFF_TAPE, contract_config


@pytest.fixture
def radio() -> Radio:
    from opencsi.registry import make_rig

    config = dataclasses.replace(contract_config("sim://ideal"), radio=RadioConfig(kind="sim"))
    with make_rig(config) as rig:
        rig.robot.place(OFF_TAPE)
        yield rig.radio


class TestSimRadioContract(RadioContract):
    pass
