"""``opencsi benchmark`` end to end on two small synthetic maps, with a localizer from a file outside the
project next to the built-ins, on two spawned workers; resume, compare, a broken method, the HTML page."""

from __future__ import annotations

import json
import textwrap

import pytest

from opencsi.commands.cli import main
from opencsi.localization.data import save_features
from opencsi.localization.synthetic import synthetic_feature_set
from tests import browser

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


def test_the_benchmark_ranks_a_plugin_beside_the_built_ins_on_every_map_and_split(setup):
    assert setup["rc"] == 0
    board = json.loads((setup["out"] / "leaderboard.json").read_text())
    assert set(board["maps"]) == {"room1", "room2"}
    for mp in board["maps"].values():
        assert set(mp["splits"]) == {"random-tp", "spacing:10", "line-out"}
        for cell in mp["splits"].values():
            assert set(cell["methods"]) == {"centroid", "knn", "paper-cnn", "mine"}
            row = cell["methods"]["mine"]
            assert {
                "median_m",
                "median_ci_m",
                "mean_m",
                "p90_m",
                "delta_vs_paper_cnn_m",
                "delta_ci_m",
                "rank",
            } <= set(row)
            lo, hi = row["median_ci_m"]
            assert lo <= row["median_m"] <= hi
            assert sorted(r["rank"] for r in cell["methods"].values()) == [1, 2, 3, 4]
    assert set(board["overall"]) == {"centroid", "knn", "paper-cnn", "mine"}
    assert sum(o["wins"] for o in board["overall"].values()) == 6
    md = (setup["out"] / "leaderboard.md").read_text()
    assert "test locations" in md and "seed(s)" in md
    res = json.loads(next((setup["out"] / "results" / "room1").glob("*__mine__*.json")).read_text())
    assert res["config"]["method_params"] == {"shift_m": 0.05} and res["split_hash"] and res["code_version"]


def test_a_second_run_resumes_and_compare_reports_no_resolved_change(setup, capsys):
    assert main(setup["args"]) == 0
    board = json.loads((setup["out"] / "leaderboard.json").read_text())
    assert board["run"]["tasks_run"] == 0 and board["run"]["tasks"] > 0
    capsys.readouterr()
    lb = str(setup["out"] / "leaderboard.json")
    assert main(["benchmark", "compare", lb, lb]) == 0
    text = capsys.readouterr().out
    assert "| room2 | line-out | mine |" in text and "| yes |" not in text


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
