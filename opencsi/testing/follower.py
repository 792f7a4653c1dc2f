"""``check_follower``: the contract of a line follower (Gymnasium's ``check_env`` is the model).

A follower has ``reset(calibration)`` and ``step(reading) -> (left, right)``: two integer Thymio targets
within ±500 (``docs/reference.md``, "Thymio II"). The checker drives it through readings a robot on a tape
produces (centred, the tape to either side, all black, all white, the sensors' extremes 0 and 1023, time
stamps every 10 ms and after a pause) and raises :class:`~opencsi.testing.ContractError` naming the
follower, the call and the value when

- a call raises, or ``step`` returns anything but two ints within ±500 (NaN, floats, numpy floats, one
  value, ``None``);
- it does not steer towards the tape from both sides: with the tape to the right (left sensor on white,
  right on black) it must turn right (``left > right``) within the reading's steps, and with the tape to
  the left turn left; one that turns away, or never turns (a constant ``(100, 100)``), fails;
- it is not repeatable: after ``reset`` with the same calibration, the same readings must give the same
  targets (the twin's runs are seeded; a follower that keeps hidden randomness breaks that).

It calls ``step`` at least :data:`LONG_CALLS` times after one ``reset`` (the readings over and over, 10 s
of a 10 ms loop), so a fault that comes after a thousand calls passes it; one that comes later still
(a line runs tens of thousands of steps) is the workbench's guard's to catch.
"""

from __future__ import annotations

from typing import Any

from opencsi.acquisition.follower import Calibration
from opencsi.acquisition.guard import check_targets
from opencsi.config import Config
from opencsi.parts.robot import GroundReading
from opencsi.registry import build_follower, make
from opencsi.testing import ContractError, door

#: a calibration like the twin's start-up one (white and black per sensor, docs/reference.md §2 levels)
CALIBRATION = Calibration(white=(760.0, 830.0), black=(80.0, 95.0), centred=(0.6, 0.6))
PERIOD_S = 0.01
#: the least ``step`` calls after one reset (:func:`check_follower`'s long run)
LONG_CALLS = 1000


def _readings(cal: Calibration) -> list[tuple[str, int, int]]:
    w, b = cal.white, cal.black
    mid = [int(b[i] + cal.centred[i] * (w[i] - b[i])) for i in (0, 1)]
    return [
        ("centred on the tape", mid[0], mid[1]),
        ("tape to the right (left sensor on white)", int(w[0]), int(b[1])),
        ("tape to the left (right sensor on white)", int(b[0]), int(w[1])),
        ("both on black", int(b[0]), int(b[1])),
        ("both on white (no tape)", int(w[0]), int(w[1])),
        ("sensor minimum", 0, 0),
        ("sensor maximum", 1023, 1023),
        ("centred again", mid[0], mid[1]),
    ]


def _name(follower: Any) -> str:
    return type(follower).__qualname__


def _call(follower: Any, what: str, fn, *args) -> Any:
    try:
        return fn(*args)
    except Exception as exc:
        raise ContractError(f"{_name(follower)}.{what} raised {type(exc).__name__}: {exc}") from exc


def _run(
    follower: Any, cal: Calibration, seq: list[tuple[str, int, int]], repeat: int
) -> list[tuple[int, int]]:
    _call(follower, "reset(calibration)", follower.reset, cal)
    out, t, n = [], 0.0, 0
    for what, left, right in seq:
        for _ in range(repeat):
            n += 1
            t += PERIOD_S
            value = _call(follower, f"step() #{n} ({what})", follower.step, GroundReading(left, right, t))
            checked = check_targets(value)
            if isinstance(checked, str):
                raise ContractError(
                    f"{_name(follower)}.step() #{n} ({what}, reading {left}, {right}) {checked}"
                )
            out.append(checked)
        t += 0.5 if what == "both on white (no tape)" else 0.0  # a pause, as at a survey stop
    return out


def _build(follower: str | type) -> Any:
    """A follower from a spec (built as ``[follower] kind`` builds it, on the default config) or a class
    (built with its defaults)."""
    if isinstance(follower, str):
        return build_follower(Config(), kind=follower)
    return make("follower", follower, where="check_follower")


def check_follower(follower: Any, calibration: Calibration | None = None, repeat: int = 10) -> None:
    """Check a follower (a spec, a class or a built one) against its kind's contract (see the module);
    returns ``None`` or raises :class:`ContractError`. ``repeat``: steps per reading (the sensors update
    every 10th host step)."""
    follower = door.build("follower", "check_follower", follower, _build)
    cal = calibration or CALIBRATION
    seq = _readings(cal)
    first = _run(follower, cal, seq, repeat)
    again = _run(follower, cal, seq, repeat)
    _run(follower, cal, seq * -(-LONG_CALLS // (len(seq) * repeat)), repeat)  # the long run: answers checked
    if first != again:
        k = next(i for i, (a, b) in enumerate(zip(first, again, strict=True)) if a != b)
        raise ContractError(
            f"{_name(follower)}: not repeatable: step #{k + 1} gave {first[k]} the first time and {again[k]} "
            "after reset() with the same calibration and readings"
        )
    for idx, sign in ((1, 1), (2, -1)):
        what = seq[idx][0]
        # the follower's answers while that reading holds (after the first step: a follower may act on the
        # previous reading, as the original's host loop did)
        steps = first[idx * repeat + 1 : (idx + 1) * repeat]
        turn = [sign * (lt - rt) for lt, rt in steps]
        towards = "right" if sign > 0 else "left"
        if steps and max(turn) < 0:
            raise ContractError(
                f"{_name(follower)}.step() steers the wrong way with the {what}: targets {steps[-1]} turn it "
                f"{'left' if sign > 0 else 'right'}, away from the tape"
            )
        if steps and max(turn) == 0:
            raise ContractError(
                f"{_name(follower)}.step() does not steer towards the tape with the {what}: targets "
                f"{steps[-1]} for {len(steps)} steps never turn it {towards}"
            )
