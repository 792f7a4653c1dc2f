"""The statistics layer: units from the data's correlation, the hierarchical bootstrap, the permutation
test of the same difference of medians, Holm, the unit and seed gates, three outcomes, the sensitivity
check, one stream per row, and the digits an interval may print."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from opencsi.core import stats

#: fewer resamples than a board's (the tests check decisions, not the last digit of an endpoint)
FAST = {"n_boot": 400, "n_perm": 1999}


def _grid(n_lines=3, n_points=40, step_m=0.02, gap_m=0.5):
    x = np.tile(np.arange(n_points) * step_m, n_lines)
    y = np.repeat(np.arange(n_lines) * gap_m, n_points)
    return np.stack([x, y], 1)


def _room(n=200, seed=0):
    """``n`` test locations on 10 lines 0.3 m apart, x uniform over 3 m (the paper's layout's shape)."""
    rng = np.random.default_rng(seed)
    return np.stack([rng.uniform(0, 3, n), rng.integers(0, 10, n) * 0.3], 1)


def test_a_region_split_is_its_own_unit_and_blocks_follow_the_block_given():
    pos = _grid()
    assert len(set(stats.units_for("line-out", pos, ["line-out-1"] * len(pos)))) == 1
    assert len(set(stats.units_for("holes", pos, ["hole-0"] * 60 + ["hole-1"] * 60))) == 2
    tiles = stats.units_for("random-tp", pos, ["random-tp-d0"] * len(pos))
    # 0.8 m lines: x in [0, 0.5) and [0.5, 0.8); three lines 0.5 m apart: three rows of tiles
    assert len(set(tiles)) == 6
    assert tiles[0] == tiles[24] != tiles[25]  # x = 0.48 m and x = 0.50 m fall in different tiles
    assert len(set(stats.units_for("random-tp", pos, ["s"] * len(pos), stats.Block("tile", 1.0)))) == 2
    assert len(set(stats.units_for("random-tp", pos, ["s"] * len(pos), stats.Block("line")))) == 3
    assert len(set(stats.units_for("random-tp", pos, ["s"] * len(pos), stats.Block("line-half")))) == 6
    assert len(set(stats.units_for("random-tp", pos, ["s"] * len(pos), stats.Block("line-pair")))) == 2
    assert len(set(stats.units_for("buffer", pos, ["buffer-0.1m-d0"] * len(pos)))) == 3


def test_the_same_unit_label_in_two_strata_is_two_units():
    d = stats.design(["a", "a", "b", "a"], ["d0", "d0", "d0", "d1"], kind="random-tp")
    assert d.n_units == 3 and d.n_strata == 2
    assert d.unit[0] == d.unit[1] != d.unit[3]


def test_the_weighted_median_is_the_median_of_the_repeated_sample():
    rng = np.random.default_rng(0)
    e = rng.uniform(0, 1, 17)
    w = rng.integers(0, 4, size=(50, 17))
    w[:, 0] += 1
    want = [np.median(np.repeat(e, row)) for row in w]
    np.testing.assert_allclose(stats.weighted_median(e, w), want)
    e2 = rng.uniform(0, 1, (50, 17))  # one value set per resample (seeds resampled)
    np.testing.assert_allclose(
        stats.weighted_median(e2, w), [np.median(np.repeat(v, r)) for v, r in zip(e2, w, strict=False)]
    )


def test_independent_errors_get_the_smallest_block_and_patches_a_block_their_size():
    pos = _room(400)
    rng = np.random.default_rng(1)
    iid = rng.normal(0, 1, len(pos))
    block, cg = stats.choose_block(iid, pos, ["s"] * len(pos))
    assert block == stats.Block("tile", stats.TILE_M) and cg["range_m"] < stats.TILE_M
    # 1.5 m x 1.5 m patches of one error each: correlated up to about the patch size
    patch = rng.normal(0, 1, (2, 8))[(pos[:, 0] // 1.5).astype(int), (pos[:, 1] // 1.5).astype(int)]
    block, cg = stats.choose_block(patch + rng.normal(0, 0.1, len(pos)), pos, ["s"] * len(pos))
    assert block.mode == "tile" and 1.0 <= block.size_m <= 2.5, (block, cg["r"])


def test_errors_that_stay_correlated_along_a_line_make_the_line_the_unit():
    pos = _room(400)
    rng = np.random.default_rng(2)
    per_line = rng.normal(0, 1, 10)[np.round(pos[:, 1] / 0.3).astype(int)]
    block, _ = stats.choose_block(per_line + rng.normal(0, 0.2, len(pos)), pos, ["s"] * len(pos))
    assert block == stats.Block("line")


def test_effective_units_fall_with_the_correlation_of_neighbouring_units():
    pos = _room(400)
    rng = np.random.default_rng(3)
    d = stats.design_for("random-tp", pos, ["s"] * len(pos), [0] * len(pos), stats.Block("tile", 0.5))
    n_iid, _ = stats.effective_units(rng.normal(0, 1, len(pos)), pos, d)
    smooth = np.sin(pos[:, 0]) + np.cos(pos[:, 1])  # varies over metres: neighbouring tiles agree
    n_smooth, r1 = stats.effective_units(smooth, pos, d)
    assert n_iid > 0.7 * d.n_units and n_smooth < 0.3 * d.n_units and r1 > 0.5


def test_the_units_a_family_needs_follow_from_the_smallest_exact_p():
    assert [stats.units_needed(m) for m in (1, 3, 6, 10, 91)] == [6, 7, 8, 9, 12]
    for m in (1, 3, 91):
        n = stats.units_needed(m)
        assert 2 / 2**n <= stats.ALPHA / m < 2 / 2 ** (n - 1)


def test_the_permutation_p_is_that_of_every_swap_of_whole_units():
    rng = np.random.default_rng(4)
    unit = np.repeat(np.arange(8), 3)
    d = stats.design(unit)
    a = rng.uniform(0, 1, 24)
    b = a + 0.2 + rng.normal(0, 0.1, 24)
    got = stats.permutation_p(a, b, d, np.random.default_rng(0))
    t0 = abs(np.median(a) - np.median(b))
    count = 0
    for flips in itertools.product([False, True], repeat=8):
        f = np.array(flips)[unit]
        count += abs(np.median(np.where(f, b, a)) - np.median(np.where(f, a, b))) >= t0 - 1e-12
    assert got["exact"] and got["p"] == pytest.approx(count / 2**8)
    assert got["p"] >= 2 / 2**8


def test_the_hierarchical_bootstrap_resamples_dispositions_and_units_and_seeds():
    d = stats.design(np.arange(12), np.repeat(["d0", "d1", "d2"], 4))
    c = stats.hierarchical_counts(d, np.random.default_rng(0), 400)
    per_stratum = np.stack([c[:, d.stratum_of_unit == s].sum(1) for s in range(3)], 1)
    assert set(per_stratum.ravel()) <= {0, 4, 8, 12}  # whole dispositions drawn, each with its 4 units
    assert (per_stratum == 0).any() and c.sum(1).min() == 12 == c.sum(1).max()
    w = stats.seed_weights(3, np.random.default_rng(0), 200)
    assert np.allclose(w.sum(1), 1) and (w == 0).any()


def test_a_gap_smaller_than_the_seed_spread_widens_the_interval():
    pos = _room(200)
    d = stats.design_for("random-tp", pos, ["s"] * 200, [0] * 200, stats.Block("tile", 0.5))
    rng = np.random.default_rng(5)
    base = rng.uniform(0.2, 0.6, 200)
    steady = np.stack([base + 0.05] * 3)
    shaky = np.stack([base + s for s in (-0.1, 0.05, 0.2)])  # the seeds disagree by 30 cm
    c_steady = stats.paired(steady, base, d, 0)
    c_shaky = stats.paired(shaky, base, d, 0)
    assert c_steady["ci_low_m"] > 0
    assert c_shaky["ci_high_m"] - c_shaky["ci_low_m"] > 5 * (c_steady["ci_high_m"] - c_steady["ci_low_m"])


def test_holm_steps_down_as_by_hand():
    p = [0.01, 0.04, 0.03, 0.005]
    # sorted: 0.005*4=0.02, 0.01*3=0.03, 0.03*2=0.06, 0.04*1=0.04 -> monotone 0.06
    np.testing.assert_allclose(stats.holm(p), [0.03, 0.06, 0.06, 0.02])
    assert stats.holm([float("nan"), 0.01])[0] == 1.0


def test_a_row_draws_from_its_own_stream():
    a = stats.stream("room", "random-tp", "knn").integers(0, 10**9, 4)
    assert (a == stats.stream("room", "random-tp", "knn").integers(0, 10**9, 4)).all()
    assert (a != stats.stream("room", "random-tp", "wknn").integers(0, 10**9, 4)).any()


def _cell(
    methods, pos, seeds=3, region=None, kind="random-tp", seeded=None, key=("room", "random-tp"), extra=None
):
    rng = np.random.default_rng(9)
    centre = np.linalg.norm(pos - pos.mean(0), axis=1)
    errors = {"centroid": centre[None]}
    for name, scale in methods.items():
        k = 1 if seeded and not seeded.get(name, True) else seeds
        errors[name] = np.stack([scale * centre + rng.uniform(0, 0.05, len(pos)) for _ in range(k)])
    for name, fn in (extra or {}).items():
        errors[name] = np.stack([fn(centre, rng) for _ in range(seeds)])
    return stats.CellData(
        key=key,
        kind=kind,
        errors_m=errors,
        positions_m=pos,
        region=np.array(region if region is not None else ["d0"] * len(pos)),
        disposition=np.zeros(len(pos), dtype=np.int64),
        seeded={"centroid": False, **(seeded or {})},
    )


def test_a_one_seed_cell_ranks_nothing_and_says_it_is_one_training_draw():
    j = stats.judge_cell(_cell({"good": 0.2, "bad": 0.8}, _room(300), seeds=1), **FAST)
    assert not j["rankable"] and set(j["ranks"].values()) == {None}
    assert j["undetermined"].startswith("undetermined: one training draw")
    j3 = stats.judge_cell(_cell({"good": 0.2, "bad": 0.8}, _room(300), seeds=3), **FAST)
    assert j3["rankable"] and j3["ranks"] == {"good": 1, "bad": 2} and j3["winner"] == "good"


def test_three_holes_are_undetermined_with_the_units_they_have_and_need():
    pos = _room(90)
    region = np.repeat(["hole-0", "hole-1", "hole-2"], 30)
    j = stats.judge_cell(
        _cell({"good": 0.2, "bad": 0.8, "mid": 0.5}, pos, region=region, kind="holes"), n_boot=400
    )
    assert j["undetermined"] == "undetermined: 3 units, 7 needed for 3 pairs"
    assert not j["rankable"] and all(p["state"] == "undetermined" for p in j["pairs"])
    assert all(r["outcome"] in ("not shown", "reference") for r in j["methods"].values())
    assert "undetermined: 3 units, 7 needed" in j["methods"]["good"]["why"][0]  # 3 verdicts


def test_each_method_is_learned_not_shown_or_worse_than_the_centroid():
    same = {"same": lambda centre, rng: centre + rng.normal(0, 0.02, len(centre))}
    j = stats.judge_cell(_cell({"good": 0.2, "worse": 1.6}, _room(300), extra=same), **FAST)
    out = {m: r["outcome"] for m, r in j["methods"].items()}
    assert out == {
        "centroid": "reference",
        "good": "learned",
        "same": "not shown",
        "worse": "worse than the centroid",
    }
    assert any(p["a"] == "same" or p["b"] == "same" for p in j["pairs"])  # not shown: still compared


def test_adding_a_method_leaves_every_other_row_bit_identical():
    pos = _room(300)
    j2 = stats.judge_cell(_cell({"good": 0.2, "mid": 0.5}, pos), **FAST)
    j3 = stats.judge_cell(_cell({"good": 0.2, "mid": 0.5, "zz": 0.7}, pos), **FAST)
    for m in ("good", "mid", "centroid"):
        for k in ("median_ci_m", "block", "n_units", "n_eff", "seed_medians_m"):
            assert j2["methods"][m][k] == j3["methods"][m][k], (m, k)
    pair2 = next(p for p in j2["pairs"] if {p["a"], p["b"]} == {"good", "mid"})
    pair3 = next(p for p in j3["pairs"] if {p["a"], p["b"]} == {"good", "mid"})
    for k in ("diff_median_m", "ci_low_m", "ci_high_m", "p", "block", "n_units"):
        assert pair2[k] == pair3[k], k


def _side(p):
    return 0 if not p["resolved"] else (-1 if p["better"] == p["a"] else 1)


def test_no_decision_changes_with_half_or_twice_the_block_unless_marked_unstable():
    pos = _room(300)
    cell = _cell({"good": 0.2, "mid": 0.5, "close": 0.51, "far": 0.9}, pos)
    base = stats.judge_cell(cell, **FAST)
    halved = stats.judge_cell(cell, **FAST, block_factor=0.5)
    doubled = stats.judge_cell(cell, **FAST, block_factor=2.0)
    for p, h, d in zip(base["pairs"], halved["pairs"], doubled["pairs"], strict=True):
        assert (p["a"], p["b"]) == (h["a"], h["b"]) == (d["a"], d["b"])
        others = [q["sides"]["base"] for q in (h, d) if q["n_units"] >= base["n_needed"]]
        if p["state"] == "decided":  # stable: the halved and doubled boards decide the same
            assert all(s == _side(p) for s in others), (p, h, d)
        if p["unstable"]:  # marked: one of them decides otherwise
            assert any(s != p["sides"]["base"] for s in others)
    assert any(p["state"] == "decided" and p["resolved"] for p in base["pairs"])


def test_printed_digits_follow_the_monte_carlo_error():
    assert stats.resolution_cm(0.0001) == 0.1  # 0.01 cm
    assert stats.resolution_cm(0.001) == 1.0  # 0.1 cm: whole cm
    assert stats.resolution_cm(0.01) == 10.0
    j = stats.judge_cell(_cell({"good": 0.2}, _room(300)), **FAST)
    assert np.isfinite(j["methods"]["good"]["median_ci_mc_se_m"])


def test_a_seed_pass_needs_every_seed_unless_a_share_is_given():
    assert stats.pass_count([True, True, False]) == {"passed": 2, "runs": 3, "pass": False}
    assert stats.pass_count([True, True, False], required_share=2 / 3)["pass"]
    assert not stats.pass_count([])["pass"]


def test_the_stats_module_imports_nothing_of_the_project_but_its_errors():
    import ast

    tree = ast.parse(open(stats.__file__).read())
    mods = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module)
        elif isinstance(node, ast.Import):
            mods |= {a.name for a in node.names}
    assert mods <= {
        "__future__",
        "collections.abc",
        "dataclasses",
        "typing",
        "numpy",
        "scipy.stats",
        "opencsi.errors",
        "hashlib",
        "math",
    }
