"""The documented Python API: docs/methods.md's example runs as written, and a board loads again."""

from __future__ import annotations

import re

import pytest

from opencsi import api
from tests.repo import REPO_ROOT

DOC = REPO_ROOT / "docs" / "methods.md"


def _statistics_example() -> str:
    text = DOC.read_text()
    section = text[text.index("## Statistics") :]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the Statistics section holds one Python example"
    return blocks[0]


def test_the_statistics_example_of_the_docs_runs(tmp_path, monkeypatch, capsys):
    pytest.importorskip("pandas")
    monkeypatch.chdir(tmp_path)
    exec(compile(_statistics_example(), str(DOC), "exec"), {})
    out = capsys.readouterr().out
    assert "knn" in out and "reference" in out and "blocks" in out and "n_eff" in out
    board = api.load(tmp_path / "bench")
    assert board.reference == "knn" and board.to_pandas().shape[0] == 3
    columns = set(board.to_pandas().columns)
    assert {
        "block",
        "block_m",
        "n_units",
        "n_eff",
        "n_seeds",
        "interval_unit",
        "outcome",
        "undetermined",
    } <= columns
    with pytest.raises(KeyError, match="room/random-tp"):
        board.cell("room", "holes")
