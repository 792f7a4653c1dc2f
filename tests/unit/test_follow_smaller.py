"""The workbench's smaller edges: two floor files of one name, a DISPLAY with no X server behind it, a
figure title that fits its figure, and the video's text on an opaque box."""

import json

import numpy as np
import pytest

from opencsi.commands.cli import main
from tests.unit.test_follow_cli import FLOOR


def test_two_floor_files_of_one_name_are_two_floors_and_one_file_twice_is_refused(tmp_path, capsys):
    (tmp_path / "robot.toml").write_text('[robot]\nurl = "sim://ideal"\n')
    for sub, y in (("a", 0.5), ("b", 0.7)):
        (tmp_path / sub).mkdir()
        floor = FLOOR.split("[survey]")[1].replace("0.5]", f"{y}]")
        (tmp_path / sub / "track.toml").write_text("[survey]" + floor)
    out = tmp_path / "out"
    args = ["follow", "--config", str(tmp_path / "robot.toml"), "--out", str(out), "--no-progress"]
    args += ["--no-report", "--follower", "pid", "--floor"]
    rc = main([*args, str(tmp_path / "a" / "track.toml"), "--floor", str(tmp_path / "b" / "track.toml")])
    assert rc == 0
    floors = json.loads((out / "metrics.json").read_text())["followers"]["pid"]["floors"]
    assert set(floors) == {"a-track", "b-track"}
    rc = main(
        [
            *args,
            str(tmp_path / "a" / "track.toml"),
            "--floor",
            str(tmp_path / "a" / ".." / "a" / "track.toml"),
        ]
    )
    assert rc == 2 and "the same floor twice" in capsys.readouterr().err


def test_gui_with_a_display_that_no_x_server_answers_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    (tmp_path / "floor.toml").write_text(FLOOR.replace("sim://ideal", "sim://"))  # the PyBullet twin
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("DISPLAY", ":97")  # no socket /tmp/.X11-unix/X97 here
    from opencsi.workbench.gui import x_server_answers

    if x_server_answers(":97"):
        pytest.skip("an X server answers on :97 here")
    rc = main(["follow", "--config", str(tmp_path / "floor.toml"), "--out", str(tmp_path / "o"), "--gui"])
    err = capsys.readouterr().err
    assert (
        rc == 2 and "DISPLAY=:97 names no X server that answers" in err and len(err.strip().splitlines()) == 1
    )


def test_the_reports_figure_titles_fit_inside_their_figures(tmp_path, monkeypatch):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    drawn: list[Figure] = []
    save = Figure.savefig

    def keep(self, *args, **kwargs):
        save(self, *args, **kwargs)
        drawn.append(self)

    monkeypatch.setattr(Figure, "savefig", keep)
    (tmp_path / "floor.toml").write_text(FLOOR)
    rc = main(
        ["follow", "--config", str(tmp_path / "floor.toml"), "--out", str(tmp_path / "o"), "--no-progress"]
    )
    assert rc == 0 and drawn
    for fig in drawn:
        title = fig._suptitle
        if title is None:
            continue
        box = title.get_window_extent(FigureCanvasAgg(fig).get_renderer())
        assert box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height, title.get_text()


def test_the_videos_text_sits_on_an_opaque_box_over_tape_at_a_readable_size():
    from opencsi.workbench.video import VideoRecorder

    rec = VideoRecorder.__new__(VideoRecorder)
    frame = np.zeros((240, 320, 3), np.uint8)  # all tape
    rec._overlay(frame, 12.34, 0.0021)
    white = (frame == 255).all(axis=2)
    rows, cols = np.flatnonzero(white.any(axis=1)), np.flatnonzero(white.any(axis=0))
    inside = frame[rows.min() + 1 : rows.max(), cols.min() + 1 : cols.max()]
    glyphs = np.flatnonzero((inside[:, :, 0] < 60).any(axis=1))
    assert (inside == 255).all(axis=2).mean() > 0.6  # an opaque white ground under the text
    assert glyphs.max() - glyphs.min() + 1 >= 10  # glyphs at least 10 pixels tall in a 320-pixel frame


def test_check_follower_calls_a_follower_a_thousand_times_after_one_reset():
    from opencsi.acquisition.follower import PidFollower
    from opencsi.testing import ContractError, check_follower
    from opencsi.testing.follower import LONG_CALLS

    class Counting(PidFollower):
        calls = 0

        def step(self, reading):
            Counting.calls += 1
            return super().step(reading)

    class NanAt500(PidFollower):
        def reset(self, calibration):
            super().reset(calibration)
            self.n = 0

        def step(self, reading):
            self.n += 1
            return (float("nan"), 100) if self.n == 500 else super().step(reading)

    check_follower(Counting())
    assert Counting.calls >= 2 * 80 + LONG_CALLS
    with pytest.raises(ContractError, match="step\\(\\) #500"):
        check_follower(NanAt500())


def test_the_reports_provenance_holds_the_config_as_driven_and_the_painted_floor(tmp_path):
    import hashlib

    cv2 = pytest.importorskip("cv2")
    img = np.full((400, 700, 3), 255, np.uint8)
    cv2.line(img, (100, 200), (600, 200), (0, 0, 0), 19, cv2.LINE_AA)
    cv2.imwrite(str(tmp_path / "line.png"), img)
    (tmp_path / "line.toml").write_text(
        '[floor]\nimage = "line.png"\npixel_m = 0.001\norigin_m = [0.1, 0.2]\nrotation_deg = 10.0\n'
    )
    out = tmp_path / "out"
    rc = main(
        [
            "follow",
            "--floor",
            str(tmp_path / "line.toml"),
            "--follower",
            "pid",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0
    report = (out / "report.md").read_text()
    prov = json.loads(report.split("## Provenance")[1].split("```json")[1].split("```")[0])
    digest = hashlib.sha256((tmp_path / "line.png").read_bytes()).hexdigest()
    assert prov["config"]["floor"]["image"] == str((tmp_path / "line.png").resolve())
    floor = prov["floors"]["line"]
    assert (
        floor["image_sha256"] == digest and floor["origin_m"] == [0.1, 0.2] and floor["rotation_deg"] == 10.0
    )
