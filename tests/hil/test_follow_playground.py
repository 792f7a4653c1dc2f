"""The same followers on Aseba Playground, unchanged: the built-in ``original`` and a user's follower from
a temporary file, driven by the workbench over ``socket://`` with true poses over D-Bus, scored beside the
PyBullet twin on the same tape (the crazyswarm2 habit: the same mission judged with numbers in sim and
for real)."""

from __future__ import annotations

import dataclasses

import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RadioConfig, RobotConfig, SurveyConfig
from opencsi.parts.robot import Pose2D
from opencsi.registry import build_follower, make_rig
from opencsi.workbench.drive import drive_floor

pytestmark = [pytest.mark.hil, pytest.mark.slow]
#: 50 cm of the playground's tape (tests/hil/conftest.py TAPE runs on to x = 2.5 m)
LINE = ((0.6, 1.0), (1.1, 1.0))
USER = """
class Proportional:
    def __init__(self, speed=100, gain=80.0):
        self.speed, self.gain = speed, gain

    def reset(self, calibration):
        self.cal = calibration

    def step(self, reading):
        left, right = self.cal.normalise(reading)
        u = round(self.gain * (left - right))
        return self.speed + u, self.speed - u
"""


def config(url: str, backend: str) -> Config:
    return Config(
        backend=backend,
        robot=RobotConfig(url=url),
        floor=FloorConfig(lines=(LineConfig(points=LINE, name="tape"),)),
        survey=SurveyConfig(speed=100),
        radio=RadioConfig(kind="none"),
    )


def test_original_and_a_user_follower_follow_the_playgrounds_tape_as_in_the_twin(
    playground_factory, tmp_path, monkeypatch
) -> None:
    (tmp_path / "user.py").write_text(USER)
    specs = ["original", f"{tmp_path / 'user.py'}:Proportional"]
    twin = {}
    for spec in specs:
        cfg = config("sim://", "sim")
        runs = drive_floor(cfg, build_follower(cfg, spec), spec)
        twin[spec] = runs[0]
    pg = playground_factory(pose=Pose2D(0.5, 1.0, 0.0))
    monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg.bus_address)
    cfg = config(pg.url() + "?truth=playground", "hardware")
    played = {}
    with make_rig(dataclasses.replace(cfg)) as rig:
        for spec in specs:
            played[spec] = drive_floor(cfg, build_follower(cfg, spec), spec, rig=rig)[0]
    for spec in specs:
        t, p = twin[spec], played[spec]
        print(
            f"{spec}: twin RMS {1000 * t.cross_track_rms_m:.1f} mm max {1000 * t.cross_track_max_m:.1f} mm; "
            f"playground RMS {1000 * p.cross_track_rms_m:.1f} mm max {1000 * p.cross_track_max_m:.1f} mm"
        )
        assert t.completed and p.completed, spec
        assert p.cross_track_max_m < 0.03 and t.cross_track_max_m < 0.03
        # the same follower tracks within a few millimetres of the same error in both worlds
        assert abs(p.cross_track_rms_m - t.cross_track_rms_m) < 0.006


def test_a_painted_floor_is_the_playgrounds_ground_and_is_followed_as_in_the_twin(tmp_path, monkeypatch):
    """A floor painted in a PNG (a 60 cm bend drawn with Pillow, as an outsider would) is Aseba
    Playground's ground texture and the twin's floor; pid and a user's follower complete its traced
    centreline in both, within a few millimetres of the same error."""
    import math

    pytest.importorskip("PIL")
    from PIL import Image, ImageDraw

    from opencsi.config import load_config
    from opencsi.hardware.playground import Playground, PlaygroundRobot, playground_missing_reason
    from opencsi.twin.floor import Floor

    reason = playground_missing_reason()
    if reason:
        print(f"SKIP hardware-in-the-loop: {reason}")
        pytest.skip(reason)
    img = Image.new("L", (700, 400), 255)  # 70 x 40 cm at 1 mm a pixel
    # 30 cm straight, then a 20 cm radius bend to the left of 60°
    pts = [(50.0, 300.0), (350.0, 300.0)]
    pts += [
        (350 + 200 * math.sin(a), 300 - 200 * (1 - math.cos(a)))
        for a in [i * math.pi / 60 for i in range(21)]
    ]
    ImageDraw.Draw(img).line(pts, fill=0, width=19, joint="curve")
    img.save(tmp_path / "bend.png")
    (tmp_path / "bend.toml").write_text(
        '[floor]\nimage = "bend.png"\npixel_m = 0.001\norigin_m = [0.5, 0.6]\n[survey]\nspeed = 100\n'
    )
    (tmp_path / "user.py").write_text(USER)
    specs = ["pid", f"{tmp_path / 'user.py'}:Proportional"]
    base = load_config(None, floor=tmp_path / "bend.toml")
    floor = base.floor
    twin = {}
    for spec in specs:
        cfg = dataclasses.replace(base, robot=RobotConfig(url="sim://"), radio=RadioConfig(kind="none"))
        twin[spec] = drive_floor(cfg, build_follower(cfg, spec), spec)[0]
    start = floor.lines[0].points[0]
    with Playground(
        [PlaygroundRobot(Pose2D(start[0] - 0.1, start[1], 0.0), 0)],
        floor=Floor.from_config(floor),
        workdir=tmp_path / "pg",
    ) as pg:
        monkeypatch.setenv("DBUS_SESSION_BUS_ADDRESS", pg.bus_address)
        cfg = dataclasses.replace(
            base,
            backend="hardware",
            robot=RobotConfig(url=pg.url() + "?truth=playground"),
            radio=RadioConfig(kind="none"),
        )
        played = {}
        with make_rig(cfg) as rig:
            for spec in specs:
                played[spec] = drive_floor(cfg, build_follower(cfg, spec), spec, rig=rig)[0]
    for spec in specs:
        t, p = twin[spec], played[spec]
        print(
            f"painted {spec}: twin RMS {1000 * t.cross_track_rms_m:.1f} mm "
            f"max {1000 * t.cross_track_max_m:.1f} mm; "
            f"playground RMS {1000 * p.cross_track_rms_m:.1f} mm max {1000 * p.cross_track_max_m:.1f} mm"
        )
        assert t.completed and p.completed, spec
        assert p.cross_track_max_m < 0.03 and t.cross_track_max_m < 0.03
        assert abs(p.cross_track_rms_m - t.cross_track_rms_m) < 0.006
