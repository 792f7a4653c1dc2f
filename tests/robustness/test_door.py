"""No input hangs, tracebacks or passes silently: FIFOs and devices are refused at once, sizes and pixels
are bounded before anything is read or decoded, TOML nesting is bounded, a BOM is named; stored arrays of
the wrong dtype, a future schema, absurd or jumping positions, NaN in a release and duplicate locations
are refused naming the file; every error is one line, with no numpy warning."""

from __future__ import annotations

import json
import os
import struct
import zlib
from pathlib import Path

import h5py
import numpy as np
import pytest

from .conftest import assert_clean_error, run_cli

#: a refusal that must come at once: the CLI in a fresh process, bounded well below a hang
QUICK_S = 120


def _one_line(out) -> None:
    text = (out.stderr + out.stdout).strip()
    assert len(text.splitlines()) == 1, text
    assert "Warning" not in text, text


@pytest.fixture
def fifo(tmp_path) -> Path:
    p = tmp_path / "pipe"
    os.mkfifo(p)
    return p


def test_a_fifo_as_config_is_refused_at_once(fifo, tmp_path):
    out = run_cli("config", "check", fifo, cwd=tmp_path, timeout_s=QUICK_S)
    assert_clean_error(out, f"{fifo}: is a FIFO (named pipe), not a regular file")
    _one_line(out)


def test_dev_zero_as_config_is_refused_at_once(tmp_path):
    out = run_cli("config", "check", "/dev/zero", cwd=tmp_path, timeout_s=QUICK_S)
    assert_clean_error(out, "/dev/zero: is a character device, not a regular file")


def test_a_fifo_as_export_target_or_benchmark_map_is_refused_before_any_work(fifo, map_and_store, tmp_path):
    _, store = map_and_store
    out = run_cli("export", store, "--format", "release", "--out", fifo, timeout_s=QUICK_S)
    assert_clean_error(out, f"--out {fifo}: is a FIFO (named pipe)", "an output must be one")
    out = run_cli("benchmark", "--map", f"m={fifo}", "--out", tmp_path / "b", timeout_s=QUICK_S)
    assert_clean_error(out, f"{fifo}: is a FIFO (named pipe)")
    assert not (tmp_path / "b").exists()


def test_a_fifo_or_a_huge_sparse_file_as_ce_txt_stops_convert_naming_it(map_and_store, tmp_path):
    folder, _ = map_and_store
    ce = sorted((folder / "ce").iterdir())[0]
    ce.unlink()
    os.mkfifo(ce)
    out = run_cli("convert", folder, "--out", tmp_path / "a.h5", "--no-progress", timeout_s=QUICK_S)
    assert_clean_error(out, f"{ce}: is a FIFO (named pipe)")
    ce.unlink()
    with open(ce, "wb") as fh:  # 4 GiB of nothing: sparse, no disk used
        fh.truncate(4 << 30)
    out = run_cli("convert", folder, "--out", tmp_path / "b.h5", "--no-progress", timeout_s=QUICK_S)
    assert_clean_error(out, f"{ce}: 4.0 GiB, more than the 1.0 GiB a srsLTE recording can be")
    _one_line(out)
    assert not (tmp_path / "a.h5").exists() and not (tmp_path / "b.h5").exists()


def _png_header(width: int, height: int) -> bytes:
    """A PNG of one colour claiming ``width`` x ``height`` pixels (its header; the data is cut short)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))


@pytest.mark.parametrize("side", [30000, 9000])
def test_a_floor_image_of_too_many_pixels_is_refused_from_its_header(tmp_path, side):
    from opencsi.errors import ConfigError
    from opencsi.floors.painted import read_reflectance

    p = tmp_path / "floor.png"
    p.write_bytes(_png_header(side, side))
    with pytest.raises(ConfigError, match="floor image") as err:
        read_reflectance(p)
    assert str(p) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("a = " + "[" * 200 + "]" * 200 + "\n", "nested 200 deep, more than the 32"),
        ("\ufeffbackend = 'sim'\n", "starts with a UTF-8 byte-order mark (bytes EF BB BF at offset 0)"),
    ],
    ids=["deep", "bom"],
)
def test_a_deep_or_bom_config_is_one_line_naming_it(tmp_path, text, needle):
    (tmp_path / "c.toml").write_text(text, encoding="utf-8")
    out = run_cli("config", "check", "c.toml", cwd=tmp_path, timeout_s=QUICK_S)
    assert_clean_error(out, "c.toml", needle)
    _one_line(out)


def _features_variant(src: Path, dst: Path, how: str) -> Path:
    import shutil

    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        if how == "int16":
            a = f["features"][()]
            del f["features"]
            f["features"] = a.astype(np.int16)
        elif how == "future":
            f.attrs["schema"] = "opencsi.features/9"
        elif how == "huge":
            f["position_m"][3] = [1e308, 0.0]
        elif how == "jump":
            f["position_m"][1] = f["position_m"][1] + [0.5, 0.0]
    return dst


@pytest.mark.parametrize(
    ("how", "needle"),
    [
        ("int16", "/features is stored as int16, expected floating point values"),
        ("future", "schema 'opencsi.features/9'; this version of opencsi reads 'opencsi.features/1'"),
        ("huge", "/position_m row 3 is [1e+308, 0.0] m, beyond +-1000 m"),
        ("jump", "location 0 has rows at"),
    ],
)
def test_a_stored_features_file_that_cannot_be_right_is_refused(features_file, tmp_path, how, needle):
    from opencsi.errors import FormatError
    from opencsi.localization.data import load_features

    bad = _features_variant(features_file, tmp_path / f"{how}.h5", how)
    with pytest.raises(FormatError) as err:
        load_features(bad)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_features_file_with_absurd_positions_is_one_line_without_numpy_warnings(features_file, tmp_path):
    bad = _features_variant(features_file, tmp_path / "huge.h5", "huge")
    out = run_cli("experiment", "line-out", "--features", bad, "--out", tmp_path / "e", timeout_s=QUICK_S)
    assert_clean_error(out, "/position_m row 3")
    _one_line(out)


def test_a_release_holding_nan_is_not_imported(tmp_path):
    import pandas as pd

    from tests.unit.test_release import _release_file

    data = tmp_path / "data.h5"
    _release_file(data)

    with pd.HDFStore(data, "r") as st:
        X, y = st["X"], st["y"]
    X.iloc[40, 2] = np.nan  # snapshot 1
    with pd.HDFStore(data, "w") as st:
        st.put("X", X, format="table", track_times=False)
        st.put("y", y, format="table", track_times=False)
    out = run_cli("import-release", data, "--out", tmp_path / "s.h5", timeout_s=QUICK_S)
    assert_clean_error(out, "snapshot 1 (/X rows 39..77, /y row 1)", "NaN, inf or beyond")
    assert not (tmp_path / "s.h5").exists()


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (
            lambda t: t.replace('"1": [1.0, 50.0]', '"1": [0.0, 50.0]'),
            "two location ids at one position: 0 and 1",
        ),
        (lambda t: t.replace('"1": [1.0, 50.0]', '"1": [1e300, 50.0]'), "within 100000 cm"),
        (lambda t: t.replace("{", '{"2": [9.0, 9.0], ', 1), "location id(s) listed twice: 2"),
    ],
    ids=["same-position", "absurd", "listed-twice"],
)
def test_convert_refuses_duplicate_or_absurd_locations(map_and_store, tmp_path, edit, needle):
    folder, _ = map_and_store
    locs = folder / "locations.json"
    text = json.dumps(json.loads(locs.read_text()))
    locs.write_text(edit(text))
    out = run_cli("convert", folder, "--out", tmp_path / "x.h5", "--no-progress", timeout_s=QUICK_S)
    assert_clean_error(out, "locations.json", needle)
    assert not (tmp_path / "x.h5").exists()


def test_a_store_replaced_under_a_benchmark_folder_is_preprocessed_again(tmp_path, caplog):
    from opencsi.experiments.benchmark import features_for_map
    from opencsi.formats.convert import convert_folder
    from opencsi.localization.data import load_features
    from tests.unit.test_store import _make_map

    stores = []
    for seed in (0, 5):  # two maps of the pilots' 400 subcarriers, as the paper's pipeline needs
        (tmp_path / f"m{seed}").mkdir()
        folder, _ = _make_map(tmp_path / f"m{seed}", n_sf=2, n_sc=400, seed=seed)
        stores.append(tmp_path / f"s{seed}.h5")
        convert_folder(folder, stores[-1])
    store = tmp_path / "store.h5"
    os.replace(stores[0], store)
    out = tmp_path / "bench"
    first = load_features(features_for_map("m", store, out)).sha256
    assert load_features(features_for_map("m", store, out)).sha256 == first  # cached while unchanged
    os.replace(stores[1], store)
    again = load_features(features_for_map("m", store, out)).sha256
    assert again != first
    assert "made from another version of" in caplog.text
