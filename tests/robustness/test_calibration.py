"""Calibration refuses a floor it cannot see: a start-up sweep over a gap of the tape (bare floor only)
stops the survey and ``opencsi follow`` with an error naming the line, instead of surveying blind."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.acquisition.calibration import MIN_TAPE_CONTRAST, calibration_from_samples
from opencsi.errors import SurveyError

from .conftest import assert_clean_error, run_cli

GAP_FLOOR = """
[floor]
tape_width_m = 0.019

[survey]
step_m = 0.05
subframes_per_stop = 5

[[floor.lines]]
name = "torn"
points = [[0.5, 0.5], [1.0, 0.5]]
gaps_m = [[0.0, 0.5]]
"""


def test_a_sweep_without_tape_contrast_is_refused_naming_the_line():
    rng = np.random.default_rng(0)
    bare = np.column_stack([rng.uniform(669, 922, 300), rng.uniform(741, 922, 300)])  # floor only
    with pytest.raises(SurveyError, match="line 3: the start-up sweep saw no tape .* contrast of 0.2"):
        calibration_from_samples(bare, where="line 3")


def test_a_sweep_across_the_tape_passes_on_real_robot_levels():
    rng = np.random.default_rng(0)  # a real Thymio's levels (docs/reference.md §2): black 84, white 728
    s = np.concatenate([rng.normal(84, 20, (100, 2)), rng.normal(728, 30, (100, 2))])
    cal = calibration_from_samples(s)
    assert (cal.white[0] - cal.black[0]) / cal.white[0] > MIN_TAPE_CONTRAST


def test_a_survey_calibrated_on_a_tape_gap_stops_naming_the_line_and_records_nothing(tmp_path):
    (tmp_path / "gap.toml").write_text(GAP_FLOOR)
    out = run_cli("survey", "--config", "gap.toml", "--out", "sv", "--no-progress", "--no-plot", cwd=tmp_path)
    assert_clean_error(out, "gap.toml: calibration on line 0", "saw no tape")
    ce = tmp_path / "sv" / "ce"
    assert not ce.exists() or not any(ce.iterdir())


def test_follow_on_a_tape_gap_stops_naming_the_line(tmp_path):
    (tmp_path / "gap.toml").write_text(GAP_FLOOR)
    out = run_cli(
        "follow", "--config", "gap.toml", "--out", "fo", "--no-progress", "--no-report", cwd=tmp_path
    )
    assert_clean_error(out, "calibration on line 0", "saw no tape")
