"""The project's survey loop (``opencsi.acquisition.survey.Survey``, issue 3) on Aseba Playground, unchanged:
``backend = "hardware"``, the robot at ``socket://...``, the stand-in srsue as the radio.

Written against the Survey API documented on the issue-3 branch (``Survey(robot, radio, clock, config,
out_dir, resume=...)``, ``.run()``, the original folder layout with ``locations.json``); skipped while that
module is not on this branch.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RadioConfig, RobotConfig, SurveyConfig
from opencsi.registry import make_rig
from opencsi.rig import Pose2D

pytestmark = [pytest.mark.hil, pytest.mark.slow]
STANDIN = Path(__file__).with_name("srsue_standin.py")
TAPE = ((0.5, 1.0), (0.8, 1.0))
STEP_M = 0.05


# 19 mm: Enki's narrow ground-sensor patch reads ~0.88 of white on both sensors when centred; the survey's
# line watch takes its "no tape" level from the start-up calibration's centred reading (issue 3)
@pytest.mark.parametrize("tape_width_m", [0.019, 0.030])
def test_the_survey_loop_runs_unchanged_on_the_playground_and_stops_every_step(
    playground_factory, tmp_path, monkeypatch, tape_width_m
) -> None:
    survey_mod = pytest.importorskip("opencsi.acquisition.survey", reason="issue 3's survey loop not merged")
    pg = playground_factory(pose=Pose2D(0.4, 1.0, 0.0), tape_width_m=tape_width_m)
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg.bus_address)
    conf = tmp_path / "ue.conf"
    conf.write_text("[standin]\nrate_hz = 1000\n")
    config = Config(
        backend="hardware",
        robot=RobotConfig(url=pg.url() + "?truth=playground"),
        floor=FloorConfig(tape_width_m=tape_width_m, lines=(LineConfig(points=TAPE, name="tape"),)),
        survey=SurveyConfig(step_m=STEP_M, subframes_per_stop=20, speed=100),
        radio=RadioConfig(kind="srsue", srsue_command=(sys.executable, str(STANDIN)), ue_conf=str(conf),
                          timeout_s=5.0, tries=2),
    )
    out = tmp_path / "map"
    with make_rig(config) as rig:
        survey_mod.Survey(rig.robot, rig.radio, rig.clock, config, out).run()
    locations = json.loads((out / "locations.json").read_text())
    ids = sorted(int(k) for k in locations)
    assert ids == list(range(len(ids))) and len(ids) >= 6
    manifest = json.loads((out / "manifest.json").read_text())
    true_cm = [manifest["stops"][str(i)]["true_position_cm"] for i in ids]
    gaps = [math.dist(a, b) / 100 for a, b in zip(true_cm, true_cm[1:], strict=False)]
    # true spacing: the playground lags real time under CPU load (measured 0.309-0.328 mm/s per unit
    # against the odometry's 0.332), so the true gaps run a few percent short of the odometric step
    assert all(abs(g - STEP_M) <= 0.15 * STEP_M for g in gaps), gaps
    for _x_cm, y_cm in true_cm:
        assert abs(y_cm / 100 - TAPE[0][1]) < 0.02, "a stop's true position is off the tape"
    for i in ids:
        assert (out / "ce" / f"ce_{i}_raw.txt").stat().st_size >= 20 * 400 * 44
