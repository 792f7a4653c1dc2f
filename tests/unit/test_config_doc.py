"""``docs/config.md`` is generated from the config classes: it is up to date, and every key has a doc."""

from __future__ import annotations

import dataclasses
import typing

from opencsi import config as cfg
from opencsi.config.doc import DOC_PATH, field_docs, main, render


def _tables(cls: type = cfg.Config) -> list[type]:
    out = [cls]
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        args = typing.get_args(tp)
        if dataclasses.is_dataclass(tp):
            out += _tables(tp)
        elif args and dataclasses.is_dataclass(args[0]):
            out += _tables(args[0])
    return out


def test_docs_config_md_is_what_the_generator_writes():
    assert DOC_PATH.read_text(encoding="utf-8") == render(), "run: python -m opencsi.config.doc"


def test_the_generator_names_every_key_with_its_range(tmp_path):
    out = tmp_path / "config.md"
    assert main(["--check", "--out", str(out)]) == 1  # missing: out of date
    assert main(["--out", str(out)]) == 0 and main(["--check", "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    for cls in _tables():
        for f in dataclasses.fields(cls):
            if f.metadata.get("key", True) and not f.metadata.get("params"):
                assert f"| `{f.name}` |" in text or f"## `[{f.name}]`" in text
    assert "| `speed` | integer | `100` | Thymio units | 1 ≤ x ≤ 500 |" in text


def test_every_key_has_a_doc_comment():
    for cls in _tables():
        docs = field_docs(cls)
        for f in dataclasses.fields(cls):
            if not f.metadata.get("key", True) or f.metadata.get("params"):
                continue
            if dataclasses.is_dataclass(typing.get_type_hints(cls)[f.name]):
                continue  # a sub-table: documented by its class
            assert docs.get(f.name), f"{cls.__name__}.{f.name}: add a #: comment above it"
