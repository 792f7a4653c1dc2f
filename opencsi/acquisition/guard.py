"""The follower seam's guard: every call to a follower checked, the same in the survey and the workbench.

A follower is any object with ``reset(calibration)`` and ``step(reading) -> (left, right)`` (Thymio target
units, integers within ±500: the firmware's range, ``docs/reference.md`` "Thymio II"). A follower that
raises, or returns anything else (NaN, a float, one value, a target beyond ±500), is a
:class:`~opencsi.errors.FollowerError` naming the follower, the step, its time since the follower's
``reset`` (the line's time, as the workbench's trajectory ``t_s``) and the value; where the follower
raised, the message names the file and line of the follower's own code that raised (the innermost
frame in the follower's source file, else the innermost frame outside this project). The caller stops
the robot and keeps what it recorded so far.
"""

from __future__ import annotations

import inspect
import math
import numbers
import traceback
from pathlib import Path
from typing import Any

from opencsi.acquisition.follower import Calibration
from opencsi.errors import FollowerError
from opencsi.parts.robot import MOTOR_TARGET_LIMIT, GroundReading


def check_targets(value: Any) -> tuple[int, int] | str:
    """``(left, right)`` as ints when ``value`` is two integer targets within ±500, else what is wrong."""
    try:
        left, right = value
    except (TypeError, ValueError):
        return f"returned {value!r}, not a pair (left, right) of targets"
    out = []
    for side, v in (("left", left), ("right", right)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            if isinstance(v, numbers.Real) and not math.isfinite(float(v)):
                return f"returned a {side} target of {v!r} (not a finite number)"
            return f"returned a {side} target of {v!r} ({type(v).__name__}, not an integer: round it)"
        if not -MOTOR_TARGET_LIMIT <= int(v) <= MOTOR_TARGET_LIMIT:
            return f"returned a {side} target of {int(v)}, outside ±{MOTOR_TARGET_LIMIT} (Thymio units)"
        out.append(int(v))
    return out[0], out[1]


#: this project's package folders (the twin and hardware layers are links in a checkout): frames in them
#: are not the user's code
_PACKAGE = Path(__file__).resolve().parent.parent
_OWN = tuple({_PACKAGE, *((_PACKAGE / sub).resolve() for sub in ("twin", "hardware"))})


def raised_at(follower: Any, exc: BaseException) -> str:
    """Where in the follower's code ``exc`` was raised: ``" at FILE:LINE in FUNC"``, or ``""``.

    The innermost traceback frame in the file that defines the follower's class; failing that (a
    follower that calls into a library of its own), the innermost frame outside this project's package.
    """
    frames = traceback.extract_tb(exc.__traceback__)
    try:
        own_file = Path(inspect.getfile(type(follower))).resolve()
    except (TypeError, OSError):
        own_file = None

    def _is(frame, pred) -> bool:
        try:
            return pred(Path(frame.filename).resolve())
        except OSError:
            return False

    pick = [f for f in frames if own_file is not None and _is(f, lambda p: p == own_file)]
    if not pick:
        pick = [f for f in frames if _is(f, lambda p: not any(p.is_relative_to(o) for o in _OWN))]
    if not pick:
        return ""
    f = pick[-1]
    return f" at {f.filename}:{f.lineno} in {f.name}"


class GuardedFollower:
    """A follower behind the guard: :meth:`reset` and :meth:`step` as the follower's, checked.

    Args:
        follower: the part.
        name: how messages name it (its spec).
    """

    def __init__(self, follower: Any, name: str) -> None:
        self.follower = follower
        self.name = name
        #: steps since the last reset
        self.steps = 0
        #: the time (s, the readings' clock) of the last reset: messages give times since it
        self.t0_s = 0.0

    def reset(self, calibration: Calibration, t0_s: float = 0.0) -> None:
        """The follower's ``reset``, checked; ``t0_s`` is the time of the line's start on the readings'
        clock (errors then give the line's time)."""
        self.steps = 0
        self.t0_s = float(t0_s)
        try:
            self.follower.reset(calibration)
        except Exception as exc:
            raise FollowerError(
                f"follower {self.name!r} raised in reset(){raised_at(self.follower, exc)}: "
                f"{type(exc).__name__}: {exc}"
            ) from exc

    def step(self, reading: GroundReading) -> tuple[int, int]:
        self.steps += 1
        try:
            value = self.follower.step(reading)
        except Exception as exc:
            raise FollowerError(
                f"{self._where(reading)} raised{raised_at(self.follower, exc)}: {type(exc).__name__}: {exc}"
            ) from exc
        if (
            type(value) is tuple
            and len(value) == 2
            and type(value[0]) is int
            and type(value[1]) is int
            and -MOTOR_TARGET_LIMIT <= value[0] <= MOTOR_TARGET_LIMIT
            and -MOTOR_TARGET_LIMIT <= value[1] <= MOTOR_TARGET_LIMIT
        ):
            return value  # the common case, checked without the general path's cost
        checked = check_targets(value)
        if isinstance(checked, str):
            raise FollowerError(f"{self._where(reading)} {checked}")
        return checked

    def _where(self, reading: GroundReading) -> str:
        return (
            f"follower {self.name!r} at step {self.steps} (t = {reading.t_s - self.t0_s:.2f} s, "
            f"reading {reading.left}, {reading.right})"
        )
