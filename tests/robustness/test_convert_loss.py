"""No silent loss in convert: records dropped by an option, empty or all-invalid else/info files and a
ce.txt cut inside a record show in the printed summary and make ``--strict`` fail; after an insertion of
any length the reader finds the records that follow it again."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.formats.srsfiles import encode_ce, parse_ce
from tests.unit.test_store import _make_map

from .conftest import run_cli


def _convert(folder, out, *extra):
    return run_cli("convert", folder, "--out", out, "--no-progress", "--strict", *extra)


def test_records_dropped_by_n_subcarriers_are_in_the_summary_and_fail_strict(tmp_path):
    folder, _ = _make_map(tmp_path, n_sc=20)
    out = _convert(folder, tmp_path / "a.h5", "--n-subcarriers", "7")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "SC_ID beyond the 7 subcarriers" in out.stdout and "--n-subcarriers" in out.stdout


@pytest.mark.parametrize("kind", ["else", "info"])
@pytest.mark.parametrize("content", [b"", bytes(400), b"\xff" * 400], ids=["empty", "zeros", "garbage"])
def test_an_empty_or_all_invalid_side_file_is_reported_and_fails_strict(tmp_path, kind, content):
    folder, _ = _make_map(tmp_path, n_sc=20)
    next((folder / kind).iterdir()).write_bytes(content)
    out = _convert(folder, tmp_path / "a.h5")
    assert out.returncode == 1, out.stdout + out.stderr
    assert "else/info files" in out.stdout, out.stdout
    assert "Traceback" not in out.stderr


def test_a_ce_file_cut_inside_a_record_fails_strict(tmp_path):
    folder, _ = _make_map(tmp_path, n_sc=20)
    ce = sorted((folder / "ce").iterdir())[1]
    ce.write_bytes(ce.read_bytes()[:-41])  # 3 bytes into the last record
    out = _convert(folder, tmp_path / "a.h5")
    assert out.returncode == 1 and "cut inside a record: 3 bytes" in out.stdout, out.stdout


def test_a_clean_map_passes_strict(tmp_path):
    folder, _ = _make_map(tmp_path, n_sc=20)
    out = _convert(folder, tmp_path / "a.h5")
    assert out.returncode == 0, out.stdout + out.stderr


def _clean_ce(n_subframes=100, n_sc=40, seed=0) -> bytes:
    rng = np.random.default_rng(seed)
    csi = rng.normal(size=(n_subframes, 4, n_sc)) + 1j * rng.normal(size=(n_subframes, 4, n_sc))
    return encode_ce(np.arange(n_subframes), csi.astype(np.complex64))


@pytest.mark.parametrize("n_garbage", [1, 2, 3, 5, 1000, 1001, 1002, 1003])
def test_after_an_insertion_of_any_length_the_reader_finds_every_record_again(n_garbage):
    clean = _clean_ce()
    ref = parse_ce(clean)
    at = len(clean) // 3 // 44 * 44  # between two records
    garbage = np.random.default_rng(n_garbage).integers(0, 256, n_garbage, dtype=np.uint8).tobytes()
    got = parse_ce(clean[:at] + garbage + clean[at:])
    assert len(got) == len(ref)
    assert got.report.n_gap_bytes == n_garbage
    np.testing.assert_array_equal(got.amplitude, ref.amplitude)
    np.testing.assert_array_equal(got.tti, ref.tti)
    after = got.offset >= at
    np.testing.assert_array_equal(got.offset[after], ref.offset[ref.offset >= at] + n_garbage)


def test_two_misaligned_insertions_lose_only_the_records_they_split():
    clean = _clean_ce()
    buf = clean[:1000] + b"x" + clean[1000:5000] + b"yy" + clean[5000:]
    got = parse_ce(buf)
    assert len(got) == len(parse_ce(clean)) - 2  # the records at bytes 968 and 4972 are split
    assert got.report.n_resynced > 0


def test_convert_realigns_after_an_odd_insertion_and_reports_it(tmp_path):
    folder, _ = _make_map(tmp_path, n_sc=20)
    ce = sorted((folder / "ce").iterdir())[0]
    raw = ce.read_bytes()
    ce.write_bytes(raw[:440] + b"\x01" + raw[440:])
    out = run_cli("convert", folder, "--out", tmp_path / "a.h5", "--no-progress")
    assert out.returncode == 0, out.stderr
    assert "18 snapshots" in out.stdout and "found again off the 4-byte grid" in out.stdout
