"""The twin's fast paths give what the plain ones give: the actor's own step loop, the pose in Python,
and the floors rendered once per process."""

import math

import numpy as np
import pytest

import opencsi.twin.floor as floor_module
from opencsi.config import parse_config
from opencsi.parts.robot import Pose2D
from opencsi.twin.floor import Floor, clear_render_cache
from opencsi.twin.robot import ThymioBody
from opencsi.twin.world import PyBulletWorld

LINE = {"points": [[0.0, 0.0], [1.0, 0.0]]}


def floor_config(**kw):
    return parse_config({"floor": {"lines": [LINE], **kw}}).floor


def drive(use_run_steps: bool) -> list[tuple[float, ...]]:
    """Poses, measured speeds and readings of a Thymio driven through a start, a turn and a stop."""
    world = PyBulletWorld(Floor.from_config(floor_config()), seed=3)
    try:
        body = ThymioBody(world, Pose2D(0.1, 0.0, 0.0))
        if not use_run_steps:
            body.run_steps = None  # the world falls back on the per-hook loop
        out = []
        for left, right, steps in ((120, 120, 60), (60, 140, 40), (0, 0, 80)):
            body.motor.set_targets(left, right)
            for _ in range(steps):
                world.advance(0.01)
                p = body.pose()
                row = (world.now_s, p.x_m, p.y_m, p.yaw_rad, *body.motor.measured_units, *body.ground_value)
                out.append(row)
        assert world.physics_steps < 180  # the stop came to rest and the world stopped stepping
        return out
    finally:
        world.close()


def test_the_actors_own_step_loop_runs_the_same_simulation_as_the_per_hook_loop():
    assert drive(use_run_steps=True) == drive(use_run_steps=False)


def test_the_pose_in_python_is_pybullets_transform_of_the_centre_of_mass():
    world = PyBulletWorld(Floor.from_config(floor_config()), seed=0)
    try:
        body = ThymioBody(world, Pose2D(0.2, 0.1, 0.7))
        body.motor.set_targets(80, 160)
        p = world.p
        for _ in range(50):
            world.advance(0.01)
            mine = body.pose()
            com, orn = p.getBasePositionAndOrientation(body.body_id)
            info = p.getDynamicsInfo(body.body_id, -1)
            pos, orn_axle = p.multiplyTransforms(com, orn, *p.invertTransform(list(info[3]), info[4]))
            yaw = p.getEulerFromQuaternion(orn_axle)[2]
            # PyBullet's transforms round through float32 (its inverse of the inertial offset): 1e-6 m
            assert mine.x_m == pytest.approx(pos[0], abs=1e-6) and mine.y_m == pytest.approx(pos[1], abs=1e-6)
            assert abs(math.remainder(mine.yaw_rad - yaw, math.tau)) < 1e-6
    finally:
        world.close()


def test_a_floor_is_rendered_once_per_table_and_shared_read_only():
    clear_render_cache()
    a, b = Floor.from_config(floor_config()), Floor.from_config(floor_config())
    assert a is b and not a.raster.flags.writeable
    with pytest.raises(ValueError):
        a.raster[0, 0] = 0
    other = Floor.from_config(floor_config(tape_width_m=0.03))
    assert other is not a
    clear_render_cache()
    again = Floor.from_config(floor_config())
    assert again is not a and np.array_equal(again.raster, a.raster)


def test_the_render_cache_keeps_at_most_its_budget_dropping_the_least_recently_used(monkeypatch):
    clear_render_cache()
    one = Floor.from_config(floor_config())
    monkeypatch.setattr(floor_module, "RENDER_CACHE_BYTES", int(one.raster.nbytes * 2.5))
    two = Floor.from_config(floor_config(tape_width_m=0.03))
    assert Floor.from_config(floor_config()) is one  # used last: kept
    Floor.from_config(floor_config(tape_width_m=0.012))  # a third: the oldest (two) goes
    assert Floor.from_config(floor_config()) is one
    assert Floor.from_config(floor_config(tape_width_m=0.03)) is not two
    clear_render_cache()


def test_what_is_derived_from_a_floor_is_kept_only_for_a_read_only_raster():
    calls = []

    def make():
        calls.append(1)
        return len(calls)

    shared = Floor.from_config(floor_config())
    assert shared.derived("k", make) == shared.derived("k", make) == 1
    own = Floor.render([LINE["points"]])  # a raster of its own: may change, so nothing is kept
    assert own.raster.flags.writeable
    assert own.derived("k", make) == 2 and own.derived("k", make) == 3
