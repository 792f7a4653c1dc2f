"""The twin-agreement study's variants are configs the project accepts, each with the keys it says."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.config import load_config
from opencsi.registry import check_config, make_channel_model
from studies.twin_agreement.__main__ import RECORDING_INTERVAL_S, STEP_M, VARIANTS, write_config


@pytest.mark.parametrize("name", list(VARIANTS))
def test_every_variant_is_a_config_the_project_accepts(tmp_path, name):
    cfg = load_config(write_config(tmp_path, name))
    check_config(cfg)
    assert cfg.survey.step_m == STEP_M
    assert cfg.channel.recording_interval_s == RECORDING_INTERVAL_S
    assert len(cfg.floor.lines) == 8  # the paper's layout
    model = make_channel_model(cfg.channel)
    keys = VARIANTS[name][2]
    if "people" in keys:
        assert model.people.positions(np.zeros(1)).shape == (1, keys["people"], 2)
        assert ("dwell_s" in keys) == (type(model.people).__name__ == "DwellingPeople")
    if "port_gain_drift_db" in keys:
        assert cfg.channel.port_gain_drift_db == keys["port_gain_drift_db"]
