"""Along-track and cross-track have one definition: a line's metrics, a floor's summary (the suite's) and
the Gym reward score the same samples (``0 <= along <= length``)."""

import math

import numpy as np
import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RobotConfig
from opencsi.workbench.drive import COLUMNS, LineRun, Projector, drive_floor, on_line, summarize


def _run(along, cross, length):
    traj = np.zeros((len(along), len(COLUMNS)))
    traj[:, 11], traj[:, 12] = along, cross
    ct = np.abs(np.asarray(cross)[on_line(np.asarray(along), length)])
    return LineRun(
        0,
        "l",
        True,
        float(np.sqrt(np.mean(ct**2))),
        float(ct.max()),
        0,
        length,
        1.0,
        0.0,
        traj,
        length_m=length,
    )


def test_a_floors_summary_scores_the_samples_its_lines_score():
    # the last two samples are past the line's end, further off the tape: neither counts
    run = _run([-0.01, 0.1, 0.5, 0.99, 1.01, 1.03], [0.004, 0.001, -0.002, 0.0023, 0.0025, 0.003], 1.0)
    s = summarize([run])
    assert s["cross_track_max_m"] == pytest.approx(run.cross_track_max_m) == pytest.approx(0.0023)
    assert s["cross_track_rms_m"] == pytest.approx(run.cross_track_rms_m)


def test_a_driven_line_and_its_summary_agree_on_the_cross_track():
    cfg = Config(
        robot=RobotConfig(url="sim://ideal"),
        floor=FloorConfig(lines=(LineConfig(points=((0.5, 0.5), (0.7, 0.5), (0.8, 0.6)), name="kink"),)),
    )
    from opencsi.registry import build_follower

    runs = drive_floor(cfg, build_follower(cfg), "pid")
    assert runs[0].completed and runs[0].trajectory[-1, 11] >= runs[0].length_m  # it ends past the end
    s = summarize(runs)
    assert s["cross_track_max_m"] == runs[0].cross_track_max_m
    assert s["cross_track_rms_m"] == pytest.approx(runs[0].cross_track_rms_m, rel=1e-12)


def test_the_projector_extends_the_end_segments_and_signs_left_positive():
    p = Projector(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert p.project(-0.1, 0.02) == pytest.approx((-0.1, 0.02))
    assert p.project(1.2, -0.03) == pytest.approx((1.2, -0.03))
    assert not on_line(-0.1, 1.0) and on_line(0.0, 1.0) and on_line(1.0, 1.0) and not on_line(1.2, 1.0)
    assert math.isclose(p.length_m, 1.0)
