"""The board lays out the statistics layer's judgement: outcomes, ranks from resolved and stable pairs,
blocks, units, effective units and seeds in every table and the CSV, warnings from the layer, Δ rows
that do not move with --reference, and the paired comparison of two boards."""

from __future__ import annotations

import numpy as np
import pytest

from opencsi.experiments.benchmark import parse_split
from opencsi.experiments.leaderboard import (
    build_leaderboard,
    choose_reference,
    compare,
    leaderboard_rows,
    write_html,
    write_markdown,
)
from opencsi.experiments.tables import error_rows

N = 160
# test locations on 16 lines 0.25 m apart across a 4 m x 4 m floor
_g = np.random.default_rng(7)
TRUE = np.stack([_g.uniform(0, 4, N), _g.integers(0, 16, N) * 0.25], 1)
SEEDS = (0, 1, 2)


def _result(method, seed, err, pred=None, split="random-tp-d0", bench="random-tp", kind="random-tp"):
    rng = np.random.default_rng([seed, len(method)])
    if pred is None:
        ang = rng.uniform(0, 2 * np.pi, N)
        pred = TRUE + np.stack([np.cos(ang), np.sin(ang)], 1) * np.asarray(err)[:, None]
    return {
        "map": "room",
        "benchmark_split": bench,
        "experiment": kind,
        "split": split,
        "split_hash": "h-" + split,
        "disposition": 0,
        "method": method,
        "seed": seed,
        "test": {
            "location_id": list(range(N)),
            "error_m": [float(e) for e in np.linalg.norm(pred - TRUE, axis=1)],
            "true_m": TRUE.tolist(),
            "pred_mean_m": np.asarray(pred).tolist(),
        },
        "history": {},
        "fit_s": 1.0,
        "predict_s": 0.1,
    }


def _results(shift=0.0, **kw):
    rng = np.random.default_rng(0)
    base = rng.uniform(0.2, 0.4, N)
    centre = np.broadcast_to(TRUE.mean(0), TRUE.shape)
    res = [_result("centroid", 0, None, pred=centre, **kw)]
    for seed in SEEDS:
        res.append(_result("paper-cnn", seed, base + rng.normal(0, 0.005, N), **kw))
        res.append(_result("good", seed, base * 0.4 + shift, **kw))  # far better, the same locations
        res.append(_result("tie", seed, base + rng.normal(0, 0.005, N), **kw))  # indistinguishable
        res.append(_result("collapsed", seed, None, pred=centre + rng.normal(0, 0.01, (N, 2)), **kw))
    return res


ORDER = ["centroid", "paper-cnn", "good", "tie", "collapsed"]


@pytest.fixture(autouse=True)
def _fewer_resamples(monkeypatch):
    """Fewer resamples than a board's: these tests check decisions and layout, not the last digit."""
    from opencsi.core import stats

    monkeypatch.setattr(stats, "N_BOOT", 400)
    monkeypatch.setattr(stats, "N_PERM", 1999)


def _board(shift=0.0, reference=None, **kw):
    return build_leaderboard(
        _results(shift, **kw), {"splits": ["random-tp"]}, order=ORDER, reference=reference
    )


def test_ranks_come_from_resolved_pairs_and_a_method_not_shown_stays_in_them_flagged():
    board = _board()
    cell = board["maps"]["room"]["splits"]["random-tp"]
    m = cell["methods"]
    assert cell["rankable"] and cell["undetermined"] is None and cell["n_seeds"] == 3
    assert m["good"]["rank"] == 1 and m["paper-cnn"]["rank"] == m["tie"]["rank"] == 2
    assert m["good"]["role"] == "learned" and m["collapsed"]["role"] == "not shown"
    assert m["collapsed"]["rank"] == 4  # compared with the others, beaten by all three
    assert "predictions collapsed" in " ".join(m["collapsed"]["why_not"])
    assert m["centroid"]["role"] == "reference" and m["centroid"]["rank"] is None
    assert cell["order"][-1] == "centroid" and cell["order"][-2] == "collapsed"
    assert cell["winner"] == "good" and board["overall"]["good"]["wins"] == 1
    assert board["overall"]["collapsed"]["not_shown"] == 1 and board["overall"]["good"]["learned"] == 1
    assert m["good"]["n_locations"] == N and m["good"]["n_seeds"] == 3 and m["good"]["n_runs"] == 3
    assert (
        m["good"]["delta_vs_ref_m"] < 0
        and m["good"]["delta_ci_m"][1] < 0
        and m["good"]["delta_p_holm"] < 0.05
    )
    assert len(m["tie"]["seed_medians_m"]) == 3 and m["tie"]["seed_spread_m"] > 0


def test_every_warning_comes_from_the_layer():
    cell = _board()["maps"]["room"]["splits"]["random-tp"]
    unresolved = [p for p in cell["pairs"] if not p["resolved"]]
    assert [(p["a"], p["b"]) for p in unresolved] == [("paper-cnn", "tie")]
    assert len(cell["pairs"]) == 6  # every method but the reference, the one not shown included
    w = [x for x in cell["warnings"] if "not resolved" in x]
    assert len(w) == 1 and w[0].startswith("paper-cnn and tie: not resolved") and "share rank 2" in w[0]
    for p in cell["pairs"]:
        assert p["resolved"] == (
            p["state"] == "decided" and p["p_holm"] < 0.05 and (p["ci_high_m"] < 0 or p["ci_low_m"] > 0)
        )


def test_the_reference_defaults_to_paper_cnn_else_the_first_method_and_can_be_chosen():
    assert _board()["reference"] == "paper-cnn"
    cell = _board(reference="tie")["maps"]["room"]["splits"]["random-tp"]
    assert cell["reference"] == "tie" and cell["methods"]["tie"]["delta_vs_ref_m"] == 0.0
    no_cnn = [r for r in _results() if r["method"] != "paper-cnn"]
    board = build_leaderboard(no_cnn, {}, order=["centroid", "tie", "good", "collapsed"])
    assert board["reference"] == "tie"
    from opencsi.errors import ConfigError

    with pytest.raises(ConfigError, match="--reference 'nope'"):
        choose_reference(ORDER, "nope")


def test_another_reference_leaves_every_row_bit_identical_but_its_delta():
    a = _board()["maps"]["room"]["splits"]["random-tp"]
    b = _board(reference="good")["maps"]["room"]["splits"]["random-tp"]
    assert a["pairs"] == b["pairs"] and a["warnings"] == b["warnings"]
    for m in ORDER:
        ra = {k: v for k, v in a["methods"][m].items() if not k.startswith("delta")}
        rb = {k: v for k, v in b["methods"][m].items() if not k.startswith("delta")}
        assert ra == rb, m


def test_a_one_seed_board_ranks_nothing_and_says_so():
    one = [r for r in _results() if r["seed"] == 0]
    board = build_leaderboard(one, {"splits": ["random-tp"]}, order=ORDER)
    cell = board["maps"]["room"]["splits"]["random-tp"]
    assert not cell["rankable"] and {r["rank"] for r in cell["methods"].values()} == {None}
    assert cell["undetermined"].startswith("undetermined: one training draw")
    assert cell["winner"] is None and "undetermined: one training draw" in write_markdown(board | {"run": {}})


def test_one_held_out_line_is_undetermined_with_the_units_it_has_and_needs():
    board = _board(split="line-out-1", bench="line-out", kind="line-out")
    cell = board["maps"]["room"]["splits"]["line-out"]
    assert not cell["rankable"] and cell["n_units"] == 1
    assert {r["rank"] for r in cell["methods"].values()} == {None}
    assert cell["undetermined"] == "undetermined: 1 units, 8 needed for 6 pairs" and cell["winner"] is None
    assert {r["role"] for r in cell["methods"].values()} == {"not shown", "reference"}
    md = write_markdown(board | {"run": {"splits": ["line-out"]}})
    assert "undetermined: 1 units, 8 needed" in md and "| undetermined | good |" in md


def test_the_tables_say_what_they_rest_on_and_csv_rows_carry_every_number():
    board = _board()
    board["run"] = {
        "scale": "t",
        "tasks_failed": [{"task_id": "x__bad__s0", "method": "bad", "error": "NaN"}],
    }
    md = write_markdown(board)
    assert "block:" in md and "effective" in md and "Holm" in md and "| ref | centroid | ref |" in md
    assert "Monte-Carlo" in md and "seeds (spread cm)" in md and "units (effective)" in md
    assert "| 4 | collapsed | not shown |" in md and "failed: bad (x__bad__s0): NaN" in md
    page = write_html(board, {})
    assert "Failed tasks" in page and "x__bad__s0" in page and "effective" in page
    rows = {r["method"]: r for r in leaderboard_rows(board)}
    assert rows["collapsed"]["learned"] is False and rows["collapsed"]["outcome"] == "not shown"
    good = rows["good"]
    assert good["rank"] == 1 and good["n_seeds"] == 3 and good["n_units"] > 8 and good["n_eff"] > 0
    assert good["block"] and good["interval_unit"] and good["n_needed"] == 8
    assert len(good["seed_medians_m"].split()) == 3 and good["median_ci_mc_se_m"] > 0


def test_the_error_table_reproduces_every_median_of_the_board():
    res = _results()
    board = build_leaderboard(res, {}, order=ORDER)
    rows = error_rows(res)
    assert {r["unit"].split("/")[0] for r in rows} == {"random-tp-d0"}
    for m, row in board["maps"]["room"]["splits"]["random-tp"]["methods"].items():
        per: dict = {}
        for r in rows:
            if r["method"] == m:
                per.setdefault((r["split_name"], r["location_id"]), []).append(r["error_m"])
        assert np.median([np.mean(v) for v in per.values()]) == pytest.approx(row["median_m"])


def test_compare_pairs_the_same_test_locations_and_ranks_over_shared_methods():
    ra, rb = _results(), _results(shift=0.3)
    a = build_leaderboard(ra, {}, order=ORDER)
    b = build_leaderboard([r for r in rb if r["method"] != "tie"], {}, order=ORDER)
    text = compare(
        a, b, errors_a=error_rows(ra), errors_b=error_rows([r for r in rb if r["method"] != "tie"])
    )
    good = next(ln for ln in text.splitlines() if "| good |" in ln).split("|")
    assert good[8].strip() == "yes"  # B's good is 30 cm worse on every location
    assert good[9].strip() == "1 → 2"  # B's paper-cnn now beats it
    cnn = next(ln for ln in text.splitlines() if "| paper-cnn |" in ln).split("|")
    assert cnn[8].strip() == "no" and cnn[9].strip() == "2 → 1"
    assert "room · random-tp · tie only in A" in text
    unpaired = compare(a, b)
    assert "cannot pair" in unpaired and "| yes |" not in unpaired


def test_splits_parse_with_distances_in_cm():
    assert parse_split("spacing:50").protocol.distances_m == pytest.approx((0.5,))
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


def test_the_board_and_the_experiment_give_the_same_verdict_on_the_same_results():
    from opencsi.experiments.report import summarize_experiment

    res = [
        {**r, "group": "all", "snapshot_errors": {"median_m": float(np.median(r["test"]["error_m"]))}}
        for r in _results()
    ]
    for r in res:
        r["test"] = {**r["test"], "error_avg_m": r["test"]["error_m"]}
    exp = summarize_experiment(res, "random-tp")["groups"]["all"]["methods"]
    board = build_leaderboard(res, {}, order=ORDER)["maps"]["room"]["splits"]["random-tp"]["methods"]
    for m in ("paper-cnn", "good", "tie", "collapsed"):
        assert exp[m]["outcome"] == board[m]["outcome"], m
        assert exp[m]["median_m"] == board[m]["median_m"], m


def test_a_plug_in_split_kind_resamples_spatial_blocks_not_locations():
    board = _board(split="mine-d0", bench="mine", kind="my-protocol")
    cell = board["maps"]["room"]["splits"]["mine"]
    assert cell["kind"] == "tile" and 1 < cell["n_units"] < N
    res = _results(split="mine-d0", bench="mine", kind="my-protocol")
    assert {r["unit"].split("/")[1][:4] for r in error_rows(res)} == {"tile"}
    rows = error_rows(res, board=board)  # each method's units are those of its own block
    for m, row in cell["methods"].items():
        assert len({r["unit"] for r in rows if r["method"] == m}) == row["n_units"], m
