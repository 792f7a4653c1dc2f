"""Painted floors: a floor image drawn by someone outside the project (here with Pillow's ImageDraw) is
read as reflectance, sensed as a polyline floor is, its centreline traced (closed loops, crossings, a clear
error where it cannot be), and driven and scored by the built-in followers and a user's."""

import json
import math

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.config import load_config
from opencsi.errors import ConfigError
from opencsi.floors.painted import read_reflectance, trace_lines
from tests.unit.test_follow_cli import USER  # the follow tests' user follower (a proportional one)

PIL = pytest.importorskip("PIL")
from PIL import Image, ImageDraw  # noqa: E402

PX_M = 0.001
TAPE_PX = 19  # 19 mm tape at 1 mm a pixel


def eight_curve(n=20001):
    """A lemniscate of Gerono in image pixels (column, row): two 55 cm lobes crossing at the centre."""
    t = np.linspace(0.0, 2 * math.pi, n)
    return np.column_stack([700 + 550 * np.sin(t), 450 + 640 * np.sin(t) * np.cos(t)])


def spiral_curve(n=20001):
    """An Archimedean spiral of two turns, 10 cm to 54 cm from the centre, in image pixels."""
    t = np.linspace(0.0, 4 * math.pi, n)
    r = 100 + 35 * t
    return np.column_stack([650 + r * np.cos(t), 650 + r * np.sin(t)])


def draw(path, size, curves, mode="L", ink=0, paper=255):
    img = Image.new(mode, size, paper)
    d = ImageDraw.Draw(img)
    for c in curves:
        d.line([tuple(p) for p in c], fill=ink, width=TAPE_PX, joint="curve")
    img.save(path)
    return path


def to_world(curve, rows, origin=(0.0, 0.0)):
    """Image pixels (pixel centres at whole numbers, row 0 the top) to world metres."""
    return np.column_stack(
        [origin[0] + (curve[:, 0] + 0.5) * PX_M, origin[1] + (rows - curve[:, 1] - 0.5) * PX_M]
    )


def deviation_m(line, curve_m):
    """Each traced point's distance to the drawn curve (sampled every ~0.2 mm)."""
    from scipy.spatial import cKDTree

    return cKDTree(curve_m).query(line)[0]


def length_m(p):
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@pytest.fixture
def painted(tmp_path):
    draw(tmp_path / "eight.png", (1400, 900), [eight_curve()])
    draw(
        tmp_path / "spiral.png",
        (1300, 1300),
        [spiral_curve()],
        mode="RGB",
        ink=(20, 30, 60),
        paper=(255,) * 3,
    )
    (tmp_path / "eight.toml").write_text(
        '[floor]\nimage = "eight.png"\npixel_m = 0.001\norigin_m = [0.2, 0.1]\n'
    )
    (tmp_path / "spiral.toml").write_text('[floor]\nimage = "spiral.png"\npixel_m = 0.001\n')
    return tmp_path


def test_a_figure_eight_traces_to_one_closed_loop_through_its_crossing_started_by_the_rule(painted):
    cfg = load_config(None, floor=painted / "eight.toml")
    (line,) = cfg.floor.lines
    pts = np.asarray(line.points)
    truth = to_world(eight_curve(), 900, origin=(0.2, 0.1))
    assert line.name == "painted-0" and np.allclose(pts[0], pts[-1])  # closed
    assert deviation_m(pts, truth).max() < 0.002  # within 2 mm of the drawn curve
    assert length_m(pts) == pytest.approx(length_m(truth), rel=0.01)  # once round, through the crossing
    # the start: the loop's point nearest the image's origin, heading the way nearer +x
    corner = np.array([0.2, 0.1])
    assert np.linalg.norm(pts[0] - corner) == pytest.approx(
        np.linalg.norm(truth - corner, axis=1).min(), abs=0.002
    )
    assert pts[1, 0] > pts[0, 0]


def test_a_spiral_traces_to_one_open_line_from_its_end_nearest_the_origin(painted):
    (line,) = load_config(None, floor=painted / "spiral.toml").floor.lines
    pts = np.asarray(line.points)
    truth = to_world(spiral_curve(), 1300)
    dev = deviation_m(pts, truth)
    inner = slice(5, -5)  # beyond a tape width of the ends (4 mm a point), where the skeleton forks
    assert dev[inner].max() < 0.002 and dev.max() < 0.004
    # the skeleton stops about half a tape width short of each drawn end
    assert length_m(truth) - 0.04 < length_m(pts) < length_m(truth)
    ends = truth[[0, -1]]
    nearest = ends[np.argmin(np.linalg.norm(ends, axis=1))]
    assert np.linalg.norm(pts[0] - nearest) < 0.02


def test_an_x_crossing_traces_to_two_lines_each_straight_through(tmp_path):
    draw(
        tmp_path / "x.png",
        (900, 900),
        [np.array([[100, 450], [800, 450]]), np.array([[450, 100], [450, 800]])],
    )
    lines = trace_lines(read_reflectance(tmp_path / "x.png"), PX_M)
    assert len(lines) == 2
    for ln in lines:
        d = ln[-1] - ln[0]
        assert length_m(ln) == pytest.approx(np.linalg.norm(d), rel=1e-3)  # straight through the crossing
        assert np.linalg.norm(d) > 0.66


def test_a_drawing_that_cannot_be_traced_is_an_error_naming_the_key_and_where(tmp_path):
    draw(
        tmp_path / "tee.png",
        (900, 900),
        [np.array([[100, 450], [800, 450]]), np.array([[450, 100], [450, 450]])],
    )
    (tmp_path / "tee.toml").write_text('[floor]\nimage = "tee.png"\npixel_m = 0.001\n')
    with pytest.raises(
        ConfigError, match=r"floor\.image: .*a junction of 3 branches at \(0\.45\d, 0\.45\d\) m, image pixel"
    ):
        load_config(None, floor=tmp_path / "tee.toml")
    img = Image.new("L", (600, 600), 255)
    ImageDraw.Draw(img).rectangle([100, 100, 400, 400], fill=0)  # a 30 cm blot
    img.save(tmp_path / "blot.png")
    with pytest.raises(ConfigError, match="wider than tape can be"):
        trace_lines(read_reflectance(tmp_path / "blot.png"), PX_M)
    Image.new("L", (50, 50), 255).save(tmp_path / "blank.png")
    with pytest.raises(ConfigError, match="no dark region"):
        trace_lines(read_reflectance(tmp_path / "blank.png"), PX_M)


def test_grey_rgb_and_alpha_are_read_as_reflectance_and_other_depths_refused(tmp_path):
    Image.new("RGB", (4, 4), (200, 100, 50)).save(tmp_path / "rgb.png")
    y = (0.299 * 200 + 0.587 * 100 + 0.114 * 50) / 255  # ITU-R BT.601 luminance
    assert read_reflectance(tmp_path / "rgb.png") == pytest.approx(np.full((4, 4), y), abs=1 / 255)
    Image.new("L", (3, 2), 64).save(tmp_path / "grey.png")
    assert read_reflectance(tmp_path / "grey.png") == pytest.approx(np.full((2, 3), 64 / 255))
    Image.new("RGBA", (2, 2), (0, 0, 0, 0)).save(tmp_path / "clear.png")
    assert read_reflectance(tmp_path / "clear.png") == pytest.approx(np.ones((2, 2)))  # over white
    Image.fromarray(np.full((2, 2), 40000, dtype=np.uint16)).save(tmp_path / "deep.png")
    with pytest.raises(ConfigError, match="uint16 image; a floor image is 8-bit"):
        read_reflectance(tmp_path / "deep.png")
    (tmp_path / "no.toml").write_text('[floor]\nimage = "missing.png"\npixel_m = 0.001\n')
    with pytest.raises(ConfigError, match="missing.png: no such floor image"):
        load_config(None, floor=tmp_path / "no.toml")
    (tmp_path / "nopx.toml").write_text('[floor]\nimage = "grey.png"\n')
    with pytest.raises(ConfigError, match="floor.pixel_m: a painted floor"):
        load_config(None, floor=tmp_path / "nopx.toml")


def test_a_polyline_floor_painted_to_a_png_is_sensed_and_driven_exactly_as_the_polyline(tmp_path):
    import cv2

    from opencsi.registry import build_follower
    from opencsi.twin.floor import Floor
    from opencsi.workbench.drive import drive_floor

    poly = load_config(None, floor="curve")
    floor = Floor.from_config(poly.floor)
    cv2.imwrite(
        str(tmp_path / "curve.png"), floor.raster[::-1]
    )  # the raster as an image: top row = largest y
    corner = (floor.origin_m[0] - 0.0005, floor.origin_m[1] - 0.0005)
    points = poly.floor.lines[0].points
    (tmp_path / "painted.toml").write_text(
        f'[floor]\nimage = "curve.png"\npixel_m = 0.001\norigin_m = [{corner[0]!r}, {corner[1]!r}]\n'
        f'margin_m = 0.0\n[[floor.lines]]\nname = "curve"\npoints = {[list(p) for p in points]}\n'
    )
    painted = load_config(None, floor=tmp_path / "painted.toml")
    assert painted.floor.lines == poly.floor.lines  # given lines are the centreline: nothing traced
    pf = Floor.from_config(painted.floor)
    assert pf.origin_m == pytest.approx(floor.origin_m) and np.array_equal(pf.raster, floor.raster)
    a = drive_floor(poly, build_follower(poly), "pid")[0]
    b = drive_floor(painted, build_follower(painted), "pid")[0]
    assert a.completed and np.array_equal(a.trajectory, b.trajectory)


def test_a_turned_image_is_placed_turned_about_its_origin(tmp_path):
    draw(tmp_path / "bar.png", (400, 100), [np.array([[50, 50], [350, 50]])])
    (tmp_path / "bar.toml").write_text(
        '[floor]\nimage = "bar.png"\npixel_m = 0.001\norigin_m = [1.0, 1.0]\nrotation_deg = 90.0\n'
    )
    (line,) = load_config(None, floor=tmp_path / "bar.toml").floor.lines
    pts = np.asarray(line.points)
    # the bar runs along the image's width, 5 cm below its top edge: turned 90°, along +y at x = 1 - 0.05
    assert pts[:, 0] == pytest.approx(0.95, abs=0.001) and pts[0, 1] < pts[-1, 1]
    assert pts[0, 1] == pytest.approx(1.06, abs=0.01)


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_pid_original_and_a_users_follower_drive_and_score_the_figure_eight_and_film_it(painted):
    (painted / "mine.py").write_text(USER)
    out = painted / "out"
    args = [
        "follow",
        "--floor",
        str(painted / "eight.toml"),
        "--out",
        str(out),
        "--no-progress",
        "--no-report",
    ]
    rc = main(
        [*args, "--follower", "pid", "--follower", "original", "--follower", f"{painted / 'mine.py'}:Mine"]
    )
    assert rc == 0
    m = json.loads((out / "metrics.json").read_text())
    for name, f in m["followers"].items():
        (line,) = f["lines"]
        assert line["completed"], name
        assert line["distance_m"] == pytest.approx(3.63, abs=0.03), name  # once round the loop
        assert line["cross_track_max_m"] < 0.03 and line["lost_line_events"] == 0, name
    assert main([*args, "--follower", f"{painted / 'mine.py'}:Mine", "--video"]) == 0
    video = out / "Mine_eight_painted-0.mp4"
    assert video.stat().st_size > 10_000


def test_a_suite_floor_may_be_painted(painted, capsys):
    (painted / "suite.toml").write_text(
        '[[floor]]\nname = "eight"\nfile = "eight.toml"\nwhat = "a painted figure-eight"\n'
        "completed = true\nmax_cross_track_rms_m = 0.01\nmax_cross_track_max_m = 0.03\n"
    )
    out = painted / "suite-out"
    rc = main(
        ["follow", "--suite", "--suite-index", str(painted / "suite.toml"), "--follower", "pid"]
        + ["--out", str(out), "--no-progress", "--no-report"]
    )
    assert rc == 0 and "pass" in capsys.readouterr().out
    assert json.loads((out / "metrics.json").read_text())["followers"]["pid"]["floors"]["eight"]["passed"]
