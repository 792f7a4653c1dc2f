"""The survey loop on the twins: stops, positions, files, the map folder, lost lines, resume."""

import dataclasses
import json
import math

import numpy as np
import pytest

from opencsi.acquisition.survey import Survey, plan, polyline_point, polyline_project
from opencsi.config import Config, FloorConfig, LineConfig, SurveyConfig, load_config
from opencsi.core.paths import asset
from opencsi.errors import SurveyError
from opencsi.parts.clock import BuildContext, WorldClock
from opencsi.parts.rig import Rig
from tests.pose_radio import PoseRadio, decode_pose

STRAIGHT = Config(
    floor=FloorConfig(
        lines=(
            LineConfig(points=((0.5, 1.0), (0.9, 1.0)), name="a"),
            LineConfig(points=((0.5, 1.5), (0.8, 1.5)), name="b"),
        )
    ),
    survey=SurveyConfig(step_m=0.05, subframes_per_stop=4),
)


def make_rig(config, kind="ideal"):
    if kind == "ideal":
        from opencsi.twin.ideal import IdealRobot as R
        from opencsi.twin.ideal import IdealWorld as W
    else:
        from opencsi.twin.robot import PyBulletRobot as R
        from opencsi.twin.world import PyBulletWorld as W
    world = W.from_config(config)
    clock = WorldClock(world)
    robot = R.from_config(config, BuildContext(clock=clock, world=world))
    return Rig(robot=robot, radio=PoseRadio(clock, robot), clock=clock, world=world)


def survey(config, out, kind="ideal", **kw):
    with make_rig(config, kind) as rig:
        s = Survey(rig.robot, rig.radio, rig.clock, config, out, **kw)
        return s, s.run()


def test_the_plan_has_a_stop_every_step_from_each_lines_first_point_with_ids_from_0():
    lines = plan(STRAIGHT)
    assert [(line.first_id, line.n_stops) for line in lines] == [(0, 9), (9, 7)]
    assert lines[0].start.offset(0.072) == pytest.approx((0.5, 1.0))


def test_the_line_track_puts_the_axle_on_the_tractrix_of_a_circle_inside_the_tape():
    from opencsi.acquisition.survey import LineTrack

    r, lead = 0.3, 0.072
    a = np.linspace(0, np.pi, 200)
    pts = np.column_stack([r * np.sin(a), r - r * np.cos(a)])  # half circle from (0, 0), heading +x
    track = LineTrack.build(pts, lead)
    s = 0.5 * np.pi * r  # a quarter round: the tractrix has long settled
    pose = track.pose(s)
    assert math.hypot(pose.x_m, pose.y_m - r) == pytest.approx(math.sqrt(r**2 - lead**2), abs=5e-4)
    assert pose.offset(lead) == pytest.approx(polyline_point(pts, s), abs=1e-4)
    straight = LineTrack.build(np.array([[0.0, 0.0], [1.0, 0.0]]), lead)
    p = straight.pose(0.4)
    assert (p.x_m, p.y_m, p.yaw_rad) == pytest.approx((0.4 - lead, 0.0, 0.0), abs=1e-9)


def test_record_point_sensors_records_the_point_on_the_tape(tmp_path):
    cfg = dataclasses.replace(STRAIGHT, survey=dataclasses.replace(STRAIGHT.survey, record_point="sensors"))
    s, _ = survey(cfg, tmp_path / "map")
    assert s.folder.locations()[0] == pytest.approx((50.0, 100.0))
    assert "between the ground sensors" in s.folder.manifest()["position_point"]


def test_polyline_helpers_walk_and_project_along_the_line():
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert polyline_point(pts, 1.5) == pytest.approx((1.0, 0.5))
    assert polyline_point(pts, 2.2) == pytest.approx((1.0, 1.2))
    s, d = polyline_project(pts, (1.1, 0.4))
    assert (s, d) == pytest.approx((1.4, 0.1))


def test_a_survey_writes_the_original_layout_with_each_stops_files_recorded_at_that_stop(tmp_path):
    from opencsi.formats.radiomap import RadioMapFolder

    out = tmp_path / "map"
    prompts = []
    s, res = survey(STRAIGHT, out, place_prompt=lambda what, i, pose: prompts.append((what, i)))
    assert prompts == [("calibration", 0), ("line start", 0), ("line start", 1)]
    folder = RadioMapFolder.open(out)
    locs = folder.locations()
    assert list(locs) == list(range(16))
    for i, (x_cm, y_cm) in locs.items():
        for kind in ("ce", "else", "info"):
            assert (out / kind / f"{kind}_{i}_raw.txt").stat().st_size > 0
        true_pose = decode_pose(out / "ce" / f"ce_{i}_raw.txt")
        # the ideal robot's odometry is exact: the recorded position is the true antenna position (by
        # default at the axle midpoint, 72 mm behind the point on the tape)
        assert (x_cm, y_cm) == pytest.approx((100 * true_pose[0], 100 * true_pose[1]), abs=0.3)
    assert locs[0] == pytest.approx((42.8, 100.0)) and locs[9] == pytest.approx((42.8, 150.0))
    m = folder.manifest()
    assert m["complete"] is True and m["planned_stops"] == 16
    assert set(m["stops"]) == {str(i) for i in range(16)}
    assert m["config"]["survey"]["step_m"] == 0.05
    assert json.loads((out / "locations.json").read_text())["3"] == pytest.approx(list(locs[3]))


def test_the_line_lost_half_way_stops_the_survey_with_the_remedy(tmp_path):
    # the config says 1 m, the tape (what the twin renders) is only 0.3 m
    cfg = dataclasses.replace(
        STRAIGHT, floor=FloorConfig(lines=(LineConfig(points=((0.5, 1.0), (0.8, 1.0))),))
    )
    long_cfg = dataclasses.replace(
        STRAIGHT, floor=FloorConfig(lines=(LineConfig(points=((0.5, 1.0), (1.5, 1.0))),))
    )
    from opencsi.twin.floor import Floor
    from opencsi.twin.ideal import IdealRobot, IdealWorld

    world = IdealWorld(Floor.from_config(cfg.floor), 0.094, 0.332)
    clock = WorldClock(world)
    robot = IdealRobot(clock, world)
    s = Survey(robot, PoseRadio(clock, robot), clock, long_cfg, tmp_path / "map")
    with pytest.raises(SurveyError, match="lost the tape.*--resume"):
        s.run()
    assert robot.targets == (0, 0)
    assert 5 <= len(s.folder.locations()) <= 8


def test_resuming_a_complete_map_records_nothing(tmp_path):
    survey(STRAIGHT, tmp_path / "map")
    _, res = survey(STRAIGHT, tmp_path / "map", resume=True)
    assert res.recorded == []


def test_resuming_with_another_config_is_refused(tmp_path):
    survey(STRAIGHT, tmp_path / "map")
    other = dataclasses.replace(STRAIGHT, survey=dataclasses.replace(STRAIGHT.survey, step_m=0.04))
    with pytest.raises(SurveyError, match="config differs"):
        survey(other, tmp_path / "map", resume=True)


@pytest.mark.slow
def test_a_curved_line_in_the_pybullet_twin_stops_every_step_with_every_stop_within_2_cm_of_the_tape(
    tmp_path,
):
    cfg = load_config(asset("floors/curve.toml"))
    s, res = survey(cfg, tmp_path / "map", kind="pybullet")
    stops = [res.stops[i] for i in sorted(res.stops)]
    true = np.array([st["true_position_cm"] for st in stops]) / 100.0
    spacing = np.linalg.norm(np.diff(true, axis=0), axis=1)
    off = np.array([st["true_off_tape_m"] for st in stops])
    end_err = res.line_end_error_m[0]
    print(
        f"curve: {len(stops)} stops, spacing {spacing.min() * 100:.2f}..{spacing.max() * 100:.2f} cm "
        f"(step {cfg.survey.step_m * 100:.0f} cm), max off tape {off.max() * 100:.2f} cm, odometry error at "
        f"the end {end_err * 100:.2f} cm of {s.plan[0].length_m:.2f} m"
    )
    assert len(stops) == s.plan[0].n_stops
    assert np.all(np.abs(spacing - cfg.survey.step_m) <= 0.1 * cfg.survey.step_m)
    assert off.max() <= 0.02
    # the last stops may stand past the tape's end (odometry runs short); the survey notes which
    past_end = [st["true_along_m"] >= s.plan[0].length_m - 1e-6 for st in stops]
    assert [not st["on_tape"] for st in stops][:-3] == past_end[:-3] == [False] * (len(stops) - 3)
    for i, st in enumerate(stops):
        pose = decode_pose(tmp_path / "map" / "ce" / f"ce_{i}_raw.txt")
        assert pose == pytest.approx(st["true_pose"], abs=1e-5)  # float32 of 100 + value
