"""Every key of the config schema rejects its invalid values the same way in ``opencsi config check`` and
in a run: exit 2, the dotted key named, no traceback. Property-based: for each key, hypothesis draws
values of the wrong type and values outside the key's declared range."""

from __future__ import annotations

import dataclasses
import tempfile
import typing
from pathlib import Path
from typing import Any, Literal

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opencsi.commands import cli
from opencsi.config import Config
from opencsi.config.schema import Range, key_range
from opencsi.config.toml_io import toml_value

#: string keys that name a part, a room or a file: any name that resolves to nothing is invalid
NAMES = {"robot.url", "robot.kind", "radio.kind", "follower.kind", "channel.model", "channel.room"}
#: free strings: only a value of another type is invalid
FREE = {"floor.lines.name", "radio.ue_conf", "radio.work_dir"}
#: the keys an entry of an array of tables cannot do without, with valid values
REQUIRED = {
    "floor.lines": {"points": [[0.0, 0.0], [1.0, 0.0]]},
    "floor.ambient": {"center_m": [1.0, 1.0], "radius_m": 0.1, "level": 100.0},
}


@dataclasses.dataclass(frozen=True)
class Leaf:
    """One key: its dotted name, the table it sits in and its declaration."""

    dotted: str
    table: tuple[str, ...]
    array_of_tables: bool
    field: dataclasses.Field
    tp: Any


def _leaves(cls: type = Config, table: tuple[str, ...] = (), aot: bool = False) -> list[Leaf]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if not f.metadata.get("key", True) or f.metadata.get("params"):
            continue
        tp = hints[f.name]
        args = typing.get_args(tp)
        if dataclasses.is_dataclass(tp):
            out += _leaves(tp, (*table, f.name))
            continue
        if typing.get_origin(tp) is tuple and args and dataclasses.is_dataclass(args[0]):
            out += _leaves(args[0], (*table, f.name), aot=True)
        out.append(Leaf(".".join((*table, f.name)), table, aot, f, tp))
    return out


LEAVES = _leaves()

_names = st.text(alphabet="abcdefghijklmnopqrstuvwxyz", min_size=1, max_size=8)
_ints = st.integers(-(2**40), 2**40)


def _wrong_type(tp: Any) -> st.SearchStrategy:
    """Values whose TOML type differs from the key's."""
    origin = typing.get_origin(tp)
    if tp is bool:
        return st.one_of(_ints, _names, st.floats(-1e6, 1e6))
    if tp is int:
        return st.one_of(
            st.booleans(), _names, st.floats(-1e6, 1e6).filter(lambda x: not float(x).is_integer())
        )
    if tp is float:
        return st.one_of(st.booleans(), _names, st.just([1.0]), st.just(float("nan")), st.just(float("inf")))
    if tp is str:
        return st.one_of(st.booleans(), _ints, st.lists(_names, max_size=2))
    if origin is Literal:
        return st.one_of(_names.filter(lambda s: s not in typing.get_args(tp)), _ints)
    if origin is tuple:
        args = typing.get_args(tp)
        inner = args[0] if len(args) == 2 and args[1] is Ellipsis else None
        bad_items = (
            st.lists(_wrong_type(inner), min_size=1, max_size=3) if inner is not None else st.nothing()
        )
        if inner is None:  # fixed length: a wrong count or a wrong item
            bad_items = st.one_of(
                st.lists(st.floats(-1, 1), min_size=len(args) + 1, max_size=len(args) + 2),
                st.lists(_wrong_type(args[0]), min_size=len(args), max_size=len(args)),
            )
        elif dataclasses.is_dataclass(inner):
            bad_items = st.lists(st.integers(), min_size=1, max_size=2)
        return st.one_of(_names, _ints, st.booleans(), bad_items)
    if dataclasses.is_dataclass(tp):
        return st.one_of(_names, _ints)
    raise AssertionError(f"no strategy for {tp!r}")


def _outside(rng: Range, tp: Any) -> list[st.SearchStrategy]:
    """Values of the right type outside the declared range."""
    number = int if tp is int or (typing.get_origin(tp) is tuple and int in typing.get_args(tp)) else float
    out: list[st.SearchStrategy] = []

    def num(lo=None, hi=None, exclude_lo=False, exclude_hi=False):
        if number is int:
            lo = None if lo is None else int(lo) + (1 if exclude_lo else 0)
            hi = None if hi is None else int(hi) - (1 if exclude_hi else 0)
            return st.integers(lo, hi)
        return st.floats(
            lo,
            hi,
            exclude_min=exclude_lo,
            exclude_max=exclude_hi,
            allow_nan=False,
            allow_infinity=False,
            width=64,
        )

    if rng.ge is not None:
        out.append(num(hi=rng.ge, exclude_hi=True, lo=rng.ge - 1e6))
    if rng.gt is not None:
        out.append(num(hi=rng.gt, lo=rng.gt - 1e6))
    if rng.le is not None:
        out.append(num(lo=rng.le, exclude_lo=True, hi=rng.le + 1e6))
    if rng.lt is not None:
        out.append(num(lo=rng.lt, hi=rng.lt + 1e6))
    if rng.choices is not None:
        out.append(st.integers(-5000, 5000).filter(lambda v: v not in rng.choices))
    if rng.multiple_of is not None:
        lo = rng.ge or 0
        out.append(st.integers(int(lo), int(lo) + 10_000).filter(lambda v: v % rng.multiple_of))
    if typing.get_origin(tp) is tuple and out:  # a bound applies to every number of an array
        args = typing.get_args(tp)
        n = len(args) if args[-1] is not Ellipsis else 1
        bad = st.one_of(*out)
        out = [st.lists(bad, min_size=n, max_size=n).map(lambda xs: xs if n > 1 else [xs])]
    if rng.min_len:
        out.append(st.integers(0, rng.min_len - 1).map(lambda k: _valid_items(tp, k)))
    return out


def _valid_items(tp: Any, k: int) -> list:
    """``k`` valid items of an array key (to make one too short)."""
    inner = typing.get_args(tp)[0]
    if dataclasses.is_dataclass(inner):
        return [{"points": [[0.0, 0.0], [1.0, 0.0]]}] * k
    if typing.get_origin(inner) is tuple:
        return [[1.0] * len(typing.get_args(inner))] * k
    return ["x"] * k


def _unknown_name(leaf: Leaf) -> st.SearchStrategy:
    if leaf.dotted == "robot.url":
        return _names.map(lambda s: f"zz{s}://somewhere")
    return _names.map(lambda s: f"no-such-{s}")


def invalid_values(leaf: Leaf) -> st.SearchStrategy:
    options = [_wrong_type(leaf.tp)]
    rng = key_range(leaf.field)
    if rng is not None:
        options += _outside(rng, leaf.tp)
    if leaf.dotted in NAMES:
        options.append(_unknown_name(leaf))
    if leaf.dotted == "channel.dots":  # a Dot outside the room the twin checks it against
        options.append(st.floats(50.0, 1e3).map(lambda x: [[x, 1.0, 1.0], [1.0, 1.0, 1.0]]))
    return st.one_of(*options)


def _document(leaf: Leaf, value: Any) -> str:
    """A TOML file with ``value`` at the leaf's key and nothing else but what its table requires."""
    entries = dict(REQUIRED.get(".".join(leaf.table), {})) if leaf.array_of_tables else {}
    entries[leaf.field.name] = value
    body = "".join(f"{k} = {toml_value(v)}\n" for k, v in entries.items())
    if not leaf.table:
        return body
    name = ".".join(leaf.table)
    return f"[[{name}]]\n{body}" if leaf.array_of_tables else f"[{name}]\n{body}"


def _check(path: Path, capsys) -> tuple[int, str]:
    rc = cli.main(["config", "check", str(path)])
    captured = capsys.readouterr()
    return rc, captured.out + captured.err


def test_the_schema_walk_finds_every_key():
    dotted = {leaf.dotted for leaf in LEAVES}
    assert {
        "seed",
        "survey.speed",
        "floor.lines",
        "floor.lines.points",
        "channel.dots",
        "radio.tries",
    } <= dotted
    assert not (NAMES | FREE) - dotted


@pytest.mark.parametrize("leaf", LEAVES, ids=[leaf.dotted for leaf in LEAVES])
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_an_invalid_value_in_any_key_exits_2_naming_the_key_without_a_traceback(leaf, data, capsys):
    value = data.draw(invalid_values(leaf), label=leaf.dotted)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bad.toml"
        path.write_text(_document(leaf, value), encoding="utf-8")
        rc, text = _check(path, capsys)
    assert rc == 2, f"{leaf.dotted} = {value!r} was accepted: {text}"
    table = ".".join(leaf.table)
    shown = leaf.dotted.replace(f"{table}.", f"{table}[0].") if leaf.array_of_tables else leaf.dotted
    assert shown in text, f"{leaf.dotted} = {value!r}: the error does not name the key: {text}"
    assert "Traceback" not in text and str(path) in text


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [("survey", "step_m", -0.01), ("survey", "subframes_per_stop", 0), ("survey", "speed", 5000)],
)
def test_config_check_and_a_survey_both_refuse_the_values_the_run_cannot_drive(
    tmp_path, capsys, table, key, value
):
    path = tmp_path / "bad.toml"
    path.write_text(f"[{table}]\n{key} = {value}\n", encoding="utf-8")
    rc, text = _check(path, capsys)
    assert rc == 2 and f"{table}.{key}" in text
    rc = cli.main(["survey", "--config", str(path), "--out", str(tmp_path / "map")])
    err = capsys.readouterr().err
    assert rc == 2 and f"{table}.{key}" in err and "Traceback" not in err
    assert not (tmp_path / "map").exists()


def test_every_numeric_key_declares_its_range_and_unit():
    for leaf in LEAVES:
        tp, args = leaf.tp, typing.get_args(leaf.tp)
        numeric = tp in (int, float) or (typing.get_origin(tp) is tuple and set(_flat(args)) <= {int, float})
        if numeric:
            rng = key_range(leaf.field)
            assert rng is not None and rng.describe(), f"{leaf.dotted}: declare its range with key(...)"
            assert leaf.field.metadata.get("unit"), f"{leaf.dotted}: declare its unit (1 for a count)"


def _flat(args) -> list:
    out = []
    for a in args:
        if a is Ellipsis:
            continue
        inner = typing.get_args(a)
        out += _flat(inner) if inner else [a]
    return out


def test_a_range_is_checked_however_the_table_is_built():
    from opencsi.config import SurveyConfig
    from opencsi.config.schema import KeyRangeError

    with pytest.raises(KeyRangeError, match=r"speed: must be 1 ≤ x ≤ 500 Thymio units; got 5000"):
        dataclasses.replace(SurveyConfig(), speed=5000)
    with pytest.raises(KeyRangeError, match="step_m"):
        SurveyConfig(step_m=0.0)
