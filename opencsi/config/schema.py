"""Declaring a config key once: its default, unit and allowed range, shared by the parser, the run and
the reference page.

A key of a config table is a dataclass field declared with :func:`key`::

    #: base speed of the line follower (one line of doc: what, and where the number comes from)
    speed: int = key(100, unit="Thymio units", ge=1, le=THYMIO_TARGET_LIMIT)

* the ``#:`` comment above the field is its documentation (``docs/config.md`` is generated from these
  comments and the declarations: ``python -m opencsi.config.doc``);
* ``unit`` is printed in that page and in every error about the key;
* the range (``ge``/``gt``/``le``/``lt``, ``choices``, ``multiple_of``, ``min_len``) is checked whenever
  the table is built: by the parser (which names the file and the dotted key), by
  ``dataclasses.replace`` and by a direct call, so a run can never hold a value ``opencsi config check``
  would reject. Bounds apply to every number in the value (each coordinate of a point array).

A table class derives from :class:`Table`; checks that relate two keys go in its ``check()`` method and
raise :class:`KeyRangeError` naming the key (or ``ValueError``, which the parser reports for the table).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from typing import Any

__all__ = ["KeyRangeError", "Range", "Table", "check_table", "key", "key_range", "key_unit"]


class KeyRangeError(ValueError):
    """A value outside its key's declared range; ``key`` is the field name within its table."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"{key}: {message}")
        self.key = key
        self.message = message


@dataclasses.dataclass(frozen=True)
class Range:
    """The values a key allows. ``None`` bounds are open; ``choices`` lists the only values allowed;
    ``multiple_of`` an integer step; ``min_len`` the shortest array."""

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None
    choices: tuple[Any, ...] | None = None
    multiple_of: int | None = None
    min_len: int | None = None

    def describe(self, unit: str = "") -> str:
        """The range in words, e.g. ``1 ≤ x ≤ 500 Thymio units``; empty when unbounded."""
        parts = []
        if self.choices is not None:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        low = (f"{_num(self.ge)} ≤ ", f"x ≥ {_num(self.ge)}") if self.ge is not None else None
        low = (f"{_num(self.gt)} < ", f"x > {_num(self.gt)}") if self.gt is not None else low
        high = f" ≤ {_num(self.le)}" if self.le is not None else None
        high = f" < {_num(self.lt)}" if self.lt is not None else high
        words = f"{low[0]}x{high}" if low and high else low[1] if low else f"x{high}" if high else ""
        if words:
            parts.append(words + (f" {unit}" if unit and unit != "1" else ""))
        if self.multiple_of is not None:
            parts.append(f"a multiple of {self.multiple_of}")
        if self.min_len is not None:
            parts.append(f"at least {self.min_len} item{'s' if self.min_len != 1 else ''}")
        return "; ".join(parts)

    def problem(self, value: Any) -> str | None:
        """Why ``value`` is outside the range, or ``None`` when it is inside."""
        if self.min_len is not None and isinstance(value, Sequence) and not isinstance(value, str):
            if len(value) < self.min_len:
                return f"got {len(value)}"
        if self.choices is not None and value not in self.choices:
            return f"got {value!r}"
        for x in _numbers(value):
            if (
                (self.ge is not None and not x >= self.ge)
                or (self.gt is not None and not x > self.gt)
                or (self.le is not None and not x <= self.le)
                or (self.lt is not None and not x < self.lt)
                or not math.isfinite(x)
            ):
                return f"got {_num(x)}"
            if self.multiple_of is not None and x % self.multiple_of:
                return f"got {_num(x)}"
        return None


def _num(x: float | None) -> str:
    return "" if x is None else repr(int(x)) if float(x).is_integer() and abs(x) < 1e15 else repr(x)


def _numbers(value: Any) -> Iterator[float]:
    if isinstance(value, bool) or isinstance(value, str):
        return
    if isinstance(value, int | float):
        yield value
    elif isinstance(value, tuple | list):
        for v in value:
            yield from _numbers(v)


def key(
    default: Any = dataclasses.MISSING,
    *,
    unit: str = "",
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: Sequence[Any] | None = None,
    multiple_of: int | None = None,
    min_len: int | None = None,
) -> Any:
    """A config key: a dataclass field with its unit and range in the field's metadata (see the module
    docstring). ``unit`` is a physical unit (``m``, ``s``, ``dB``), ``Thymio units``, or ``1`` for a
    count or a fraction."""
    rng = Range(ge, gt, le, lt, None if choices is None else tuple(choices), multiple_of, min_len)
    metadata = {"unit": unit, "range": rng}
    return dataclasses.field(default=default, metadata=metadata)


def key_range(f: dataclasses.Field) -> Range | None:
    """A field's declared range (``None``: declared without :func:`key`)."""
    return f.metadata.get("range")


def key_unit(f: dataclasses.Field) -> str:
    return f.metadata.get("unit", "")


def check_table(obj: Any) -> None:
    """Check every declared range of a table dataclass instance; raise :class:`KeyRangeError`."""
    for f in dataclasses.fields(obj):
        rng = key_range(f)
        if rng is None:
            continue
        problem = rng.problem(getattr(obj, f.name))
        if problem is not None:
            unit = key_unit(f)
            raise KeyRangeError(f.name, f"must be {rng.describe(unit)}; {problem}")


class Table:
    """Base of the config tables: builds check every declared range, then :meth:`check` (cross-key)."""

    def __post_init__(self) -> None:
        check_table(self)
        self.check()

    def check(self) -> None:
        """Checks that relate several keys; raise :class:`KeyRangeError` naming the key at fault."""
