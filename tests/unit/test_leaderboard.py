"""Leaderboard statistics: pooled over seeds per test location, paired against the paper CNN, ranks, and
the warning where intervals overlap."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.experiments.benchmark import parse_split
from opencsi.experiments.leaderboard import build_leaderboard, compare, write_markdown


def _result(method, seed, errors, split="random-tp-d0", map_name="room", bench="random-tp"):
    return {
        "map": map_name,
        "benchmark_split": bench,
        "split": split,
        "method": method,
        "seed": seed,
        "test": {"location_id": list(range(len(errors))), "error_m": list(errors)},
        "fit_s": 1.0,
        "predict_s": 0.1,
    }


def _board(rng_seed=0, shift=0.0):
    rng = np.random.default_rng(rng_seed)
    base = rng.uniform(0.5, 1.5, 40)
    res = []
    for seed in (0, 1):
        res.append(_result("paper-cnn", seed, base + rng.normal(0, 0.01, 40)))
        res.append(_result("good", seed, base * 0.5 + shift))  # far better, the same locations
        res.append(_result("tie", seed, base + rng.normal(0, 0.01, 40)))  # indistinguishable
    return build_leaderboard(res, {"splits": ["random-tp"]}, order=["paper-cnn", "good", "tie"])


def test_locations_are_pooled_over_seeds_and_ranked_with_paired_deltas():
    board = _board()
    cell = board["maps"]["room"]["splits"]["random-tp"]
    good = cell["methods"]["good"]
    assert good["n_locations"] == 40 and good["n_seeds"] == 2 and good["n_runs"] == 2
    assert good["rank"] == 1 and board["overall"]["good"]["wins"] == 1
    assert good["delta_vs_paper_cnn_m"] < 0 and good["delta_ci_m"][1] < 0  # resolved improvement
    lo, hi = cell["methods"]["tie"]["delta_ci_m"]
    assert lo < 0 < hi or abs(cell["methods"]["tie"]["delta_vs_paper_cnn_m"]) < 0.02
    assert ["good", "paper-cnn"] not in cell["overlaps"]
    tie_pair = sorted(p for p in cell["overlaps"] if set(p) == {"paper-cnn", "tie"})
    assert tie_pair, cell["overlaps"]
    md = write_markdown(board | {"run": {"scale": "t", "splits": ["random-tp"]}})
    assert "Rests on 40 test locations" in md and "2 seed(s)" in md and "order is not resolved" in md


def test_compare_marks_a_change_the_intervals_resolve():
    a, b = _board(), _board(shift=0.5)
    text = compare(a, b)
    row = next(ln for ln in text.splitlines() if "| good |" in ln)
    assert row.split("|")[7].strip() == "yes"
    row = next(ln for ln in text.splitlines() if "| tie |" in ln)
    assert row.split("|")[7].strip() == "no"


def test_splits_parse_with_distances_in_cm():
    assert parse_split("spacing:50").protocol.spacings_m == pytest.approx((0.5,))
    assert parse_split("buffer:20").label == "buffer:20"
    assert parse_split("holes").experiment == "holes"
    from opencsi.errors import ConfigError

    for bad, why in (
        ("spacing", "needs a distance in cm"),
        ("holes:3", "takes no value"),
        ("nope", "unknown name"),
        ("spacing:-1", "must be positive"),
        ("spacing:x", "needs a distance in cm"),
    ):
        with pytest.raises(ConfigError, match=why):
            parse_split(bad)
