"""Checkers for every kind of part that plugs in (Gymnasium's ``check_env`` is the model).

A part written by a user is done when its checker passes::

    from opencsi.testing import check_follower
    check_follower(MyFollower())

Each ``check_*`` exercises the part's contract and raises :class:`ContractError` with a message that names
the part, the call and what was wrong. The project's own contract tests run them on every built-in.
Imported lazily: ``import opencsi.testing`` loads no backend.
"""

from __future__ import annotations

import importlib
from typing import Any

from opencsi.errors import OpenCSIError


class ContractError(OpenCSIError, AssertionError):
    """A part broke its kind's contract; the message names the part, the call and the value."""


#: checker -> the module under opencsi.testing that defines it
_CHECKERS = {
    "check_robot": "robot",
    "check_radio": "radio",
    "check_follower": "follower",
    "check_localizer": "localizer",
    "check_channel": "channel",
    "check_split": "split",
}

__all__ = ["ContractError", *_CHECKERS]


def __getattr__(name: str) -> Any:
    if name in _CHECKERS:
        module = importlib.import_module(f"opencsi.testing.{_CHECKERS[name]}")
        return getattr(module, name)
    raise AttributeError(f"module 'opencsi.testing' has no attribute {name!r}")
