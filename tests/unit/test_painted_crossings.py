"""Crossings on painted floors drawn with OpenCV (``cv2.line`` / ``cv2.polylines``, antialiased or not):
X crossings at 30-90 degrees in any orientation and figure-eights are traced straight through, for tape
12-25 mm wide; two T-junctions joined by a short bar are not taken for a crossing; and pid drives the
figure-eight of a 90-degree crossing round."""

import hashlib
import json
import math

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.errors import ConfigError
from opencsi.floors.painted import trace_lines

cv2 = pytest.importorskip("cv2")

PX_M = 0.001  # 1 mm a pixel
WIDTHS_PX = (12, 19, 25)
ANGLES_DEG = (30, 45, 60, 90)


def reflectance(img: np.ndarray) -> np.ndarray:
    return img.astype(np.float32) / 255.0


def x_crossing(angle_deg: float, width_px: int, antialiased: bool, turn_deg: float) -> np.ndarray:
    """Two 70 cm strokes crossing at the centre of a 90 cm image at ``angle_deg``, the first turned by
    ``turn_deg`` from the image's rows (1/16-pixel end points)."""
    img = np.full((900, 900), 255, np.uint8)
    for a in (turn_deg, turn_deg + angle_deg):
        d = np.array([math.cos(math.radians(a)), math.sin(math.radians(a))])
        p, q = (np.rint((450 + s * 350 * d) * 16).astype(int) for s in (-1, 1))
        cv2.line(img, tuple(p), tuple(q), 0, width_px, cv2.LINE_AA if antialiased else cv2.LINE_8, shift=4)
    return img


def eight(half_angle_deg: float, n: int = 4001) -> np.ndarray:
    """A lemniscate of Gerono (image pixels): lobes 55 cm long whose strokes cross at the centre (700,
    450) at twice ``half_angle_deg``."""
    t = np.linspace(0.0, 2 * math.pi, n)
    b = 550 * math.tan(math.radians(half_angle_deg))
    return np.column_stack([700 + 550 * np.sin(t), 450 + b * np.sin(t) * np.cos(t)])


def draw_eight(half_angle_deg: float, width_px: int, antialiased: bool) -> np.ndarray:
    img = np.full((900, 1400), 255, np.uint8)
    pts = np.rint(eight(half_angle_deg)).astype(np.int32)
    cv2.polylines(img, [pts], True, 0, width_px, cv2.LINE_AA if antialiased else cv2.LINE_8)
    return img


def to_world(curve: np.ndarray, rows: int) -> np.ndarray:
    return np.column_stack([(curve[:, 0] + 0.5) * PX_M, (rows - curve[:, 1] - 0.5) * PX_M])


def length_m(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@pytest.mark.parametrize("antialiased", [True, False])
@pytest.mark.parametrize("width_px", WIDTHS_PX)
@pytest.mark.parametrize("angle_deg", ANGLES_DEG)
def test_an_x_crossing_is_traced_as_two_straight_lines_at_any_angle_width_and_turn(
    angle_deg, width_px, antialiased
):
    for turn_deg in (0.0, 17.0, 73.0):
        lines = trace_lines(reflectance(x_crossing(angle_deg, width_px, antialiased, turn_deg)), PX_M)
        assert len(lines) == 2, (turn_deg, len(lines))
        for ln in lines:
            chord = ln[-1] - ln[0]
            u = chord / np.linalg.norm(chord)
            off = np.abs((ln - ln[0]) @ np.array([-u[1], u[0]]))
            assert np.linalg.norm(chord) > 0.66, turn_deg  # end to end, through the crossing
            assert off.max() < 0.002, (turn_deg, off.max())  # straight: within 2 mm of its chord


@pytest.mark.parametrize("antialiased", [True, False])
@pytest.mark.parametrize("width_px", WIDTHS_PX)
@pytest.mark.parametrize("crossing_deg", [31, 57, 90])
def test_a_figure_eight_is_one_closed_loop_through_its_crossing(crossing_deg, width_px, antialiased):
    from scipy.spatial import cKDTree

    img = draw_eight(crossing_deg / 2, width_px, antialiased)
    (line,) = trace_lines(reflectance(img), PX_M)
    truth = to_world(eight(crossing_deg / 2, 20001), 900)
    assert np.allclose(line[0], line[-1])  # closed
    assert length_m(line) == pytest.approx(length_m(truth), rel=0.01)  # once round
    dist, k = cKDTree(truth).query(line)
    assert dist.max() < 0.002
    # along the drawn curve in order: straight through the crossing, never turning onto the other stroke
    centre = np.array([0.7005, 0.4495])
    away = np.linalg.norm(line - centre, axis=1) > 0.01
    step = np.diff(k[away])
    step = (step + len(truth) // 2) % len(truth) - len(truth) // 2
    assert np.abs(step).max() < 0.01 * len(truth) or np.sum(np.abs(step) > 0.01 * len(truth)) <= 1


def test_two_t_junctions_joined_by_a_short_bar_are_not_taken_for_a_crossing():
    img = np.full((900, 900), 255, np.uint8)
    for p, q in (((400, 100), (400, 800)), ((470, 100), (470, 800)), ((400, 450), (470, 450))):
        cv2.line(img, p, q, 0, 19, cv2.LINE_AA)
    with pytest.raises(ConfigError, match="a junction of 3 branches at"):
        trace_lines(reflectance(img), PX_M)


def test_pid_completes_a_figure_eight_drawn_with_opencv_crossing_at_90_degrees(tmp_path):
    cv2.imwrite(str(tmp_path / "eight.png"), draw_eight(45.0, 19, True))
    (tmp_path / "eight.toml").write_text('[floor]\nimage = "eight.png"\npixel_m = 0.001\n')
    out = tmp_path / "out"
    rc = main(
        ["follow", "--floor", str(tmp_path / "eight.toml"), "--follower", "pid", "--out", str(out)]
        + ["--no-progress", "--no-report"]
    )
    assert rc == 0
    metrics = json.loads((out / "metrics.json").read_text())
    (line,) = metrics["followers"]["pid"]["lines"]
    assert line["completed"] and line["lost_line_events"] == 0
    assert line["distance_m"] == pytest.approx(length_m(to_world(eight(45.0, 20001), 900)), rel=0.02)
    assert line["cross_track_max_m"] <= 0.02
    # the driven floor, named in metrics.json with its image's hash, pixel and placement
    floor = metrics["floors"]["eight"]
    digest = hashlib.sha256((tmp_path / "eight.png").read_bytes()).hexdigest()
    assert floor["image"] == str((tmp_path / "eight.png").resolve()) and floor["image_sha256"] == digest
    assert floor["pixel_m"] == 0.001 and floor["origin_m"] == [0.0, 0.0] and floor["rotation_deg"] == 0.0
    assert floor["lines_traced"] and floor["lines"] == ["painted-0"]
    assert metrics["config"]["floor"]["image"] == floor["image"]  # the config as driven, not the demo floor


def test_an_image_far_finer_than_the_sensors_see_is_warned_of_and_traced_at_1_mm(caplog):
    img = np.full((2400, 2400), 255, np.uint8)  # 48 cm at 0.2 mm a pixel
    cv2.line(img, (200, 1200), (2200, 1200), 0, 95, cv2.LINE_AA)  # 19 mm tape
    with caplog.at_level("WARNING", logger="opencsi.floors.painted"):
        (line,) = trace_lines(reflectance(img), 0.0002)
    assert "far finer than the ground sensors see" in caplog.text
    assert np.abs(line[:, 1] - (2400 - 1200 - 0.5) * 0.0002).max() < 0.001  # on the drawn centre
    with caplog.at_level("WARNING", logger="opencsi.floors.painted"):
        caplog.clear()
        trace_lines(reflectance(img[::5, ::5].copy()), 0.001)
    assert not caplog.text
