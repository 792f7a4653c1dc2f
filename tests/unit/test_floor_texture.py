"""Floors: the tape layouts in assets/floors, the reflectance raster and the PyBullet floor texture."""

import numpy as np
import pytest

from opencsi.config import load_config
from opencsi.core.paths import asset
from opencsi.twin.floor import Floor


def test_the_paper_layout_is_8_straight_5_m_lines_50_cm_apart():
    cfg = load_config(asset("floors/paper.toml"))
    lines = [np.asarray(line.points) for line in cfg.floor.lines]
    assert len(lines) == 8
    for i, pts in enumerate(lines):
        assert len(pts) == 2
        assert np.linalg.norm(pts[1] - pts[0]) == pytest.approx(5.0)
        assert pts[0][1] == pts[1][1] == pytest.approx(0.5 * i)
    assert cfg.survey.step_m == 0.01 and cfg.floor.tape_width_m == 0.019


def test_the_curved_floor_bends_with_a_30_cm_radius():
    cfg = load_config(asset("floors/curve.toml"))
    pts = np.asarray(cfg.floor.lines[0].points)
    centre = np.array([0.9, 0.8])
    arc = pts[1:-1]
    assert np.allclose(np.linalg.norm(arc - centre, axis=1), 0.3, atol=1e-4)


@pytest.mark.parametrize("name", ["paper", "curve", "small", "demo"])
def test_every_floor_file_is_a_valid_config(name):
    cfg = load_config(asset(f"floors/{name}.toml"))
    assert cfg.floor.lines


def test_the_texture_puts_the_largest_y_on_the_top_row_and_the_tape_dark():
    floor = Floor.render([[(0.0, 0.0), (0.2, 0.0)]], margin_m=0.05)
    img = floor.texture_image()
    assert img.shape[:2] == floor.raster.shape and img.dtype == np.uint8
    assert np.array_equal(img[::-1, :, 0], floor.raster)
    row_tape = int(round((0.0 - floor.origin_m[1]) / floor.resolution_m))
    assert img[img.shape[0] - 1 - row_tape, img.shape[1] // 2, 0] == 0


def test_a_large_floor_texture_is_downsampled_to_max_px_keeping_the_aspect():
    floor = Floor.render([[(0.0, 0.0), (1.0, 0.0)]], margin_m=0.1)
    img = floor.texture_image(max_px=300)
    assert max(img.shape[:2]) <= 300
    assert img.shape[1] / img.shape[0] == pytest.approx(
        floor.raster.shape[1] / floor.raster.shape[0], rel=0.02
    )


def test_the_pybullet_floor_shows_the_tape_where_the_layout_has_it(tmp_path):
    from opencsi.twin.world import PyBulletWorld

    floor = Floor.render([[(0.0, 0.0), (0.3, 0.0)]], tape_width_m=0.05, margin_m=0.1)
    world = PyBulletWorld(floor, texture=True)
    try:
        assert world.texture_path is not None and world.texture_path.is_file()
        on = world.top_view((0.15, 0.0), 0.04, px=32)
        off = world.top_view((0.15, 0.08), 0.04, px=32)
        assert on.mean() < 0.5 * off.mean()
    finally:
        world.close()


def test_the_playground_texture_and_the_twin_floor_put_the_tape_in_the_same_place():
    from opencsi.hardware.playground import tape_texture

    lines = [[(0.5, 0.5), (2.5, 0.5)], [(0.5, 1.0), (1.5, 1.6), (2.4, 1.0)]]
    img = tape_texture(lines, world_w_m=3.0, world_h_m=2.0, tape_width_m=0.019)[:, :, 0]
    floor = Floor.render(lines, 0.019, 0.001, margin_m=0.05)
    rows, cols = img.shape
    xs = (np.arange(cols) + 0.5) * 3.0 / cols
    ys = 2.0 - (np.arange(rows) + 0.5) * 2.0 / rows  # the texture's top row is the largest y
    twin_tape = floor.reflectance(*np.meshgrid(xs, ys)) < 0.5
    tex_tape = img < 128
    assert tex_tape.sum() > 20_000  # about 2 x 2.8 m of 19 mm tape at 2 mm per pixel
    assert (twin_tape != tex_tape).sum() < 0.02 * tex_tape.sum()


def test_a_painted_floors_playground_texture_is_its_image_where_the_image_lies(tmp_path):
    import cv2

    from opencsi.hardware.playground import floor_texture

    image = np.full((200, 300), 255, np.uint8)
    cv2.line(image, (20, 100), (280, 60), 0, 10)  # 2 cm tape at 2 mm a pixel
    cv2.imwrite(str(tmp_path / "floor.png"), image)
    floor = Floor.painted(str(tmp_path / "floor.png"), 0.002, (0.5, 0.4), lines=[[(0.54, 0.6), (1.06, 0.68)]])
    tex = floor_texture(floor, world_w_m=3.0, world_h_m=2.0)[:, :, 0]
    # the image covers x 0.5..1.1 m, y 0.4..0.8 m: texture columns 250..550, rows (2 - 0.8) / 0.002 = 600..800
    part = tex[600:800, 250:550].astype(int)
    assert np.abs(part - image).mean() < 2.0 and ((part < 128) == (image < 128)).mean() > 0.99
    assert tex[:600].min() == 255 and tex[800:].min() == 255  # white around it
