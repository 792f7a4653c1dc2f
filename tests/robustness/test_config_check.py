"""``config check`` is the run's check: each bad floor, room and part below is refused by
``opencsi config check`` and by the run alike, with the file and key named and no traceback (the
property test in test_config_check_property.py draws combinations of them)."""

from __future__ import annotations

import pytest

from opencsi.twin.channel.geometry import load_room

from .conftest import assert_clean_error, run_cli
from .test_config_check_property import DOT, ROOM

CASES = {
    "zero-length line": ("[[floor.lines]]\npoints = [[0.5, 0.5], [0.5, 0.5]]\n", "zero-length segment"),
    "absurd coordinate": ("[[floor.lines]]\npoints = [[0.5, 0.5], [1e300, 0.5]]\n", "within ±1000 m"),
    "nan coordinate": ("[[floor.lines]]\npoints = [[0.5, 0.5], [nan, 0.5]]\n", "finite"),
    "raster over budget": (
        "[floor]\nmargin_m = 10.0\n[[floor.lines]]\npoints = [[0.5, 0.5], [9.0, 0.5]]\n",
        "over the budget",
    ),
    "line outside the room": ("[[floor.lines]]\npoints = [[0.5, 0.5], [30.0, 0.5]]\n", "is outside room"),
    "wrong parameter type": ('[follower]\nkind = "original"\ngain = "high"\n', "expected float"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_config_check_and_the_survey_refuse_a_bad_floor_or_part_alike(tmp_path, case):
    text, needle = CASES[case]
    (tmp_path / "c.toml").write_text(text)
    assert_clean_error(run_cli("config", "check", "c.toml", cwd=tmp_path), "c.toml", needle)
    out = run_cli("survey", "--config", "c.toml", "--out", "m", "--no-progress", "--no-plot", cwd=tmp_path)
    assert_clean_error(out, "c.toml", needle)


def test_follow_refuses_a_zero_length_line_before_driving(tmp_path):
    (tmp_path / "c.toml").write_text(CASES["zero-length line"][0])
    out = run_cli("follow", "--config", "c.toml", "--out", "o", "--no-progress", "--no-report", cwd=tmp_path)
    assert_clean_error(out, "zero-length segment")


@pytest.mark.parametrize(("n_dots", "extra", "needle"), [
    (1, "", "1 Dot(s) with 2 antenna port(s)"),
    (3, "", "3 Dot(s) with 6 antenna port(s)"),
    (2, 'colour = "red"\n', "colour: unknown key"),
    (2, '[[furniture]]\nnmae = "d"\ncenter_m = [0, 0, 0.3]\nsize_m = [1, 1, 0.6]\n', "did you mean 'name'"),
])  # fmt: skip
def test_a_bad_room_is_refused_by_config_check_and_generate(tmp_path, n_dots, extra, needle):
    dots = "".join(DOT.format(x=1.0 + 0.5 * i) for i in range(n_dots))
    (tmp_path / "room.toml").write_text(ROOM + dots + extra)
    (tmp_path / "c.toml").write_text('[channel]\nroom = "room.toml"\n')
    assert_clean_error(run_cli("config", "check", "c.toml", cwd=tmp_path), "room.toml", needle)
    out = run_cli("generate", "--config", "c.toml", "--out", "g.h5", "--subframes", "1", cwd=tmp_path)
    assert_clean_error(out, "room.toml", needle)
    assert not (tmp_path / "g.h5").exists()


def test_a_room_without_scatterers_has_none_by_default(tmp_path):
    (tmp_path / "room.toml").write_text(ROOM + DOT.format(x=1.0) + DOT.format(x=1.5))
    room = load_room(tmp_path / "room.toml")
    assert room.scatterers.position_m.shape == (0, 3)
