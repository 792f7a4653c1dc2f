"""Floors that make following hard: gaps, worn tape, grey and mottled floors, widths, ambient light."""

import numpy as np
import pytest

from opencsi.config import parse_config
from opencsi.twin.floor import Floor
from opencsi.twin.sensors import subtract_ambient


def floor(**kw):
    line = {"points": [[0.0, 0.0], [1.0, 0.0]], **kw.pop("line", {})}
    return Floor.from_config(parse_config({"floor": {"lines": [line], **kw}}).floor)


def test_a_gap_leaves_the_floor_bare_over_its_stretch_of_the_line():
    f = floor(line={"gaps_m": [[0.4, 0.42]]})
    assert f.reflectance(0.30, 0.0) == pytest.approx(0.0, abs=0.01)
    assert f.reflectance(0.41, 0.0) == pytest.approx(1.0, abs=0.01)
    assert f.reflectance(0.43, 0.0) == pytest.approx(0.0, abs=0.01)


def test_worn_tape_follows_its_reflectance_profile_along_the_line():
    f = floor(line={"tape_reflectance": [[0.0, 0.3], [1.0, 0.6]]})
    assert f.reflectance(0.5, 0.0) == pytest.approx(0.45, abs=0.01)
    assert f.reflectance(0.9, 0.0) == pytest.approx(0.57, abs=0.01)


def test_a_lines_own_width_and_a_grey_floor():
    f = floor(line={"width_m": 0.030}, floor_reflectance=0.6)
    assert f.reflectance(0.5, 0.013) == pytest.approx(0.0, abs=0.01)  # inside 30 mm, outside 19 mm
    assert f.reflectance(0.5, 0.05) == pytest.approx(0.6, abs=0.01)


def test_a_mottled_floor_varies_smoothly_and_is_the_same_for_its_seed():
    a = floor(mottle_sd=0.1, mottle_scale_m=0.03, floor_reflectance=0.85)
    b = floor(mottle_sd=0.1, mottle_scale_m=0.03, floor_reflectance=0.85)
    bare = a.raster[:200, :].astype(float) / 255
    assert 0.05 < bare.std() < 0.15 and np.array_equal(a.raster, b.raster)
    assert np.abs(np.diff(bare, axis=1)).mean() < 0.01  # smooth at 1 mm


def test_ambient_light_squeezes_the_delta_only_where_the_reflected_reading_saturates():
    assert subtract_ambient(np.array([800.0, 80.0]), None).tolist() == [800.0, 80.0]
    assert subtract_ambient(np.array([800.0, 80.0]), np.array([100.0, 100.0])).tolist() == [800.0, 80.0]
    assert subtract_ambient(np.array([800.0, 80.0]), np.array([750.0, 750.0])).tolist() == [273.0, 80.0]
    f = floor(ambient=[{"center_m": [0.5, 0.0], "radius_m": 0.1, "level": 750.0, "edge_m": 0.02}])
    assert f.ambient(np.array([[0.5, 0.05], [0.5, 0.11], [0.5, 0.5]])).tolist() == pytest.approx(
        [750, 375, 0]
    )


def test_the_pybullet_twin_reads_less_white_in_the_ambient_patch():
    from opencsi.parts.robot import Pose2D
    from opencsi.registry import make_rig

    cfg = parse_config(
        {
            "floor": {
                "lines": [{"points": [[0.0, 0.0], [1.0, 0.0]]}],
                "ambient": [{"center_m": [0.5, 0.5], "radius_m": 0.1, "level": 750.0}],
            },
            "radio": {"kind": "none"},
        }
    )
    with make_rig(cfg) as rig:
        reads = {}
        for where, y in (("dark", 0.8), ("patch", 0.5)):
            rig.robot.place(Pose2D(0.5 - 0.072, y, 0.0))
            rig.clock.sleep(1.0)
            reads[where] = rig.robot.ground()
    assert reads["dark"].left > 600 and reads["patch"].left < 1023 - 750 + 10
