"""Checkers for every kind of part that plugs in (Gymnasium's ``check_env`` is the model).

A part written by a user is done when its checker passes::

    from opencsi.testing import check_follower
    check_follower(MyFollower())

Each ``check_*`` takes a built-in name, a spec (``"myrobot.py:MyRobot"``), a class or an instance
(:mod:`opencsi.testing.door`), exercises the part's contract and raises :class:`ContractError` with a
message that names the part as it was given, the call and what was wrong. The project's own contract
tests run them on every built-in.
Imported lazily: ``import opencsi.testing`` loads no backend.
"""

from __future__ import annotations

import importlib
from typing import Any

from opencsi.errors import OpenCSIError
from opencsi.parts.kinds import TABLES


class ContractError(OpenCSIError, AssertionError):
    """A part broke its kind's contract; the message names the part, the call and the value."""


#: checker -> ``"module:function"``, from each kind's declaration (:data:`opencsi.parts.kinds.TABLES`)
_CHECKERS = {target.rpartition(":")[2]: target for target in (d.checker for d in TABLES.values()) if target}

__all__ = ["ContractError", *_CHECKERS]


def __getattr__(name: str) -> Any:
    if name in _CHECKERS:
        module, _, attr = _CHECKERS[name].partition(":")
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'opencsi.testing' has no attribute {name!r}")
