"""A user's plug-in that exits, crashes or hangs is reported as that plug-in's failure, with its spec; the
run's other results are kept. Every plug-in's answer is checked at the seam, one line naming it.

The plug-ins here really do it: ``sys.exit``, ``os._exit``, a read of address 0 (SIGSEGV), a fit that
swallows the budget's alarm and loops. Times are bounded by ``--budget-s`` (a hang is stopped at the
budget plus its grace, :func:`opencsi.core.sandbox.grace_s`), never measured.
"""

from __future__ import annotations

import json

import pytest

from opencsi.core.sandbox import grace_s

from .conftest import assert_clean_error, run_cli

LOCALIZERS = '''
import ctypes, os, sys, time

import numpy as np


class Base:
    def fit(self, train, validation):
        self.c = np.asarray(train.position_m).mean(axis=0)

    def predict(self, query):
        return np.tile(self.c, (len(query), 1))


class Exit0(Base):
    def fit(self, train, validation):
        sys.exit(0)


class Exit3(Base):
    def fit(self, train, validation):
        sys.exit(3)


class OsExit(Base):
    def fit(self, train, validation):
        os._exit(0)


class Segv(Base):
    def fit(self, train, validation):
        ctypes.string_at(0)


class Stubborn(Base):
    """Never returns: swallows the budget's alarm (a BaseException) and goes on."""

    def fit(self, train, validation):
        while True:
            try:
                time.sleep(0.2)
            except BaseException:
                pass
'''

SPLITS = """
import ctypes, os, sys, time

import numpy as np

from opencsi.experiments.splits import Split
from opencsi.parts.split import SplitProtocol


def _split(locs, train, test, name="half"):
    return Split("mine", name, "all", 0, {}, train, np.zeros(0, np.int64), test)


class Good(SplitProtocol):
    def splits(self, locs, scale, sha=""):
        n = len(locs.ids) // 2
        return [_split(locs, locs.ids[:n], locs.ids[n:])]


class Exit(Good):
    def splits(self, locs, scale, sha=""):
        sys.exit(0)


class OsExit(Good):
    def splits(self, locs, scale, sha=""):
        os._exit(4)


class Segv(Good):
    def splits(self, locs, scale, sha=""):
        ctypes.string_at(0)


class Hang(Good):
    def splits(self, locs, scale, sha=""):
        while True:
            try:
                time.sleep(0.2)
            except BaseException:
                pass


class Nothing(Good):
    def splits(self, locs, scale, sha=""):
        return None


class Raises(Good):
    def splits(self, locs, scale, sha=""):
        raise RuntimeError("no map for me")


class Overlap(Good):
    def splits(self, locs, scale, sha=""):
        return [_split(locs, locs.ids, locs.ids[:3])]


class FloatIds(Good):
    def splits(self, locs, scale, sha=""):
        n = len(locs.ids) // 2
        return [_split(locs, locs.ids[:n] + 0.5, locs.ids[n:])]


class Foreign(Good):
    def splits(self, locs, scale, sha=""):
        n = len(locs.ids) // 2
        return [_split(locs, locs.ids[:n], locs.ids[n:] + 100000)]


class EmptyTest(Good):
    def splits(self, locs, scale, sha=""):
        return [_split(locs, locs.ids, locs.ids[:0])]
"""

CHANNELS = """
import numpy as np

from opencsi.twin.channel.model import ImageSourceModel


class NaNs(ImageSourceModel):
    def frequency_response(self, positions_m, f_offset_hz, times_s=None):
        h = super().frequency_response(positions_m, f_offset_hz, times_s)
        h[:, 1, 3] = np.nan
        return h


class Real(ImageSourceModel):
    def frequency_response(self, positions_m, f_offset_hz, times_s=None):
        return np.abs(super().frequency_response(positions_m, f_offset_hz, times_s))


class Exits(ImageSourceModel):
    def frequency_response(self, positions_m, f_offset_hz, times_s=None):
        raise SystemExit(0)


class Segv(ImageSourceModel):
    def frequency_response(self, positions_m, f_offset_hz, times_s=None):
        import ctypes

        ctypes.string_at(0)
"""


@pytest.mark.slow  # several seconds: `make test` runs it, test-fast does not
def test_localizer_plugins_that_exit_crash_or_hang_fail_alone_and_the_board_keeps_the_rest(
    tmp_path, features_file
):
    (tmp_path / "plug.py").write_text(LOCALIZERS)
    models = ["knn", "e3=plug.py:Exit3", "osx=plug.py:OsExit", "seg=plug.py:Segv"]
    models.append("hang=plug.py:Stubborn")
    args = [a for m in models for a in ("--model", m)]
    budget_s = 1.0
    out = run_cli(
        "benchmark", "--map", f"m={features_file}", "--split", "line-out", *args,
        "--budget-s", str(budget_s), "--workers", "1", "--out", "b", "--no-plots", cwd=tmp_path,
    )  # fmt: skip
    assert_clean_error(out, "4 of 6 tasks failed (e3, hang, osx, seg)", "the leaderboard in b is from")
    board = json.loads((tmp_path / "b" / "leaderboard.json").read_text())
    errors = {f["method"]: f["error"] for f in board["run"]["tasks_failed"]}
    spec = str(tmp_path / "plug.py")
    assert errors["e3"] == f"localizer plug-in 'e3' ({spec}:Exit3): called sys.exit(3); " + (
        "a plug-in must return or raise, not exit"
    )
    assert f"({spec}:OsExit): ended its process (os._exit(0)) without an answer" in errors["osx"]
    assert f"({spec}:Segv): crashed: killed by SIGSEGV" in errors["seg"]
    limit_s = budget_s + grace_s(budget_s)
    assert f"({spec}:Stubborn): gave no answer within its time limit of {limit_s:g} s" in errors["hang"]
    kept = sorted(p.name.split("__")[1] for p in (tmp_path / "b" / "results" / "m").glob("*.json"))
    assert kept == ["centroid", "knn"]


@pytest.fixture(scope="module")
def split_plugins(tmp_path_factory):
    d = tmp_path_factory.mktemp("splits")
    (d / "sp.py").write_text(SPLITS)
    from opencsi.localization.synthetic import synthetic_feature_set

    return d / "sp.py", synthetic_feature_set(4, 20, 0.05, snapshots=1, seed=0).locations()


SPLIT_CASES = [
    ("Exit", "called sys.exit(0)"),
    ("OsExit", "ended its process (os._exit(4)) without an answer"),
    ("Segv", "crashed: killed by SIGSEGV"),
    ("Hang", "gave no answer within its time limit of"),
    ("Nothing", "splits() returned NoneType, not a list of Split"),
    ("Raises", "splits() raised RuntimeError: no map for me"),
    ("Overlap", "train, validation and test share locations"),
    ("FloatIds", "train holds float64 values that are not location ids"),
    ("Foreign", "test holds 40 id(s) that are not locations of the map, e.g. 100040"),
    ("EmptyTest", "has an empty test set"),
]


@pytest.mark.parametrize(("cls", "needle"), SPLIT_CASES, ids=[c for c, _ in SPLIT_CASES])
def test_a_split_plugin_that_misbehaves_is_one_error_naming_it(split_plugins, cls, needle):
    from opencsi.experiments.isolation import SplitPluginError
    from opencsi.experiments.runner import SCALES, plan_splits

    path, locs = split_plugins
    with pytest.raises(SplitPluginError) as err:
        plan_splits(f"{path}:{cls}", locs, SCALES["smoke"], budget_s=0.5)
    text = str(err.value)
    assert text.startswith(f"split plug-in '{cls}' ({path}:{cls}): "), text
    assert needle in text and "\n" not in text, text


def test_a_good_split_plugin_runs_in_its_worker_and_plans(split_plugins):
    from opencsi.experiments.runner import SCALES, plan_splits

    path, locs = split_plugins
    (planned,) = plan_splits(f"{path}:Good", locs, SCALES["smoke"])
    assert planned.split.train.size == 40 and planned.split.test.size == 40


def test_an_experiment_on_a_split_plugin_that_exits_says_so_in_one_line(tmp_path, features_file):
    (tmp_path / "sp.py").write_text(SPLITS)
    out = run_cli("experiment", "sp.py:Exit", "--features", features_file, "--out", "e", cwd=tmp_path)
    assert_clean_error(out, "split plug-in 'Exit'", "called sys.exit(0)")
    assert len((out.stderr + out.stdout).strip().splitlines()) == 1, out.stderr


@pytest.mark.parametrize(
    ("cls", "needle"),
    [
        ("NaNs", "returned 1 NaN or inf value(s), first at [L, port, K] = [0, 1, 3]"),
        ("Real", "returned float32 values, not complex"),
        ("Exits", "frequency_response called sys.exit(0)"),
        ("Segv", "crashed: killed by SIGSEGV"),
    ],
)
def test_a_channel_model_answering_no_channel_writes_no_store(tmp_path, cls, needle):
    (tmp_path / "ch.py").write_text(CHANNELS)
    (tmp_path / "c.toml").write_text(f'[channel]\nmodel = "ch.py:{cls}"\n')
    out = run_cli("generate", "--config", "c.toml", "--out", "g.h5", "--subframes", "1", cwd=tmp_path)
    named = f"channel plug-in 'ch.py:{cls}'" if cls == "Segv" else f"channel model {tmp_path / 'ch.py'}:{cls}"
    assert_clean_error(out, named, needle)
    assert not (tmp_path / "g.h5").exists()


def test_a_follower_plugin_that_calls_sys_exit_is_one_error_naming_its_file(tmp_path):
    (tmp_path / "fol.py").write_text(
        "import sys\n\n\nclass Exit:\n    def reset(self, calibration):\n        pass\n\n"
        "    def step(self, reading):\n        sys.exit(0)\n"
    )
    out = run_cli(
        "follow", "--floor", "small", "--follower", "fol.py:Exit", "--out", "fo", "--no-progress",
        "--no-report", cwd=tmp_path,
    )  # fmt: skip
    assert_clean_error(out, f"a part called sys.exit(0) in {tmp_path / 'fol.py'}:9 (step)")
