"""The HDF5 store and `opencsi convert`: round trip, provenance, crash safety, bad maps."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.errors import FormatError
from opencsi.formats.convert import convert_folder
from opencsi.formats.radiomap import RadioMapFolder
from opencsi.formats.srsfiles import encode_ce, encode_else, encode_info
from opencsi.formats.store import RadioMapStore, StoreWriter


def _make_map(root, n_loc=3, n_sf=6, n_sc=12, seed=0, truth=True, tear=None):
    """A radio map folder of n_loc stops; returns (folder, {id: csi})."""
    rng = np.random.default_rng(seed)
    manifest = {"seed": seed, "config": {"survey": {"step_m": 0.01}}}
    if truth:
        manifest["true_position_m"] = {str(i): [i * 0.01 + 0.001, 0.5] for i in range(n_loc)}
    m = RadioMapFolder.create(root / "map", manifest)
    truth_csi = {}
    for i in range(n_loc):
        csi = (rng.normal(size=(n_sf, 4, n_sc)) + 1j * rng.normal(size=(n_sf, 4, n_sc))).astype(np.complex64)
        truth_csi[i] = csi
        rec = root / f"rec{i}"
        rec.mkdir()
        ce = encode_ce(np.arange(n_sf) + 100 * i, csi)
        if tear is not None and i == tear:
            w = np.frombuffer(ce, "<u4")
            ce = np.concatenate([w[:30], w[33:]]).tobytes()
        (rec / "ce.txt").write_bytes(ce)
        el = rng.normal(-80, 3, size=(n_sf, 21)).astype(np.float32)
        el[:, 0] = np.arange(n_sf) + 100 * i
        (rec / "else.txt").write_bytes(encode_else(el))
        info = np.tile(np.array([[7, 100, 4, 1, 0]], np.float32), (n_sf, 1))
        info[:, 4] = el[:, 0]
        (rec / "info.txt").write_bytes(encode_info(info))
        m.add_location(i, (i * 1.0, 50.0), rec / "ce.txt", rec / "else.txt", rec / "info.txt")
    return root / "map", truth_csi


def test_a_converted_map_holds_the_recorded_csi_bit_exact_with_positions_and_provenance(tmp_path):
    folder, csi = _make_map(tmp_path)
    summary = convert_folder(folder, tmp_path / "map.h5")
    assert summary.n_snapshots == 18 and summary.n_locations == 3
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        assert len(s) == 18 and s.n_subcarriers == 12
        for i in range(3):
            snap = s.location(i)
            np.testing.assert_array_equal(snap.amplitude, np.abs(csi[i]))
            np.testing.assert_array_equal(snap.phase, np.angle(csi[i]))
            np.testing.assert_array_equal(snap.position_m, np.tile([i / 100, 0.5], (6, 1)))
            np.testing.assert_allclose(snap.true_position_m[:, 0], i * 0.01 + 0.001)
            np.testing.assert_array_equal(snap.snapshot_id, np.arange(6))
            np.testing.assert_array_equal(snap.tti, np.arange(6) + 100 * i)
        el, el_loc = s.metrics("else")
        assert el.shape == (18, 21) and el_loc.tolist() == [0] * 6 + [1] * 6 + [2] * 6
        prov = s.provenance
        assert prov["seed"] == 0 and len(prov["source_sha256"]) == 9
        assert all(len(h) == 64 for h in prov["source_sha256"].values())
        assert s.locations().report[0]["ce"]["n_records"] == 72


def test_true_positions_come_from_the_survey_stop_log_in_the_manifest(tmp_path):
    folder, _ = _make_map(tmp_path, truth=False)
    m = RadioMapFolder.open(folder)
    m.update_manifest({"stops": {str(i): {"true_position_cm": [i + 0.5, 49.0], "line": 0} for i in range(3)}})
    convert_folder(folder, tmp_path / "map.h5")
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        np.testing.assert_allclose(s.location(2).true_position_m, [[0.025, 0.49]] * 6)


def test_the_store_reads_with_plain_h5py_as_documented(tmp_path):
    folder, _ = _make_map(tmp_path, truth=False)
    convert_folder(folder, tmp_path / "map.h5", hash_sources=False)
    with h5py.File(tmp_path / "map.h5", "r") as f:
        assert f.attrs["schema"] == "opencsi.radiomap/1" and f.attrs["complete"] == 1
        assert f["amplitude"].dtype == np.dtype("<f4") and f["amplitude"].shape == (18, 4, 12)
        assert f["amplitude"].compression == "gzip"
        assert f["repaired"].dtype == np.uint8
        assert f["locations/id"][:].tolist() == [0, 1, 2]
        assert f["locations/count"][:].tolist() == [6, 6, 6]
        assert "true_position_m" not in f
        assert f["else/values"].attrs["fields"].startswith("TTI,NOISE_ESTIMATE_DBM")
        json.loads(f["locations/report"][0])


def test_a_torn_stop_is_repaired_and_reported_per_location(tmp_path):
    folder, csi = _make_map(tmp_path, tear=1)
    summary = convert_folder(folder, tmp_path / "map.h5", max_repair_fraction=0.1)  # 1 of 12 is 8 %
    assert summary.n_gap_bytes > 0 and summary.lossy_locations == [1]
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        rep = s.locations().report[1]
        assert rep["ce"]["n_gaps"] == 1 and rep["ce"]["first_gaps"] == [[88, 32]]  # record 2 lost 3 floats
        snap = s.location(1)
        assert snap.repaired.any()
        good = ~snap.repaired
        np.testing.assert_array_equal(snap.amplitude[good], np.abs(csi[1])[good])


def test_chunked_reads_cover_the_store_in_order(tmp_path):
    folder, csi = _make_map(tmp_path, n_loc=4)
    convert_folder(folder, tmp_path / "map.h5")
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        chunks = list(s.iter_chunks(5))
        assert [len(c) for c in chunks] == [5, 5, 5, 5, 4]
        amp = np.concatenate([c.amplitude for c in chunks])
        np.testing.assert_array_equal(amp, np.abs(np.concatenate([csi[i] for i in range(4)])))


def test_an_interrupted_conversion_leaves_no_file_that_looks_complete(tmp_path):
    folder, _ = _make_map(tmp_path)

    def boom(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        convert_folder(folder, tmp_path / "map.h5", progress=boom)
    assert not (tmp_path / "map.h5").exists()
    assert not list(tmp_path.glob(".map.h5*"))


def test_a_killed_writer_leaves_a_partial_file_that_the_reader_names(tmp_path):
    w = StoreWriter(tmp_path / "map.h5", n_subcarriers=3, provenance={})
    w.add_location(0, (0, 0), np.ones((2, 4, 3)), np.zeros((2, 4, 3)))
    w._f.flush()  # what SIGKILL leaves behind: data on disk, never renamed
    with pytest.raises(FormatError, match="interrupted"):
        RadioMapStore.open(tmp_path / "map.h5")
    w.abort()


def test_a_store_flagged_incomplete_or_of_another_schema_is_refused(tmp_path):
    folder, _ = _make_map(tmp_path)
    convert_folder(folder, tmp_path / "map.h5")
    with h5py.File(tmp_path / "map.h5", "a") as f:
        f.attrs["complete"] = 0
    with pytest.raises(FormatError, match="incomplete"):
        RadioMapStore.open(tmp_path / "map.h5")
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f["X"] = np.zeros(2)
        f["y"] = np.zeros(2)
    with pytest.raises(FormatError, match="import-release"):
        RadioMapStore.open(tmp_path / "x.h5")


def test_converting_an_empty_map_is_a_clear_error(tmp_path):
    RadioMapFolder.create(tmp_path / "map", {})
    with pytest.raises(FormatError, match="empty radio map"):
        convert_folder(tmp_path / "map", tmp_path / "map.h5")
    assert not (tmp_path / "map.h5").exists()


def test_a_map_whose_files_hold_no_record_is_a_clear_error(tmp_path):
    m = RadioMapFolder.create(tmp_path / "map", {})
    for k in ("ce", "else", "info"):
        (tmp_path / f"{k}.txt").write_bytes(bytes(4400))
    m.add_location(0, (0, 0), tmp_path / "ce.txt", tmp_path / "else.txt", tmp_path / "info.txt")
    with pytest.raises(FormatError, match="no ce file holds a single valid record"):
        convert_folder(tmp_path / "map", tmp_path / "map.h5")


def test_the_convert_command_prints_a_summary_and_strict_fails_on_loss(tmp_path, capsys):
    folder, _ = _make_map(tmp_path, tear=2)
    assert main(["convert", str(folder), "--out", str(tmp_path / "a.h5"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "18 snapshots of 3 locations" in out or "snapshots of 3 locations" in out
    assert "torn or unreadable" in out
    assert main(["convert", str(folder), "--out", str(tmp_path / "b.h5"), "--no-progress", "--strict"]) == 1


def test_the_convert_command_names_a_disagreeing_locations_json_without_a_traceback(tmp_path, capsys):
    folder, _ = _make_map(tmp_path)
    (folder / "ce" / "ce_1_raw.txt").unlink()
    assert main(["convert", str(folder), "--out", str(tmp_path / "a.h5"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "no ce/ file: ids 1" in err and "Traceback" not in err
