"""Every import path that moved in 0.2.0 still imports for one release, warns naming its new home, and is
listed in CHANGELOG.md."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

from opencsi._moved import MOVED

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_path_imports_with_a_warning_naming_the_new_one(old):
    new = MOVED[old]
    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match=rf"{old} moved to {new} in opencsi 0\.2\.0"):
        module = importlib.import_module(old)
    target = importlib.import_module(new)
    public = [n for n in dir(target) if not n.startswith("_")]
    assert public, new
    for name in public:
        assert getattr(module, name) is getattr(target, name)


@pytest.mark.parametrize("old", sorted(MOVED))
def test_no_module_file_stands_at_an_old_path(old):
    # the shim is the only thing at the old path: a real module there would shadow it silently
    rel = Path(*old.split("."))
    assert not (ROOT / rel.with_suffix(".py")).exists() and not (ROOT / rel / "__init__.py").exists()


def test_the_changelog_lists_every_moved_path_beside_its_new_one():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    for old, new in MOVED.items():
        assert f"`{old}` → `{new}`" in text, old


def test_gymnasium_makes_the_environment_from_its_module_path():
    gymnasium = pytest.importorskip("gymnasium")
    env = gymnasium.make("opencsi.workbench.gym:opencsi/LineFollow-v0")
    try:
        assert env.spec.id == "opencsi/LineFollow-v0"
    finally:
        env.close()
