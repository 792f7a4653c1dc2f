"""The statistics layer: units by split kind, the stratified cluster bootstrap, Wilcoxon on per-unit
differences, Holm's step-down, partial-order ranks, and the refusal to rank on too few units."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.core import stats


def _grid(n_lines=3, n_points=40, step_m=0.02, gap_m=0.5):
    x = np.tile(np.arange(n_points) * step_m, n_lines)
    y = np.repeat(np.arange(n_lines) * gap_m, n_points)
    return np.stack([x, y], 1)


def test_a_line_out_or_hole_split_is_one_unit_and_tiles_are_half_a_metre():
    pos = _grid()
    assert len(set(stats.units_for("line-out", pos, ["line-out-1"] * len(pos)))) == 1
    assert len(set(stats.units_for("holes", pos, ["hole-0"] * 60 + ["hole-1"] * 60))) == 2
    tiles = stats.units_for("random-tp", pos, ["random-tp-d0"] * len(pos))
    # 0.8 m lines: x in [0, 0.5) and [0.5, 0.8); three lines 0.5 m apart: three rows of tiles
    assert len(set(tiles)) == 6
    assert tiles[0] == tiles[24] != tiles[25]  # x = 0.48 m and x = 0.50 m fall in different tiles
    blocks = stats.units_for("buffer", pos, ["buffer-0.1m-d0"] * len(pos))
    assert len(set(blocks)) == 3
    with pytest.raises(stats.StatsError, match="unknown split kind"):
        stats.units_for("nope", pos, ["s"] * len(pos))


def test_the_same_unit_label_in_two_strata_is_two_units():
    d = stats.design(["a", "a", "b", "a"], ["d0", "d0", "d0", "d1"], kind="random-tp")
    assert d.n_units == 3 and d.n_strata == 2
    assert d.unit[0] == d.unit[1] != d.unit[3]


def test_the_weighted_median_is_the_median_of_the_repeated_sample():
    rng = np.random.default_rng(0)
    e = np.sort(rng.uniform(0, 1, 17))
    w = rng.integers(0, 4, size=(50, 17))
    w[:, 0] += 1
    got = stats._weighted_median(e, w)
    want = [np.median(np.repeat(e, row)) for row in w]
    np.testing.assert_allclose(got, want)


def test_clustered_errors_give_a_wider_interval_over_units_than_over_locations():
    rng = np.random.default_rng(1)
    unit = np.repeat(np.arange(8), 25)  # 8 lines of 25 locations; the line decides the error
    err = rng.uniform(0.1, 1.0, 8)[unit] + rng.normal(0, 0.005, unit.size)
    by_unit = stats.median_ci(err, stats.design(unit), seed=0)
    by_loc = stats.median_ci(err, stats.design(np.arange(unit.size)), seed=0)
    assert by_unit[1] - by_unit[0] > 3 * (by_loc[1] - by_loc[0])
    assert by_unit[0] <= np.median(err) <= by_unit[1]


def test_a_stratum_of_one_unit_is_drawn_in_every_resample():
    err = np.array([1.0, 1.0, 2.0, 3.0])
    d = stats.design(["u0", "u0", "u1", "u2"], ["s0", "s0", "s1", "s2"])
    assert stats.median_ci(err, d) == (1.5, 1.5)


def test_holm_steps_down_as_by_hand():
    np.testing.assert_allclose(stats.holm([0.01, 0.04, 0.03]), [0.03, 0.06, 0.06])
    np.testing.assert_allclose(stats.holm([0.5, float("nan")]), [1.0, 1.0])


def _cell(n_units, shift=0.3, seed=0):
    rng = np.random.default_rng(seed)
    unit = np.repeat(np.arange(n_units), 10)
    base = rng.uniform(0.5, 1.5, n_units)[unit] + rng.normal(0, 0.05, unit.size)
    errors = {
        "ref": base,
        "tie": base + rng.normal(0, 0.05, unit.size),
        "good": base - shift + rng.normal(0, 0.02, unit.size),
    }
    return errors, stats.design(unit, kind="random-tp")


def test_a_resolved_pair_ranks_and_an_unresolved_one_shares_a_rank():
    errors, d = _cell(12)
    out = stats.compare_all(errors, d, seed=0)
    assert out["rankable"] and out["too_few"] is None
    assert out["ranks"] == {"good": 1, "ref": 2, "tie": 2}
    pair = next(p for p in out["pairs"] if {p["a"], p["b"]} == {"ref", "tie"})
    assert not pair["resolved"] and pair["better"] is None
    good = next(p for p in out["pairs"] if {p["a"], p["b"]} == {"ref", "good"})
    assert good["resolved"] and good["better"] == "good" and good["p_holm"] < stats.ALPHA
    assert good["p_holm"] >= good["wilcoxon_p"] and good["n_units"] == 12


def test_fewer_units_than_the_minimum_rank_nothing_and_say_so():
    errors, d = _cell(stats.MIN_UNITS - 1, shift=1.0)
    out = stats.compare_all(errors, d)
    assert not out["rankable"] and set(out["ranks"].values()) == {None}
    assert "too few independent units to rank" in out["too_few"] and "5 50 cm x 50 cm tiles" in out["too_few"]
    assert not any(p["resolved"] for p in out["pairs"])


def test_six_units_all_one_way_reach_the_smallest_exact_p():
    assert stats.wilcoxon_p(-np.arange(1, 7.0)) == pytest.approx(2 / 2**6)
    assert stats.wilcoxon_p(np.zeros(6)) == 1.0


def test_a_seed_pass_needs_every_seed_unless_a_share_is_given():
    assert stats.pass_count([True, True, False]) == {"passed": 2, "runs": 3, "pass": False}
    assert stats.pass_count([True, True, False], required_share=0.6)["pass"]
    assert not stats.pass_count([])["pass"]


def test_the_stats_module_imports_nothing_of_the_project_but_its_errors():
    import ast
    from pathlib import Path

    tree = ast.parse(Path(stats.__file__).read_text())
    mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    mods |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert {m for m in mods if m.startswith("opencsi")} == {"opencsi.errors"}
    assert {m.split(".")[0] for m in mods} <= {
        "opencsi",
        "numpy",
        "scipy",
        "collections",
        "dataclasses",
        "typing",
        "__future__",
    }
