"""Markdown reports escape what users name: a method or map name cannot open a column, a link or a tag."""

from __future__ import annotations

from opencsi.plots.pages import md_escape


def test_user_names_are_literal_in_markdown():
    name = "mine|x_[link](http://e)<b>*"
    out = md_escape(name)
    assert "|" not in out.replace("\\|", "") and "<" not in out.replace("\\<", "")
    assert out.replace("\\", "") == name


def test_a_leaderboard_names_a_method_and_a_map_with_markup_without_breaking_its_table():
    from opencsi.experiments.leaderboard import build_leaderboard, write_markdown
    from tests.unit.test_leaderboard import ORDER, _results

    odd = "good|<b>_x"
    res = [dict(r, method=odd if r["method"] == "good" else r["method"], map="m|1") for r in _results()]
    board = build_leaderboard(
        res, {"splits": ["random-tp"]}, order=[odd if m == "good" else m for m in ORDER]
    )
    md = write_markdown(board).splitlines()
    assert "## m\\|1 · random-tp" in md
    header = next(i for i, line in enumerate(md) if line.startswith("| rank") or line.startswith("| #"))
    n_cols = md[header].count(" | ")
    row = next(line for line in md[header:] if "good\\|\\<b\\>\\_x" in line and line.startswith("| "))
    assert row.count(" | ") == n_cols, (md[header], row)
