"""The statistics layer on a real two-room smoke board: a noise method (one draw a seed) beside knn with
k = 1 and the centroid, three seeds, random TP and the three holes. No decision changes with half or
twice the block unless the board marks it unstable; ``--reference`` leaves every other number
bit-identical; one seed ranks nothing; the holes say "undetermined" with their n."""

from __future__ import annotations

import json
import textwrap

import pytest

from opencsi.commands.cli import main
from opencsi.experiments.leaderboard import build_leaderboard
from opencsi.localization.data import save_features
from opencsi.localization.synthetic import synthetic_feature_set

pytestmark = pytest.mark.slow  # trains and judges whole boards: `make test` runs it, test-fast does not

NOISE = """
import numpy as np

class Noise:
    def __init__(self, seed=0):
        self.rng = np.random.default_rng(seed)

    def fit(self, train, validation):
        self.lo, self.hi = train.position_m.min(0), train.position_m.max(0)

    def predict(self, features):
        return self.rng.uniform(self.lo, self.hi, (len(features), 2))
"""


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    d = tmp_path_factory.mktemp("statsboard")
    maps = []
    for seed in (1, 2):  # six 3 m lines: enough room for spatial blocks
        fs = synthetic_feature_set(n_lines=6, n_points=60, step_m=0.05, snapshots=4, seed=seed)
        maps.append(save_features(d / f"room{seed}.h5", fs))
    (d / "noise.py").write_text(textwrap.dedent(NOISE))
    out = d / "run"
    args = [
        "benchmark",
        f"--map=room1={maps[0]}",
        f"--map=room2={maps[1]}",
        "--split=random-tp",
        "--split=holes",
        "--model=centroid",
        "--model=onenn=knn",
        "--model-param=onenn.k_candidates=[1]",
        f"--model=noise={d / 'noise.py'}:Noise",
        "--seeds=3",
        "--workers=1",
        "--no-plots",
        f"--out={out}",
    ]
    assert main(args) == 0
    results = [json.loads(p.read_text()) for p in sorted((out / "results").rglob("*.json"))]
    return {
        "out": out,
        "args": args,
        "results": results,
        "board": json.loads((out / "leaderboard.json").read_text()),
    }


def _side(p):
    return 0 if not p["resolved"] else (-1 if p["better"] == p["a"] else 1)


def _build(results, **kw):
    return build_leaderboard(
        results, {"splits": ["random-tp", "holes"]}, order=["centroid", "onenn", "noise"], **kw
    )


def test_no_decision_changes_with_half_or_twice_the_block_unless_the_board_marks_it(board):
    base = board["board"]
    others = [_build(board["results"], block_factor=f) for f in (0.5, 2.0)]
    checked = 0
    for m, mp in base["maps"].items():
        for sp, cell in mp["splits"].items():
            for i, p in enumerate(cell["pairs"]):
                sides = [
                    o["maps"][m]["splits"][sp]["pairs"][i]
                    for o in others
                    if o["maps"][m]["splits"][sp]["pairs"][i]["n_units"] >= cell["n_needed"]
                ]
                if p["state"] == "decided":
                    assert all(q["sides"]["base"] == _side(p) for q in sides), (m, sp, p)
                    checked += 1
                if p["unstable"]:
                    assert any(q["sides"]["base"] != p["sides"]["base"] for q in sides)
            for r in cell["methods"].values():
                if r["rank"] is not None:
                    assert cell["rankable"]
    assert checked > 0


def test_another_reference_leaves_every_other_number_bit_identical(board, tmp_path):
    assert main([*board["args"], "--report-only", "--reference=noise"]) == 0
    other = json.loads((board["out"] / "leaderboard.json").read_text())
    for m, mp in board["board"]["maps"].items():
        for sp, cell in mp["splits"].items():
            o = other["maps"][m]["splits"][sp]
            assert o["pairs"] == cell["pairs"] and o["warnings"] == cell["warnings"]
            for meth, row in cell["methods"].items():
                keep = {k: v for k, v in row.items() if not k.startswith("delta")}
                assert keep == {k: v for k, v in o["methods"][meth].items() if not k.startswith("delta")}
    assert other["run"]["tasks_run"] == 0 and other["run"]["results_read"] == len(board["results"])
    assert main([*board["args"], "--report-only"]) == 0  # as it was, for the other tests


def test_a_one_seed_board_ranks_nothing(board):
    one = _build([r for r in board["results"] if r["seed"] == 0])
    for mp in one["maps"].values():
        for cell in mp["splits"].values():
            assert not cell["rankable"] and {r["rank"] for r in cell["methods"].values()} == {None}
    assert "undetermined: one training draw" in one["maps"]["room1"]["splits"]["random-tp"]["undetermined"]


def test_the_holes_say_undetermined_with_their_n(board):
    md = (board["out"] / "leaderboard.md").read_text()
    for mp in board["board"]["maps"].values():
        cell = mp["splits"]["holes"]
        assert cell["undetermined"] == "undetermined: 3 units, 6 needed for 1 pairs"
        assert {r["rank"] for r in cell["methods"].values()} == {None}
    assert "**Undetermined**: undetermined: 3 units, 6 needed for 1 pairs" in md
    csv_text = (board["out"] / "leaderboard.csv").read_text()
    assert "block_m" in csv_text.splitlines()[0] and "n_eff" in csv_text.splitlines()[0]
