"""Faults of the OS are errors, not tracebacks: a full disk, a read-only folder, an output that is a
folder where a file is meant (or under a file), a config that is not UTF-8: one line naming the path and
the reason, exit 2, and no ``.partial`` file or output that looks complete left behind."""

from __future__ import annotations

import pytest

from .conftest import assert_clean_error, run_cli


def _leftovers(folder):
    return sorted(p.name for p in folder.rglob("*") if p.is_file())


@pytest.fixture
def big_map(tmp_path):
    """A map folder whose store is ~4 MB uncompressed (10 stops, 100 subframes, 1200 subcarriers)."""
    from tests.unit.test_store import _make_map

    folder, _ = _make_map(tmp_path, n_loc=10, n_sf=100, n_sc=1200)
    return folder


def test_convert_on_a_full_disk_is_one_line_exit_2_and_leaves_no_partial(big_map, full_disk):
    out = run_cli("convert", big_map, "--out", full_disk / "m.h5", "--no-progress", "--compression", "none")
    assert out.returncode != 139, "segmentation fault"
    assert_clean_error(out, str(full_disk / "m.h5"), "No space left on device")
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert _leftovers(full_disk) == []


def test_convert_past_the_file_size_limit_is_one_line_exit_2_and_leaves_no_partial(big_map, tmp_path):
    dest = tmp_path / "dest"
    out = run_cli(
        "convert", big_map, "--out", dest / "m.h5", "--no-progress", "--compression", "none",
        file_size_limit_bytes=1 << 20,
    )  # fmt: skip
    assert out.returncode != 139, "segmentation fault"
    assert_clean_error(out, str(dest / "m.h5"), "File too large")
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert _leftovers(dest) == []


def test_survey_on_a_full_disk_names_its_output_folder(full_disk):
    out = run_cli("survey", "--out", full_disk / "s", "--no-progress", "--no-plot", "--floor", "small")
    assert_clean_error(out, f"--out {full_disk / 's'}", "No space left on device")


@pytest.mark.parametrize(
    "argv",
    [
        ["convert", "{map}", "--out", "{ro}/m.h5", "--no-progress"],
        ["preprocess", "{store}", "--out", "{ro}/f.h5", "--no-progress"],
        ["generate", "--out", "{ro}/g.h5", "--subframes", "1"],
        ["survey", "--out", "{ro}/s", "--no-progress"],
        ["experiment", "random-tp", "--features", "{store}", "--out", "{ro}/e"],
    ],
    ids=lambda a: a[0],
)
def test_a_read_only_output_folder_is_refused_before_any_work(argv, map_and_store, read_only_dir):
    folder, store = map_and_store
    args = [a.format(map=folder, store=store, ro=read_only_dir) for a in argv]
    assert_clean_error(run_cli(*args), str(read_only_dir), "not writable")


def test_convert_onto_an_existing_folder_is_refused_before_converting(map_and_store, tmp_path):
    folder, _ = map_and_store
    (tmp_path / "there").mkdir()
    assert_clean_error(run_cli("convert", folder, "--out", tmp_path / "there"), "is a folder")


def test_an_output_under_a_file_is_refused(map_and_store, tmp_path):
    folder, store = map_and_store
    out = run_cli("convert", folder, "--out", store / "x.h5", "--no-progress")
    assert_clean_error(out, "is a file, not a folder")
    (tmp_path / "plain").write_text("x")
    assert_clean_error(run_cli("survey", "--out", tmp_path / "plain", "--no-progress"), "is a file")


def test_a_config_that_is_not_utf8_is_named_with_the_offset(tmp_path):
    (tmp_path / "bad.toml").write_bytes(b"seed = 1 # \xff\xfe\n")
    out = run_cli("config", "check", tmp_path / "bad.toml")
    assert_clean_error(out, "bad.toml", "not UTF-8", "offset 11")


def test_export_on_a_full_disk_is_one_line_exit_2_and_leaves_no_partial(big_map, tmp_path, full_disk):
    from opencsi.formats.convert import convert_folder

    convert_folder(big_map, tmp_path / "s.h5", compression=None)
    out = run_cli("export", tmp_path / "s.h5", "--format", "release", "--out", full_disk / "r.h5")
    assert_clean_error(out, str(full_disk / "r.h5"), "No space left on device")
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert _leftovers(full_disk) == []


def test_preprocess_on_a_full_disk_is_one_line_exit_2_and_leaves_no_partial(big_map, tmp_path, full_disk):
    from opencsi.formats.convert import convert_folder

    convert_folder(big_map, tmp_path / "s.h5", compression=None)
    out = run_cli("preprocess", tmp_path / "s.h5", "--out", full_disk / "f.h5", "--no-progress",
                  "--max-jump-rad", "100")  # fmt: skip
    if out.returncode == 0:
        pytest.skip("the features of this map fit in the small file system")
    assert_clean_error(out, str(full_disk / "f.h5"))
    assert _leftovers(full_disk) == []
