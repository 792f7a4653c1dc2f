"""The docs' lists of kinds follow the declarations: a kind added to opencsi.parts shows up in the README
and docs/extending.md, with its entry-point group and its checker, or this test fails."""

from __future__ import annotations

import re
from pathlib import Path

from opencsi.parts.kinds import TABLES

ROOT = Path(__file__).resolve().parents[2]
NUMBERS = {5: "Five", 6: "Six", 7: "Seven", 8: "Eight"}


def test_the_readme_and_the_extending_page_count_and_name_every_declared_kind():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    extending = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
    word = NUMBERS[len(TABLES)]
    for text in (readme, extending):
        assert f"{word} kinds of part" in text
        for declared in TABLES.values():
            assert f"**{declared.name}**" in text, declared.name
            assert f"`{declared.group}`" in text, declared.group
    for declared in TABLES.values():
        checker = declared.checker.rpartition(":")[2]
        assert f"`{checker}`" in readme, checker
        row = re.search(rf"^\| {declared.name} \|", extending, re.M)
        assert row, f"extending.md's table lacks {declared.name}"


def test_every_declared_built_in_is_named_in_the_extending_table():
    extending = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
    for name in ("radio", "follower", "channel", "split"):
        row = re.search(rf"^\| {name} \|.*$", extending, re.M).group(0)
        for builtin in TABLES[name].builtins:
            assert f"`{builtin}`" in row, (name, builtin)
