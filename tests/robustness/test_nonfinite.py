"""Numbers are checked at the door: NaN or inf in a features file's features or positions, or in a
store's positions, is an error naming the file, the dataset and the first row when it is loaded; never a
method reported as "did not learn" or blamed for NaN predictions."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from opencsi.errors import FormatError
from opencsi.formats._io import first_nonfinite_row
from opencsi.formats.features import iter_features, read_features
from opencsi.formats.store import RadioMapStore
from opencsi.localization.data import load_features, save_features
from opencsi.localization.synthetic import synthetic_feature_set

from .conftest import assert_clean_error, run_cli


def _poisoned(tmp_path, dataset: str, rows: tuple[int, ...], value: float = np.nan):
    fs = synthetic_feature_set(4, 40, 0.025, snapshots=4, seed=1)  # 640 rows
    path = save_features(tmp_path / "f.h5", fs)
    with h5py.File(path, "r+") as f:
        a = f[dataset][...]
        for r in rows:
            a[r].flat[0] = value
        f[dataset][...] = a
    return path


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_a_features_file_with_nan_or_inf_features_names_file_dataset_and_first_row(tmp_path, value):
    path = _poisoned(tmp_path, "features", (613, 77), value)
    with pytest.raises(FormatError, match=r"f\.h5: /features holds NaN or inf at row 77 \(2 of 640"):
        load_features(path)


def test_nan_positions_are_named_as_the_file_s_fault_not_the_method_s(tmp_path):
    path = _poisoned(tmp_path, "position_m", (5,))
    with pytest.raises(FormatError, match="/position_m holds NaN or inf at row 5"):
        read_features(path)


def test_a_chunked_read_names_the_row_in_the_file_not_in_the_chunk(tmp_path):
    path = _poisoned(tmp_path, "features", (300,))
    with pytest.raises(FormatError, match="at row 300"):
        for _ in iter_features(path, chunk_rows=128):
            pass


def test_experiment_on_a_features_file_with_nan_exits_2_naming_it(tmp_path):
    path = _poisoned(tmp_path, "features", (613, 100))
    out = run_cli("experiment", "random-tp", "--features", path, "--out", tmp_path / "o", "--scale", "smoke",
                  "--model", "knn")  # fmt: skip
    assert_clean_error(out, "f.h5", "/features", "row 100")


def test_a_store_with_a_nan_position_is_named_when_read(map_and_store):
    _, store = map_and_store
    with h5py.File(store, "r+") as f:
        p = f["position_m"][...]
        p[4, 1] = np.nan
        f["position_m"][...] = p
    with RadioMapStore.open(store) as s:
        with pytest.raises(FormatError, match="/position_m holds NaN or inf at row 4"):
            s.read()
    with h5py.File(store, "r+") as f:
        f["locations/position_m"][0, 0] = np.inf
    with pytest.raises(FormatError, match="/locations/position_m holds NaN or inf at row 0"):
        RadioMapStore.open(store)


def test_finite_values_whose_sum_overflows_are_not_taken_for_inf():
    a = np.full((4, 3), 3e38, np.float32)
    assert first_nonfinite_row(a) is None
    a[2, 1] = np.nan
    assert first_nonfinite_row(a) == 2


def test_huge_finite_features_pass_the_quick_plane_test_to_the_exact_check(tmp_path):
    path = _poisoned(tmp_path, "features", (10, 11), 3.0e38)
    assert read_features(path).features[10].flat[0] == np.float32(3.0e38)
