"""Leaderboard statistics: pooled over seeds per test location, a "learned" verdict per method, all pairs
of the methods that learned compared over spatial units with Holm's correction, partial-order ranks,
warnings only from those tests, tidy tables, and the paired comparison of two boards."""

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

N = 64
# test locations on a 4 m x 2 m floor: 8 x 4 = 32 tiles of 50 cm
_g = np.random.default_rng(7)
TRUE = np.stack([_g.uniform(0, 4, N), _g.uniform(0, 2, N)], 1)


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
    for seed in (0, 1):
        res.append(_result("paper-cnn", seed, base + rng.normal(0, 0.005, N), **kw))
        res.append(_result("good", seed, base * 0.4 + shift, **kw))  # far better, the same locations
        res.append(_result("tie", seed, base + rng.normal(0, 0.005, N), **kw))  # indistinguishable
        res.append(_result("collapsed", seed, None, pred=centre + rng.normal(0, 0.01, (N, 2)), **kw))
    return res


ORDER = ["centroid", "paper-cnn", "good", "tie", "collapsed"]


def _board(shift=0.0, reference=None, **kw):
    return build_leaderboard(
        _results(shift, **kw), {"splits": ["random-tp"]}, order=ORDER, reference=reference
    )


def test_methods_that_learned_are_ranked_by_paired_tests_and_the_others_are_not():
    board = _board()
    cell = board["maps"]["room"]["splits"]["random-tp"]
    m = cell["methods"]
    assert cell["rankable"] and cell["unit"] == "50 cm x 50 cm tile" and cell["n_units"] > 20
    assert m["good"]["rank"] == 1 and m["paper-cnn"]["rank"] == m["tie"]["rank"] == 2
    assert m["collapsed"]["role"] == "not learned" and m["collapsed"]["rank"] is None
    assert "predictions collapsed" in " ".join(m["collapsed"]["why_not"])
    assert m["centroid"]["role"] == "reference" and m["centroid"]["rank"] is None
    assert cell["order"][-1] == "centroid" and cell["order"][-2] == "collapsed"
    assert cell["winner"] == "good" and board["overall"]["good"]["wins"] == 1
    assert board["overall"]["centroid"]["wins"] == 0 and board["overall"]["collapsed"]["wins"] == 0
    assert m["good"]["n_locations"] == N and m["good"]["n_seeds"] == 2 and m["good"]["n_runs"] == 2
    assert m["good"]["delta_vs_ref_m"] < 0 and m["good"]["delta_ci_m"][1] < 0
    assert m["good"]["delta_p_holm"] < 0.05


def test_every_warning_is_an_unresolved_holm_corrected_pair_and_no_other():
    cell = _board()["maps"]["room"]["splits"]["random-tp"]
    unresolved = [p for p in cell["pairs"] if not p["resolved"]]
    assert [(p["a"], p["b"]) for p in unresolved] == [("paper-cnn", "tie")]
    assert len(cell["warnings"]) == 1
    w = cell["warnings"][0]
    assert w.startswith("paper-cnn and tie: not resolved") and "Holm p" in w and "share rank 2" in w
    for p in cell["pairs"]:
        assert p["resolved"] == (p["p_holm"] < 0.05 and (p["ci_high_m"] < 0 or p["ci_low_m"] > 0))
    assert {frozenset((p["a"], p["b"])) for p in cell["pairs"]} == {
        frozenset(x) for x in (("paper-cnn", "good"), ("paper-cnn", "tie"), ("good", "tie"))
    }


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


def test_one_held_out_line_is_too_few_units_to_rank():
    board = _board(split="line-out-1", bench="line-out", kind="line-out")
    cell = board["maps"]["room"]["splits"]["line-out"]
    assert not cell["rankable"] and cell["n_units"] == 1
    assert {r["rank"] for r in cell["methods"].values()} == {None}
    assert cell["warnings"] == [cell["too_few"]] and "too few independent units to rank" in cell["too_few"]
    assert "1 held-out line" in cell["too_few"] and cell["winner"] is None
    assert {r["delta_wilcoxon_p"] for r in cell["methods"].values()} == {None}  # no p over single locations
    md = write_markdown(board | {"run": {"splits": ["line-out"]}})
    assert "too few independent units to rank" in md


def test_the_tables_say_what_they_rest_on_and_csv_rows_carry_verdicts():
    board = _board()
    board["run"] = {
        "scale": "t",
        "tasks_failed": [{"task_id": "x__bad__s0", "method": "bad", "error": "NaN"}],
    }
    md = write_markdown(board)
    assert "50 cm x 50 cm tiles" in md and "Holm" in md and "| ref | centroid | ref |" in md
    assert "| – | collapsed | no |" in md and "failed: bad (x__bad__s0): NaN" in md
    page = write_html(board, {})
    assert "Failed tasks" in page and "x__bad__s0" in page
    rows = {r["method"]: r for r in leaderboard_rows(board)}
    assert rows["collapsed"]["learned"] is False and rows["collapsed"]["rank"] is None
    assert rows["good"]["rank"] == 1 and rows["good"]["unit"] == "50 cm x 50 cm tile"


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
        assert exp[m]["learned"] == board[m]["learned"], m
        assert exp[m]["verdict"]["vs_centroid"] == board[m]["verdict"]["vs_centroid"], m


def test_a_plug_in_split_kind_resamples_spatial_tiles_not_locations():
    board = _board(split="mine-d0", bench="mine", kind="my-protocol")
    cell = board["maps"]["room"]["splits"]["mine"]
    assert cell["unit"] == "50 cm x 50 cm tile" and cell["n_units"] < N
    assert {r["unit"].split("/")[1][:4] for r in error_rows(_results(kind="my-protocol"))} == {"tile"}
