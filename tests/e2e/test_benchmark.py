"""``opencsi benchmark`` end to end on two small synthetic maps, with a localizer from a file outside the
project next to the built-ins, on two spawned workers; resume, compare, a broken method, the HTML page."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from opencsi.commands.cli import main
from opencsi.localization.data import save_features
from opencsi.localization.synthetic import synthetic_feature_set
from tests import browser

#: every test but one reads the module's benchmark run (two maps, three splits, a CNN, two workers)
pytestmark = pytest.mark.slow

MINE = """
import numpy as np

class ShiftedCentroid:
    def __init__(self, shift_m=0.0):
        self.shift_m = shift_m

    def fit(self, train, validation):
        self.c = train.position_m.mean(0) + self.shift_m

    def predict(self, features):
        return np.repeat(self.c[None], len(features), 0)

class Broken(ShiftedCentroid):
    def predict(self, features):
        return np.full((len(features), 2), np.nan)
"""


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("bench")
    maps = []
    for seed in (1, 2):
        fs = synthetic_feature_set(n_lines=3, n_points=40, step_m=0.02, snapshots=4, seed=seed)
        maps.append(save_features(d / f"room{seed}.h5", fs))
    plug = d / "outside" / "mine.py"
    plug.parent.mkdir()
    plug.write_text(textwrap.dedent(MINE))
    out = d / "run"
    args = [
        "benchmark",
        f"--map=room1={maps[0]}",
        f"--map=room2={maps[1]}",
        "--split=random-tp",
        "--split=spacing:10",
        "--split=line-out",
        "--model=centroid",
        "--model=knn",
        "--model=paper-cnn",
        f"--model=mine={plug}:ShiftedCentroid",
        "--model-param=mine.shift_m=0.05",
        "--epochs=2",
        "--workers=2",
        f"--out={out}",
    ]
    rc = main(args)
    return {"dir": d, "maps": maps, "plug": plug, "out": out, "args": args, "rc": rc}


def test_the_benchmark_lists_a_plugin_beside_the_built_ins_and_ranks_only_what_learned(setup):
    assert setup["rc"] == 0
    board = json.loads((setup["out"] / "leaderboard.json").read_text())
    assert set(board["maps"]) == {"room1", "room2"} and board["reference"] == "paper-cnn"
    for mp in board["maps"].values():
        assert set(mp["splits"]) == {"random-tp", "spacing:10", "line-out"}
        for sp, cell in mp["splits"].items():
            assert set(cell["methods"]) == {"centroid", "knn", "paper-cnn", "mine"}
            row = cell["methods"]["mine"]
            assert {
                "median_m",
                "median_ci_m",
                "mean_m",
                "p90_m",
                "delta_vs_ref_m",
                "delta_ci_m",
                "rank",
            } <= set(row)
            lo, hi = row["median_ci_m"]
            assert lo <= row["median_m"] <= hi
            # a constant prediction (shifted centroid) never learns; the centroid is the reference row
            assert row["role"] == "not learned" and row["rank"] is None
            assert cell["methods"]["centroid"]["role"] == "reference"
            for m, r in cell["methods"].items():
                assert (r["rank"] is not None) == (r["role"] == "ranked" and cell["rankable"]), (sp, m)
            # every warning is a Holm-corrected paired test that did not resolve, or too few units
            unresolved = {(p["a"], p["b"]) for p in cell["pairs"] if not p["resolved"]}
            if cell["rankable"]:
                assert len(cell["warnings"]) == len(unresolved)
                for w in cell["warnings"]:
                    a, b = w.split(": not resolved")[0].split(" and ")
                    assert (a, b) in unresolved
            if sp == "line-out":
                assert not cell["rankable"] and "too few independent units to rank" in cell["too_few"]
    assert set(board["overall"]) == {"centroid", "knn", "paper-cnn", "mine"}
    assert board["overall"]["mine"]["wins"] == 0 and board["overall"]["centroid"]["wins"] == 0
    md = (setup["out"] / "leaderboard.md").read_text()
    assert "test locations" in md and "seed(s)" in md and "too few independent units to rank" in md
    res = json.loads(next((setup["out"] / "results" / "room1").glob("*__mine__*.json")).read_text())
    assert res["config"]["method_params"] == {"shift_m": 0.05} and res["split_hash"] and res["code_version"]


def test_errors_csv_reproduces_every_median_of_the_board(setup):
    import csv
    from collections import defaultdict

    board = json.loads((setup["out"] / "leaderboard.json").read_text())
    with open(setup["out"] / "errors.csv") as f:
        rows = list(csv.DictReader(f))
    assert {
        "map",
        "split",
        "disposition",
        "seed",
        "method",
        "location_id",
        "x_m",
        "y_m",
        "pred_x_m",
        "pred_y_m",
        "error_m",
        "unit",
    } <= set(rows[0])
    per = defaultdict(list)
    for r in rows:
        per[(r["map"], r["split"], r["method"], r["split_name"], r["location_id"])].append(
            float(r["error_m"])
        )
    for map_name, mp in board["maps"].items():
        for sp, cell in mp["splits"].items():
            for m, row in cell["methods"].items():
                locs = [sum(v) / len(v) for k, v in per.items() if k[:3] == (map_name, sp, m)]
                assert float(np.median(locs)) == pytest.approx(row["median_m"]), (map_name, sp, m)
    with open(setup["out"] / "leaderboard.csv") as f:
        lb = list(csv.DictReader(f))
    assert len(lb) == 2 * 3 * 4 and {r["role"] for r in lb} == {"reference", "ranked", "not learned"}


def test_a_second_run_resumes_and_compare_pairs_the_same_locations(setup, capsys):
    assert main(setup["args"]) == 0
    board = json.loads((setup["out"] / "leaderboard.json").read_text())
    assert board["run"]["tasks_run"] == 0 and board["run"]["tasks"] > 0
    capsys.readouterr()
    lb = str(setup["out"] / "leaderboard.json")
    assert main(["benchmark", "compare", lb, lb]) == 0
    text = capsys.readouterr().out
    assert "| room2 | line-out | mine |" in text and "| yes |" not in text and "cannot pair" not in text


def test_report_only_keeps_the_wall_time_of_the_run_that_made_the_results(setup):
    before = json.loads((setup["out"] / "leaderboard.json").read_text())["run"]["wall_s"]
    assert main([*setup["args"], "--report-only"]) == 0
    run = json.loads((setup["out"] / "leaderboard.json").read_text())["run"]
    assert run["wall_s"] == before and run["report_only"]


def test_editing_the_method_file_reruns_that_method_only(setup):
    from opencsi.experiments.tasks import method_source

    d = setup["dir"] / "edit"
    d.mkdir()
    plug = d / "mine.py"
    plug.write_text(textwrap.dedent(MINE))
    args = [
        "benchmark",
        f"--map=room1={setup['maps'][0]}",
        "--split=random-tp",
        "--model=knn",
        f"--model=mine={plug}:ShiftedCentroid",
        f"--out={d / 'run'}",
        "--workers=1",
        "--no-plots",
    ]
    assert main(args) == 0
    first = json.loads((d / "run" / "leaderboard.json").read_text())
    old_src = method_source(f"{plug}:ShiftedCentroid")
    plug.write_text(textwrap.dedent(MINE).replace("+ self.shift_m", "+ self.shift_m + 1.0"))
    assert method_source(f"{plug}:ShiftedCentroid") != old_src
    assert main(args) == 0
    second = json.loads((d / "run" / "leaderboard.json").read_text())
    assert second["run"]["tasks_run"] == 1  # mine only: knn and the centroid are reused
    m1 = first["maps"]["room1"]["splits"]["random-tp"]["methods"]["mine"]["median_m"]
    m2 = second["maps"]["room1"]["splits"]["random-tp"]["methods"]["mine"]["median_m"]
    assert m2 > m1 + 0.5


def test_a_broken_method_fails_naming_itself_and_writes_no_result(setup, capsys):
    out = setup["dir"] / "broken"
    rc = main(
        [
            "benchmark",
            f"--map=room1={setup['maps'][0]}",
            "--split=random-tp",
            "--model=centroid",
            f"--model=bad={setup['plug']}:Broken",
            f"--out={out}",
            "--workers=1",
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err
    assert "method 'bad': predict returned" in err and "NaN" in err
    assert not list((out / "results" / "room1").glob("*__bad__*"))
    assert list((out / "results" / "room1").glob("*__centroid__*"))


def test_the_plugin_runs_through_opencsi_experiment_too(setup):
    out = setup["dir"] / "exp"
    rc = main(
        [
            "experiment",
            "random-tp",
            f"--features={setup['maps'][0]}",
            f"--out={out}",
            "--model=centroid",
            f"--model=mine={setup['plug']}:ShiftedCentroid",
            "--no-plots",
            "--workers=1",
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "mine" in summary["groups"]["all"]["methods"]
    assert summary["groups"]["all"]["unit"] == "50 cm x 50 cm tile"
    import csv

    with open(out / "errors.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["method"] for r in rows} == {"centroid", "mine"} and rows[0]["split"] == "random-tp:all"


@pytest.mark.skipif(browser.CHROMIUM is None, reason="chromium is not installed (make test installs it)")
def test_the_leaderboard_page_opens_in_chromium_without_console_errors(setup):
    html = setup["out"] / "leaderboard.html"
    dom, log = browser.render(html, setup["dir"] / "shot.png", width=1200, height=3000)
    assert browser.console_errors(log) == []
    assert "room2 · spacing:10" in dom and "<img" in dom


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--split=spacing"], "spacing needs a distance in cm"),
        (["--model=knn", "--model-param=knn.k=3"], "localizer.knn.k: not a parameter of KNN"),
        (["--model=paper-cn"], "did you mean 'paper-cnn'"),
    ],
)
def test_bad_benchmark_arguments_exit_2_naming_what_is_wrong(setup, capsys, extra, message):
    rc = main(["benchmark", f"--map=room1={setup['maps'][0]}", f"--out={setup['dir'] / 'bad'}", *extra])
    assert rc == 2 and message in capsys.readouterr().err


def test_compare_refuses_a_file_that_is_not_a_leaderboard(setup, capsys):
    assert main(["benchmark", "compare", str(setup["maps"][0]), str(setup["maps"][1])]) == 2
    assert "not a text file" in capsys.readouterr().err


def test_the_demo_methods_are_registry_names():
    from opencsi.experiments import ALL_METHODS
    from opencsi.mission import demo

    assert set(demo.DEMO_METHODS) | set(demo.BUFFER_METHODS) <= set(ALL_METHODS)


def test_in_each_cell_the_seeded_methods_start_before_the_deterministic_ones(setup, tmp_path, monkeypatch):
    from opencsi.core import executors as sweep
    from opencsi.experiments import benchmark
    from opencsi.localization.seam import choose_methods

    seen: list[tuple[str, str, str]] = []
    real = sweep.run_sweep

    def recording(tasks, **kw):
        # a sweep item is a group of tasks that differ only by seed (trained as one) or a task
        members = [m for t in tasks for m in t.get("tasks", [t])]
        seen.extend((t["benchmark_split"], t["map"], t["method"]) for t in members)
        return real(tasks, **kw)

    monkeypatch.setattr(sweep, "run_sweep", recording)
    benchmark.run_benchmark(
        {"room1": setup["maps"][0]},
        ["random-tp", "line-out"],
        choose_methods(["centroid", "knn", "inv-mlp"]),
        tmp_path,
        seeds=2,
        workers=1,
        max_epochs=1,
        plots=False,
    )
    cells = [c for i, c in enumerate(s[:2] for s in seen) if i == 0 or c != seen[i - 1][:2]]
    assert cells == [("random-tp", "room1"), ("line-out", "room1")]  # cell by cell, in the order given
    for cell in cells:
        methods = [m for s, r, m in seen if (s, r) == cell]
        assert methods[:2] == ["inv-mlp", "inv-mlp"] and sorted(methods[2:]) == ["centroid", "knn"]
