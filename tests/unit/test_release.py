"""The published OpenCSI data.h5 layout: import in chunks, checks, export, and round trips."""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd
import pytest

from opencsi.commands.cli import main
from opencsi.errors import FormatError
from opencsi.formats.convert import convert_folder
from opencsi.formats.features import read_features, write_features
from opencsi.formats.release import ReleaseReader, import_release, store_chunks, write_release
from opencsi.formats.store import RadioMapStore
from tests.unit.test_store import _make_map


def _release_file(path, n_fp=3, per_fp=4, seed=0, layout="interleaved", **breaks):
    """A data.h5 in the published layout: X = index 0..38, 8 float32, 2 int64 ids; y = x, y cm."""
    rng = np.random.default_rng(seed)
    n = n_fp * per_fp
    amp = rng.uniform(0.1, 2, size=(n, 39, 4)).astype(np.float32)
    ph = rng.normal(0, 1, size=(n, 39, 4)).astype(np.float32)
    vals = np.empty((n, 39, 8), np.float32)
    if layout == "interleaved":
        vals[..., 0::2], vals[..., 1::2] = amp, ph
    else:
        vals[..., :4], vals[..., 4:] = amp, ph
    fid = np.repeat(np.arange(n_fp), per_fp)
    sid = np.tile(np.arange(per_fp), n_fp)
    if "sid_gap" in breaks:
        sid[1] = 5
    X = pd.DataFrame(
        vals.reshape(n * 39, 8), columns=[f"v{i}" for i in range(8)], index=np.tile(np.arange(39), n)
    )
    X["FINGERPRINT_ID"] = np.repeat(fid, 39)
    X["SNAPSHOT_ID"] = np.repeat(sid, 39)
    if "id_moves" in breaks:
        X.iloc[5, 9] = 99
    pos = np.stack(
        [np.repeat(np.arange(n_fp) * 1.0, per_fp), np.repeat(np.arange(n_fp) % 2 * 50.0, per_fp)], 1
    )
    y = pd.DataFrame(pos, columns=["x", "y"])
    if "y_short" in breaks:
        y = y.iloc[:-1]
    if "x_cut" in breaks:
        X = X.iloc[:-3]
    if "fp_split" in breaks:
        order = np.concatenate(
            [np.arange(per_fp), np.arange(2 * per_fp, 3 * per_fp), np.arange(per_fp, 2 * per_fp)]
        )
        order = np.concatenate([order[:2], order[-2:], order[2:-2]])
        X = pd.concat([X.iloc[i * 39 : (i + 1) * 39] for i in order])
        y = y.iloc[order]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pd.HDFStore(path, "w") as st:
            st.put("X", X, format="table", track_times=False)
            st.put("y", y, format="table", track_times=False)
    return amp.transpose(0, 2, 1), ph.transpose(0, 2, 1), fid, sid, pos


@pytest.mark.parametrize("layout", ["interleaved", "blocked"])
def test_a_file_in_the_published_layout_imports_exactly_and_says_how_it_differs(tmp_path, layout):
    amp, ph, fid, sid, pos = _release_file(tmp_path / "data.h5", layout=layout)
    rep = import_release(tmp_path / "data.h5", tmp_path / "map.h5", chunk_snapshots=5)
    assert rep.layout == layout and rep.n_snapshots == 12 and rep.n_fingerprints == 3 and rep.n_points == 39
    assert not rep.problems
    assert any("X_rows: 468" in d for d in rep.differences)
    assert any("fingerprints: 3 (published: 3983)" in d for d in rep.differences)
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        assert s.stage == "preprocessed" and s.n_subcarriers == 39
        snap = s.read()
        np.testing.assert_array_equal(snap.amplitude, amp)
        np.testing.assert_array_equal(snap.phase, ph)
        np.testing.assert_array_equal(snap.location_id, fid)
        np.testing.assert_array_equal(snap.snapshot_id, sid)
        np.testing.assert_allclose(snap.position_m * 100, pos)
        assert (snap.tti == -1).all()
        assert s.provenance["layout"] == layout and len(s.provenance["source_sha256"]) == 64


def test_chunks_never_hold_more_than_the_chunk_size(tmp_path):
    _release_file(tmp_path / "data.h5", n_fp=4, per_fp=5)
    with ReleaseReader(tmp_path / "data.h5") as rd:
        sizes = [len(c) for c in rd.chunks(3)]
    assert sizes == [3] * 6 + [2]


@pytest.mark.parametrize(
    ("breaks", "match"),
    [
        ({"y_short": True}, "but /y has 11 rows"),
        ({"x_cut": True}, "not a multiple of 39"),
        ({"id_moves": True}, "change within snapshot 0"),
        ({"fp_split": True}, "appears again"),
    ],
)
def test_a_file_that_breaks_a_promise_of_the_layout_gets_an_error_that_says_which(tmp_path, breaks, match):
    _release_file(tmp_path / "data.h5", **breaks)
    with pytest.raises(FormatError, match=match):
        import_release(tmp_path / "data.h5", tmp_path / "map.h5", chunk_snapshots=5)
    assert not (tmp_path / "map.h5").exists()


def test_snapshot_ids_that_do_not_count_from_zero_are_reported(tmp_path):
    _release_file(tmp_path / "data.h5", sid_gap=True)
    rep = import_release(tmp_path / "data.h5", tmp_path / "map.h5")
    assert rep.problems == ["fingerprint 0: snapshot ids are not 0..3 (at position 1: 5)"]


def test_a_data_h5_with_other_keys_or_not_in_table_format_is_refused(tmp_path):
    with pd.HDFStore(tmp_path / "a.h5", "w") as st:
        st.put("features", pd.DataFrame({"a": [1.0]}), format="table", track_times=False)
    with pytest.raises(FormatError, match=r"keys \['features'\], expected 'X' and 'y'"):
        ReleaseReader(tmp_path / "a.h5")
    with pd.HDFStore(tmp_path / "b.h5", "w") as st:
        st.put("X", pd.DataFrame({"a": [1.0]}), format="fixed", track_times=False)
        st.put("y", pd.DataFrame({"a": [1.0]}), format="fixed", track_times=False)
    with pytest.raises(FormatError, match="not a pandas table"):
        ReleaseReader(tmp_path / "b.h5")
    (tmp_path / "c.h5").write_bytes(b"\0" * 1000)
    with pytest.raises(FormatError, match="not a readable HDF5 file"):
        ReleaseReader(tmp_path / "c.h5")


def test_an_x_table_with_the_wrong_columns_is_refused(tmp_path):
    X = pd.DataFrame(np.zeros((39, 5), np.float32), index=np.arange(39))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pd.HDFStore(tmp_path / "a.h5", "w") as st:
            st.put("X", X, format="table", track_times=False)
            st.put("y", pd.DataFrame({"x": [0.0], "y": [0.0]}), format="table", track_times=False)
    with pytest.raises(FormatError, match="5 float and 0 id column"):
        ReleaseReader(tmp_path / "a.h5")


def test_twin_files_to_store_to_release_layout_to_store_keep_csi_and_positions(tmp_path):
    folder, csi = _make_map(tmp_path, n_loc=3, n_sf=5, n_sc=20, truth=False)
    convert_folder(folder, tmp_path / "a.h5")
    n = write_release(tmp_path / "data.h5", store_chunks(tmp_path / "a.h5", 4))
    assert n == 15
    rep = import_release(tmp_path / "data.h5", tmp_path / "b.h5", chunk_snapshots=4)
    assert rep.n_points == 20 and not rep.problems
    with RadioMapStore.open(tmp_path / "a.h5") as a, RadioMapStore.open(tmp_path / "b.h5") as b:
        sa, sb = a.read(), b.read()
    np.testing.assert_array_equal(sb.amplitude, sa.amplitude)
    np.testing.assert_array_equal(sb.phase, sa.phase)
    np.testing.assert_array_equal(sb.amplitude, np.abs(np.concatenate([csi[i] for i in range(3)])))
    np.testing.assert_allclose(sb.position_m, sa.position_m, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sb.location_id, sa.location_id)


def test_features_export_to_the_39_point_release_and_import_back(tmp_path, capsys):
    rng = np.random.default_rng(1)
    f = rng.normal(size=(6, 2, 39, 4)).astype(np.float32)
    f[:, 0] = np.abs(f[:, 0])
    pos = np.repeat([[0.1, 0.5], [0.2, 0.5]], 3, axis=0)
    write_features(
        tmp_path / "features.h5", f, pos, np.repeat([0, 1], 3), np.tile(np.arange(3), 2), provenance={}
    )
    assert (
        main(
            [
                "export",
                str(tmp_path / "features.h5"),
                "--format",
                "release",
                "--out",
                str(tmp_path / "data.h5"),
            ]
        )
        == 0
    )
    assert "6 snapshots x 39 points" in capsys.readouterr().out
    assert (
        main(
            ["import-release", str(tmp_path / "data.h5"), "--out", str(tmp_path / "map.h5"), "--no-progress"]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "6 snapshots of 2 fingerprints" in out and "differs from the published" in out
    with RadioMapStore.open(tmp_path / "map.h5") as s:
        snap = s.read()
    np.testing.assert_array_equal(snap.amplitude, f[:, 0].transpose(0, 2, 1))
    np.testing.assert_array_equal(snap.phase, f[:, 1].transpose(0, 2, 1))
    got = read_features(tmp_path / "features.h5")
    np.testing.assert_allclose(snap.position_m, got.position_m, atol=1e-12)


def test_import_release_command_reports_a_wrong_file_without_a_traceback(tmp_path, capsys):
    with pd.HDFStore(tmp_path / "a.h5", "w") as st:
        st.put("other", pd.DataFrame({"a": [1.0]}), format="table", track_times=False)
    assert (
        main(["import-release", str(tmp_path / "a.h5"), "--out", str(tmp_path / "m.h5"), "--no-progress"])
        == 2
    )
    err = capsys.readouterr().err
    assert "expected 'X' and 'y'" in err and "Traceback" not in err
