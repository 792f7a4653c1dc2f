"""The radio contract on the real srsue driver running the channel twin's stand-in ``python -m
opencsi.twin.srsue``
(it writes the modified srsUE's three files in real time, faults included, until SIGINT)."""

import os
import sys

import pytest

from opencsi.config import Config, RadioConfig
from opencsi.parts.clock import BuildContext, WallClock
from opencsi.parts.radio import Radio
from tests.contract.radio_contract import RadioContract
from tests.repo import REPO_ROOT

pytestmark = pytest.mark.hil


@pytest.fixture
def radio(tmp_path, monkeypatch) -> Radio:
    from opencsi.registry import load

    # srsue runs in a fresh folder: make the checkout importable there even without `pip install -e`
    path = os.pathsep.join(filter(None, [str(REPO_ROOT), os.environ.get("PYTHONPATH")]))
    monkeypatch.setenv("PYTHONPATH", path)
    conf = tmp_path / "ue.conf"
    conf.write_text("[rf]\ndevice_name = uhd\n[twin]\nx_m = 2.0\ny_m = 1.0\nattach_s = 0.05\n")
    cfg = RadioConfig(
        kind="srsue",
        srsue_command=(sys.executable, "-m", "opencsi.twin.srsue"),
        ue_conf=str(conf),
        timeout_s=20.0,
        tries=2,
        stop_grace_s=2.0,
        subcarriers=400,
        work_dir=str(tmp_path / "work"),
    )
    radio = load("radio", "srsue").from_config(Config(radio=cfg), BuildContext(clock=WallClock()))
    yield radio
    radio.close()


class TestSrsueRadioContract(RadioContract):
    pass
