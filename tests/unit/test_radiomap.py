"""The original radio-map folder layout: create, add stops atomically, reopen, and disagreements."""

from __future__ import annotations

import json
import os

import pytest

from opencsi.errors import FormatError
from opencsi.formats.radiomap import RadioMapFolder


def _stop(tmp, tag: str, size: int = 44):
    d = tmp / f"rec_{tag}"
    d.mkdir()
    for k in ("ce", "else", "info"):
        (d / f"{k}.txt").write_bytes(bytes([len(tag)]) * size)
    return d / "ce.txt", d / "else.txt", d / "info.txt"


def test_a_created_map_has_the_original_layout_and_the_manifest(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {"seed": 3})
    for k in ("ce", "else", "info"):
        assert (tmp_path / "map" / k).is_dir()
    assert json.loads((tmp_path / "map" / "locations.json").read_text()) == {}
    assert m.manifest() == {"seed": 3}
    assert m.locations() == {}
    assert m.next_id() == 0


def test_added_stops_are_moved_into_place_and_listed_in_locations_json(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {})
    ce, el, info = _stop(tmp_path, "a")
    paths = m.add_location(0, (12.5, 50.0), ce, el, info)
    assert paths.ce == tmp_path / "map" / "ce" / "ce_0_raw.txt"
    assert paths.else_ == tmp_path / "map" / "else" / "else_0_raw.txt"
    assert paths.info.read_bytes() == b"\x01" * 44
    assert not ce.exists()
    assert json.loads((tmp_path / "map" / "locations.json").read_text()) == {"0": [12.5, 50.0]}
    m.add_location(1, (13.5, 50.0), *_stop(tmp_path, "bb"))
    again = RadioMapFolder.open(tmp_path / "map")
    assert again.locations() == {0: (12.5, 50.0), 1: (13.5, 50.0)}
    assert again.next_id() == 2
    assert again.leftovers() == {}


def test_a_committed_id_cannot_be_added_twice(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {})
    m.add_location(0, (0, 0), *_stop(tmp_path, "a"))
    with pytest.raises(FormatError, match="already"):
        m.add_location(0, (1, 0), *_stop(tmp_path, "b"))


def test_files_of_an_uncommitted_stop_are_leftovers_and_get_overwritten(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {})
    m.add_location(0, (0, 0), *_stop(tmp_path, "a"))
    # a survey killed after moving stop 1's files but before rewriting locations.json
    ce, el, info = _stop(tmp_path, "xx")
    os.replace(ce, m.paths(1).ce)
    os.replace(el, m.paths(1).else_)
    reopened = RadioMapFolder.open(tmp_path / "map")
    assert reopened.locations() == {0: (0.0, 0.0)}
    assert set(reopened.leftovers()) == {1}
    reopened.add_location(1, (1, 0), *_stop(tmp_path, "yyy"))
    assert reopened.paths(1).ce.read_bytes() == b"\x03" * 44
    assert RadioMapFolder.open(tmp_path / "map").leftovers() == {}


def test_a_locations_json_that_lists_a_stop_without_files_is_an_error_naming_it(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {})
    m.add_location(0, (0, 0), *_stop(tmp_path, "a"))
    m.add_location(1, (1, 0), *_stop(tmp_path, "b"))
    m.paths(1).info.unlink()
    with pytest.raises(FormatError, match=r"no info/ file: ids 1"):
        RadioMapFolder.open(tmp_path / "map")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "must be a JSON object"),
        ('{"0": [1]}', "entries not of the form"),
        ('{"a": [1, 2]}', "entries not of the form"),
        ('{"-1": [1, 2]}', "entries not of the form"),
        ('{"0": [NaN, 2]}', "finite"),
    ],
)
def test_a_malformed_locations_json_is_an_error_that_says_what_is_wrong(tmp_path, text, match):
    RadioMapFolder.create(tmp_path / "map", {})
    (tmp_path / "map" / "locations.json").write_text(text)
    with pytest.raises(FormatError, match=match):
        RadioMapFolder.open(tmp_path / "map")


def test_missing_folder_or_locations_json_is_a_clear_error(tmp_path):
    with pytest.raises(FormatError, match="no such radio map"):
        RadioMapFolder.open(tmp_path / "nothing")
    (tmp_path / "bare").mkdir()
    with pytest.raises(FormatError, match="locations.json"):
        RadioMapFolder.open(tmp_path / "bare")


def test_create_refuses_a_folder_that_holds_files(tmp_path):
    (tmp_path / "map").mkdir()
    (tmp_path / "map" / "x").write_text("")
    with pytest.raises(FormatError, match="not empty"):
        RadioMapFolder.create(tmp_path / "map", {})


def test_manifest_updates_merge_and_survive_reopen(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {"seed": 1, "config": {"a": 1}})
    m.update_manifest({"odometry": [[0, 0, 0]]})
    assert RadioMapFolder.open(tmp_path / "map").manifest() == {
        "seed": 1,
        "config": {"a": 1},
        "odometry": [[0, 0, 0]],
    }
    assert not [p for p in (tmp_path / "map").iterdir() if p.name.startswith(".")]


def test_a_map_of_the_original_tool_without_manifest_opens(tmp_path):
    root = tmp_path / "orig"
    for k in ("ce", "else", "info"):
        (root / k).mkdir(parents=True)
        (root / k / f"{k}_0_raw.txt").write_bytes(b"")
    (root / "locations.json").write_text('{"0": [100, 50]}')
    m = RadioMapFolder.open(root)
    assert m.manifest() == {}
    assert m.locations() == {0: (100.0, 50.0)}


def test_a_missing_source_file_or_bad_id_is_refused_before_anything_moves(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {})
    ce, el, info = _stop(tmp_path, "a")
    info.unlink()
    with pytest.raises(FormatError, match="no such info file"):
        m.add_location(0, (0, 0), ce, el, info)
    assert ce.exists()
    with pytest.raises(FormatError, match="non-negative"):
        m.add_location(-1, (0, 0), ce, el, info)
