"""The localizer seam: every built-in passes check_localizer, a plugin in a file outside the project runs,
and a method that breaks the contract fails naming itself."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from opencsi.experiments import ALL_METHODS, LITERATURE_METHODS
from opencsi.localization.seam import (
    LocalizerError,
    Snapshots,
    choose_methods,
    parse_param,
    run_localizer,
)
from opencsi.parts.plugins import PluginError
from opencsi.registry import make_localizer
from opencsi.testing import ContractError, check_localizer


@pytest.mark.parametrize("name", ALL_METHODS)
def test_every_built_in_method_passes_the_localizer_contract(name):
    got = check_localizer(name)
    assert np.isfinite(got["median_error_m"])


def test_the_method_lists_come_from_the_localizer_declaration():
    from opencsi.parts.kinds import TABLES

    assert ALL_METHODS == tuple(TABLES["localizer"].builtins)
    assert set(LITERATURE_METHODS) <= set(ALL_METHODS)
    assert {"paper-cnn", "knn", "gated-knn", "knn-cnn", "inv-cnn"} <= set(ALL_METHODS)


PLUGIN = """
import numpy as np

class Nearest:
    deterministic = True

    def __init__(self, scale=1.0):
        self.scale = scale

    def fit(self, train, validation):
        self.x = train.features[:, 0].reshape(len(train), -1)
        self.p = train.position_m
        return self

    def predict(self, features):
        q = features.features[:, 0].reshape(len(features), -1)
        d = ((q[:, None, :] - self.x[None]) ** 2).sum(-1)
        return self.p[d.argmin(1)] * self.scale

class WrongShape(Nearest):
    def predict(self, features):
        return np.zeros((len(features), 3))

class Nan(Nearest):
    def predict(self, features):
        out = super().predict(features)
        out[1, 0] = np.nan
        return out

class Slow(Nearest):
    def fit(self, train, validation):
        import time
        time.sleep(5)

class PeeksAtPositions(Nearest):
    def predict(self, features):
        return features.position_m
"""


@pytest.fixture
def plugin_file(tmp_path):
    p = tmp_path / "elsewhere" / "my_localizer.py"
    p.parent.mkdir()
    p.write_text(textwrap.dedent(PLUGIN))
    return p


def test_a_localizer_in_a_file_outside_the_project_passes_the_contract(plugin_file):
    got = check_localizer(f"{plugin_file}:Nearest")
    assert got["median_error_m"] < 0.1


@pytest.mark.parametrize(
    ("cls", "message"),
    [
        ("WrongShape", r"'bad': predict returned shape \(\d+, 3\), expected \(\d+, 2\)"),
        ("Nan", r"'bad': predict returned 1 of \d+ rows with NaN or inf \(first at row 1\)"),
        ("Slow", r"'bad': over its time budget of 0.5 s \(stopped in fit"),
        ("PeeksAtPositions", r"'bad': predict returned NoneType|'bad': predict returned shape \(\)"),
    ],
)
def test_a_method_that_breaks_the_contract_is_an_error_naming_it(plugin_file, cls, message):
    from opencsi.localization.synthetic import synthetic_feature_set

    fs = synthetic_feature_set(n_lines=2, n_points=20, snapshots=2, seed=1)
    rows = np.arange(len(fs))
    tr, va, te = Snapshots.of(fs, rows[:60]), Snapshots.of(fs, rows[60:70]), Snapshots.of(fs, rows[70:])
    loc = make_localizer(f"{plugin_file}:{cls}", name="bad")
    with pytest.raises(LocalizerError, match=message):
        run_localizer(loc, "bad", tr, va, te, budget_s=0.5)
    with pytest.raises(ContractError, match="bad"):
        check_localizer(f"{plugin_file}:{cls}", name="bad", budget_s=0.5)


def test_parameters_are_checked_against_the_constructor_and_a_wrong_key_is_named(plugin_file):
    spec = f"{plugin_file}:Nearest"
    (c,) = choose_methods([f"mine={spec}"], ["mine.scale=2.0"])
    assert c.name == "mine" and c.params == {"scale": 2.0}
    with pytest.raises(PluginError, match=r"localizer\.mine\.scal: not a parameter .*did you mean 'scale'"):
        choose_methods([f"mine={spec}"], ["mine.scal=2"])
    with pytest.raises(PluginError, match=r"localizer\.knn\.k_candidate: not a parameter"):
        choose_methods(["knn"], ["knn.k_candidate=[1]"])
    with pytest.raises(PluginError, match="no method named 'gp'"):
        choose_methods(["knn"], ["gp.max_rps=10"])
    with pytest.raises(PluginError, match="unknown name .*did you mean 'paper-cnn'"):
        choose_methods(["paper-cn"])


def test_model_params_parse_as_toml_values():
    assert parse_param("knn.k_candidates=[1, 3]") == ("knn", "k_candidates", [1, 3])
    assert parse_param("paper-cnn.lr=1e-3") == ("paper-cnn", "lr", 1e-3)
    assert parse_param("confi.window=7") == ("confi", "window", 7)
    assert parse_param("wknn.metrics=cosine") == ("wknn", "metrics", "cosine")
    with pytest.raises(PluginError, match="NAME.key=value"):
        parse_param("lr=3")


def test_localizer_tables_name_a_spec_and_its_parameters(tmp_path, plugin_file):
    cfg = tmp_path / "elsewhere" / "bench.toml"
    cfg.write_text(
        '[localizer.mine]\nkind = "my_localizer.py:Nearest"\nscale = 1.5\n[localizer.knn]\n'
        "k_candidates = [1, 3]\n"
    )
    got = {c.name: c for c in choose_methods(["mine", "knn"], config=cfg)}
    assert got["mine"].spec == f"{plugin_file.resolve()}:Nearest" and got["mine"].params == {"scale": 1.5}
    assert got["knn"].params == {"k_candidates": [1, 3]}


def test_literature_methods_beat_the_centroid_between_training_points():
    from opencsi.experiments.splits import random_tp
    from opencsi.localization.synthetic import synthetic_feature_set

    fs = synthetic_feature_set(n_lines=3, n_points=60, step_m=0.02, snapshots=4, seed=4)
    sp = random_tp(fs.locations(), 0)
    tr, va, te = (Snapshots.of(fs, r) for r in sp.rows(fs.location_id))
    errs = {}
    for m in ("centroid", "horus", "wknn", "gp", "deepfi"):
        out = run_localizer(make_localizer(m), m, tr, va, te)
        errs[m] = float(np.median(np.linalg.norm(out.pred_m - te.position_m, axis=1)))
    for m in ("horus", "wknn", "gp", "deepfi"):
        assert errs[m] < 0.5 * errs["centroid"], errs


def test_confi_windows_stack_consecutive_snapshots_of_one_stop():
    from opencsi.localization.literature import consecutive_windows

    loc = np.array([5, 5, 5, 2, 2])
    snap = np.array([2, 0, 1, 1, 0])
    w = consecutive_windows(loc, snap, 3)
    assert w[1].tolist() == [1, 2, 0]  # snapshot 0 of location 5, then 1, then 2
    assert w[0].tolist() == [0, 1, 2]  # snapshot 2 wraps round to 0 and 1
    assert w[4].tolist() == [4, 3, 4]  # location 2 has two snapshots


def test_the_localizer_example_of_the_extending_page_passes_its_checker(tmp_path, monkeypatch):
    from tests.unit.test_extending_docs import doc_files

    files = doc_files()
    (tmp_path / "nearest.py").write_text(files["nearest.py"])
    monkeypatch.chdir(tmp_path)
    assert "check_localizer" in files["check_nearest.py"]
    got = check_localizer("nearest.py:NearestFingerprint")
    assert got["median_error_m"] < 0.1
