"""The issue's bad-input list, end to end through the commands: a clear error or a repair report each."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.errors import FormatError
from opencsi.formats.convert import convert_folder
from opencsi.formats.features import read_features, write_features
from opencsi.formats.srsfiles import encode_else, encode_info, parse_else, parse_info
from opencsi.formats.store import RadioMapStore
from tests.unit.test_store import _make_map


def test_truncated_else_and_info_files_keep_their_whole_records_and_report_the_cut():
    e = np.full((5, 21), -70.0, np.float32)
    e[:, 0] = np.arange(5)
    got = parse_else(encode_else(e)[:-10])
    assert len(got) == 4 and got.report.trailing_bytes == 2 and got.report.n_gap_bytes == 21 * 4 - 12
    info = np.tile(np.array([[1, 100, 4, 1, 0]], np.float32), (5, 1))
    gi = parse_info(encode_info(info)[:-4])
    assert len(gi) == 4 and gi.report.n_gap_bytes == 16


def test_zero_filled_else_and_info_files_hold_no_record():
    assert len(parse_else(bytes(21 * 4 * 10))) == 0
    assert len(parse_info(bytes(5 * 4 * 10))) == 0


def test_a_location_whose_ce_file_is_empty_is_listed_and_strict_mode_fails(tmp_path, capsys):
    folder, _ = _make_map(tmp_path, n_sc=20)
    (folder / "ce" / "ce_1_raw.txt").write_bytes(b"")
    s = convert_folder(folder, tmp_path / "a.h5")
    assert s.empty_locations == [1] and s.n_snapshots == 12
    with RadioMapStore.open(tmp_path / "a.h5") as st:
        assert st.locations().count.tolist() == [6, 0, 6]
    assert main(["convert", str(folder), "--out", str(tmp_path / "b.h5"), "--no-progress", "--strict"]) == 1
    assert "no measurement at all: 1 (ids 1)" in capsys.readouterr().out


def test_a_truncated_store_is_a_clear_error_in_every_command(tmp_path, capsys):
    folder, _ = _make_map(tmp_path, n_sc=20)
    convert_folder(folder, tmp_path / "a.h5")
    raw = (tmp_path / "a.h5").read_bytes()
    (tmp_path / "cut.h5").write_bytes(raw[: len(raw) // 2])
    for argv in (
        ["preprocess", str(tmp_path / "cut.h5"), "--out", str(tmp_path / "f.h5"), "--no-progress"],
        ["export", str(tmp_path / "cut.h5"), "--format", "release", "--out", str(tmp_path / "r.h5")],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "not a readable HDF5 file" in err and "Traceback" not in err


def _damage_first_chunk(path, dataset):
    with h5py.File(path, "r") as f:
        info = f[dataset].id.get_chunk_info(0)
    with open(path, "r+b") as fh:
        fh.seek(info.byte_offset + 4)
        fh.write(b"\xff" * min(64, info.size - 8))


def test_a_damaged_chunk_is_reported_with_the_rows_it_holds(tmp_path):
    folder, _ = _make_map(tmp_path, n_sc=20)
    convert_folder(folder, tmp_path / "a.h5")
    _damage_first_chunk(tmp_path / "a.h5", "amplitude")
    with (
        RadioMapStore.open(tmp_path / "a.h5") as s,
        pytest.raises(FormatError, match="cannot read snapshots 0"),
    ):
        s.read()
    rng = np.random.default_rng(0)
    write_features(
        tmp_path / "f.h5",
        rng.normal(size=(3000, 2, 39, 4)),
        np.zeros((3000, 2)),
        np.zeros(3000, int),
        np.arange(3000),
        provenance={},
    )
    _damage_first_chunk(tmp_path / "f.h5", "features")
    with pytest.raises(FormatError, match="damaged"):
        read_features(tmp_path / "f.h5")
