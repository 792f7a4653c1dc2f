"""Argument types with ranges for the command line: ``--seeds 0``, ``--workers -1`` or
``--max-repair-fraction nan`` are usage errors (exit 2, argparse's one line naming the option), not
tracebacks or silently empty runs.

Each factory returns an argparse ``type`` callable; its ``__name__`` is what argparse prints in "invalid
... value", so the message says what was expected::

    parser.add_argument("--seeds", type=int_at_least(1), default=1)
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["finite_float", "float_in", "int_at_least", "int_in"]


def int_at_least(low: int) -> Callable[[str], int]:
    """An integer ``>= low``."""
    return int_in(low, None)


def int_in(low: int | None, high: int | None) -> Callable[[str], int]:
    """An integer in ``[low, high]`` (``None``: unbounded on that side)."""
    what = _range_words(low, high, "an integer")

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if (low is not None and value < low) or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    parse.__name__ = what
    return parse


def finite_float(*, gt: float | None = None, ge: float | None = None) -> Callable[[str], float]:
    """A finite number, ``> gt`` or ``>= ge`` when given."""
    return float_in(ge=ge, gt=gt)


def float_in(
    *, ge: float | None = None, gt: float | None = None, le: float | None = None, lt: float | None = None
) -> Callable[[str], float]:
    """A finite number within the bounds given (``nan`` and ``inf`` are refused)."""
    parts = []
    if ge is not None:
        parts.append(f">= {ge:g}")
    if gt is not None:
        parts.append(f"> {gt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    what = "a finite number" + (f" {' and '.join(parts)}" if parts else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        bad = (
            not math.isfinite(value)
            or (ge is not None and value < ge)
            or (gt is not None and value <= gt)
            or (le is not None and value > le)
            or (lt is not None and value >= lt)
        )
        if bad:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
        return value

    parse.__name__ = what
    return parse


def _range_words(low: int | None, high: int | None, noun: str) -> str:
    if low is not None and high is not None:
        return f"{noun} from {low} to {high}"
    if low is not None:
        return f"{noun} >= {low}"
    if high is not None:
        return f"{noun} <= {high}"
    return noun
