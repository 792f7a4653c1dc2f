"""Arguments have ranges: a numeric option outside its range is argparse's usage error (exit 2, one line
naming the option and what it expects), before any work; never a traceback or an empty run."""

from __future__ import annotations

import pytest

from .conftest import assert_clean_error, run_cli

BAD = [
    ("generate", ["--out", "g.h5"], "--seeds", "0"),
    ("generate", ["--out", "g.h5"], "--seeds", "-2"),
    ("generate", ["--out", "g.h5"], "--subframes", "0"),
    ("generate", ["--out", "g.h5"], "--chunk-locations", "0"),
    ("generate", ["--out", "g.h5"], "--workers", "0"),
    ("experiment", ["random-tp", "--features", "f.h5", "--out", "o"], "--workers", "-1"),
    ("experiment", ["random-tp", "--features", "f.h5", "--out", "o"], "--seeds", "0"),
    ("experiment", ["random-tp", "--features", "f.h5", "--out", "o"], "--epochs", "0"),
    ("experiment", ["random-tp", "--features", "f.h5", "--out", "o"], "--snapshots-per-location", "-3"),
    ("experiment", ["random-tp", "--features", "f.h5", "--out", "o"], "--lr", "nan"),
    ("experiment", ["random-tp", "--features", "f.h5", "--out", "o"], "--budget-s", "-1"),
    ("benchmark", ["--map", "m=f.h5", "--out", "o"], "--seeds", "0"),
    ("benchmark", ["--map", "m=f.h5", "--out", "o"], "--workers", "0"),
    ("convert", ["map", "--out", "m.h5"], "--max-repair-fraction", "-1"),
    ("convert", ["map", "--out", "m.h5"], "--max-repair-fraction", "2"),
    ("convert", ["map", "--out", "m.h5"], "--max-repair-fraction", "nan"),
    ("convert", ["map", "--out", "m.h5"], "--n-subcarriers", "0"),
    ("preprocess", ["s.h5", "--out", "f.h5"], "--keep-every", "0"),
    ("preprocess", ["s.h5", "--out", "f.h5"], "--third-offset", "3"),
    ("export", ["s.h5", "--format", "release", "--out", "r.h5"], "--chunk-snapshots", "0"),
    ("follow", ["--out", "o"], "--workers", "0"),
    ("follow", ["tune", "--out", "o", "--param", "kp=1:2"], "--trials", "0"),
]


@pytest.mark.parametrize(("command", "rest", "option", "value"), BAD, ids=lambda v: str(v))
def test_a_numeric_option_out_of_range_is_a_usage_error(tmp_path, command, rest, option, value):
    out = run_cli(command, *rest, option, value, cwd=tmp_path)
    assert_clean_error(out, f"argument {option}", "expected", value)
    assert list(tmp_path.iterdir()) == []
