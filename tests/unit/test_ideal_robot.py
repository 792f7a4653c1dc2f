"""The ideal kinematic robot and the floor raster it reads."""

import math

import pytest

from opencsi.config import Config, FloorConfig, LineConfig, RobotConfig
from opencsi.parts.clock import WorldClock
from opencsi.parts.robot import Pose2D
from opencsi.registry import make_rig
from opencsi.twin.floor import Floor
from opencsi.twin.ideal import IdealRobot, IdealWorld


def test_floor_raster_is_black_on_the_tape_and_light_beside_it():
    floor = Floor.render([[(0.0, 0.0), (1.0, 0.0)]], tape_width_m=0.019)
    assert floor.reflectance(0.5, 0.0) < 0.05
    assert floor.reflectance(0.5, 0.0095 + 0.002) > 0.95
    assert floor.reflectance(0.5, -0.0095 - 0.002) > 0.95
    assert floor.reflectance(-5.0, -5.0) == 1.0
    assert floor.distance_to_tape_m(0.5, 0.3) == pytest.approx(0.3)
    assert floor.line_length_m(0) == pytest.approx(1.0)


def test_a_full_circle_in_place_returns_to_the_start():
    world = IdealWorld(Floor.render([[(0, 0), (1, 0)]]), wheel_base_m=0.094, speed_mm_s_per_unit=0.332)
    robot = IdealRobot(WorldClock(world), world)
    robot.place(Pose2D(0.5, 0.5, 0.0))
    robot.set_targets(-100, 100)
    w_rad_s = 2 * 100 * 0.332e-3 / 0.094
    for _ in range(100):
        robot.clock.sleep(math.tau / w_rad_s / 100)
    p = robot.truth()
    assert (p.x_m, p.y_m) == pytest.approx((0.5, 0.5), abs=1e-9)
    assert math.remainder(p.yaw_rad, math.tau) == pytest.approx(0.0, abs=1e-9)


def test_make_rig_builds_the_ideal_robot_from_a_url():
    config = Config(
        robot=RobotConfig(url="sim://ideal"),
        floor=FloorConfig(lines=(LineConfig(points=((0, 0), (1, 0))),)),
    )
    with make_rig(config) as rig:
        assert isinstance(rig.robot, IdealRobot)
        assert type(rig.radio).__name__ == "SimRadio" and rig.radio.robot is rig.robot
        assert rig.clock.now() == 0.0
