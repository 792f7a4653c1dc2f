"""``check_radio``: does a :class:`~opencsi.parts.radio.Radio` keep the contract the survey relies on?

The contract (``docs/extending.md``, "The radio contract"):

- ``record(n, folder)`` writes ``ce.txt``, ``else.txt`` and ``info.txt`` into ``folder`` in the modified
  srsLTE's format (``docs/formats.md``; faults such as torn records are allowed, the project's reader
  resynchronises) and returns a :class:`~opencsi.parts.radio.Recording` of those paths, ``n`` and the rig
  clock's times; the files hold at least ``min_fraction`` of the ``n`` subframes asked for;
- files of those names already in the folder are replaced, not appended to;
- ``n`` must be a positive integer: 0, -1, 1.5 or True raise ``ValueError``;
- ``close()`` is safe twice and a closed radio refuses ``record`` with
  :class:`~opencsi.errors.LifecycleError`.

A check that fails raises :class:`~opencsi.testing.ContractError` naming the radio, the call and the value.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.errors import LifecycleError
from opencsi.parts.radio import Radio, Recording
from opencsi.parts.rig import Rig
from opencsi.testing import ContractError, door

#: a subframe lasts 1 ms (TS 36.211 §4.1; docs/reference.md §3)
SUBFRAME_S = 1e-3


def _fail(radio: Any, call: str, what: str) -> ContractError:
    return ContractError(f"radio {type(radio).__name__}: {call}: {what}")


def _check_files(radio: Radio, call: str, rec: Any, out: Path, n: int, min_fraction: float) -> None:
    from opencsi.formats.srsfiles import parse_ce, parse_else, parse_info

    if not isinstance(rec, Recording):
        raise _fail(radio, call, f"returned {rec!r}, not an opencsi.parts.radio.Recording")
    for name, path in (("ce", rec.ce_path), ("else", rec.else_path), ("info", rec.info_path)):
        if Path(path) != out / f"{name}.txt":
            raise _fail(radio, call, f"{name}_path = {path}, not {out / f'{name}.txt'}")
    if rec.n_subframes != n:
        raise _fail(radio, call, f"Recording.n_subframes = {rec.n_subframes}, not {n}")
    if not rec.t_end_s >= rec.t_start_s:
        raise _fail(radio, call, f"t_end_s {rec.t_end_s} is before t_start_s {rec.t_start_s}")
    ce = parse_ce(rec.ce_path)
    if len(ce) == 0:
        raise _fail(radio, call, f"{rec.ce_path} holds no ce record ({ce.report})")
    got = len(np.unique(ce.tti))
    if got < min_fraction * n:
        raise _fail(radio, call, f"{rec.ce_path} holds {got} subframes (distinct TTIs) of the {n} asked for")
    for parse, path in ((parse_else, rec.else_path), (parse_info, rec.info_path)):
        records = parse(path)
        if len(records) == 0:
            raise _fail(radio, call, f"{path} holds no record ({records.report})")


def check_radio(
    rig_or_radio: Rig | Radio | str | type,
    *,
    n_subframes: int = 20,
    out_dir: Path | str | None = None,
    min_fraction: float = 0.9,
    close: bool = True,
) -> None:
    """Exercise a radio's contract; raise :class:`~opencsi.testing.ContractError` on the first breach.

    Args:
        rig_or_radio: a :class:`~opencsi.parts.rig.Rig` with a radio, a :class:`~opencsi.parts.radio.Radio`,
            or a built-in name, a spec (``"myradio.py:MyRadio"``) or a Radio class, built into a rig on the
            default config (the PyBullet twin's robot and clock).
        n_subframes: how many subframes to record in each of the two recordings.
        out_dir: where to record (a temporary folder by default, removed after).
        min_fraction: the share of the asked subframes the files must hold at least (a radio with faults
            loses some to torn records; a real srsue hands over more than asked).
        close: finish by closing the radio (it is unusable after).
    """
    if isinstance(rig_or_radio, str | type):
        with door.default_rig("radio", rig_or_radio, "check_radio") as built:
            check_radio(
                built, n_subframes=n_subframes, out_dir=out_dir, min_fraction=min_fraction, close=close
            )
        return
    radio = rig_or_radio.radio if isinstance(rig_or_radio, Rig) else rig_or_radio
    if not isinstance(radio, Radio):
        raise ContractError(
            f"check_radio: {radio!r} is neither a Rig with a radio, a Radio, a radio spec nor a Radio "
            "class (opencsi.parts.radio.Radio)"
        )
    if radio.closed:
        raise _fail(radio, "closed", "the radio is closed before the check")
    if out_dir is None:
        with tempfile.TemporaryDirectory(prefix="check_radio-") as tmp:
            _check(radio, Path(tmp), n_subframes, min_fraction, close)
    else:
        _check(radio, Path(out_dir), n_subframes, min_fraction, close)


def _check(radio: Radio, base: Path, n: int, min_fraction: float, close: bool) -> None:
    _check_bad_counts(radio, base)
    first = base / "first"
    rec = radio.record(n, first, recording_id=0)
    _check_files(radio, f"record({n}, {first})", rec, first, n, min_fraction)
    _check_replaces(radio, first, rec, n, min_fraction)
    if close:
        _check_closing(radio, base, n)


def _check_bad_counts(radio: Radio, base: Path) -> None:
    """0, -1, 1.5 and True subframes are each a ``ValueError``."""
    for bad in (0, -1, 1.5, True):
        try:
            radio.record(bad, base / "bad")
        except ValueError:
            continue
        except Exception as exc:
            raise _fail(
                radio, f"record({bad!r}, ...)", f"raised {type(exc).__name__}, not ValueError"
            ) from exc
        raise _fail(radio, f"record({bad!r}, ...)", "accepted it; n_subframes must be a positive integer")


def _check_replaces(radio: Radio, folder: Path, rec: Any, n: int, min_fraction: float) -> None:
    """A second recording into the same folder replaces the three files.

    They are marked first, so that a radio that appends (or leaves a file alone) shows the mark. Sizes
    prove nothing: a real-time radio such as srsue records what arrives until it is stopped, and a
    deterministic one repeats its first subframes.
    """
    sentinel = b"check_radio: left over from before this recording\n"
    firsts = {}
    for p in (rec.ce_path, rec.else_path, rec.info_path):
        firsts[p.name] = p.read_bytes()
        p.write_bytes(sentinel)
    call = f"record({n}, {folder}) again"
    rec2 = radio.record(n, folder, recording_id=1)
    _check_files(radio, call, rec2, folder, n, min_fraction)
    for p in (rec2.ce_path, rec2.else_path, rec2.info_path):
        with p.open("rb") as fh:
            if fh.read(len(sentinel)) == sentinel:
                raise _fail(
                    radio,
                    call,
                    f"{p.name} still starts with what the folder held before: a recording replaces the "
                    "files of a folder, it does not append to them",
                )
        # a radio that carries its last recording over: the new file is the old one and more. Not for a
        # real-time radio (``Radio.realtime``), whose recordings vary in length and may repeat the same
        # subframes from the start
        size, before = p.stat().st_size, firsts[p.name]
        if not getattr(radio, "realtime", False) and size >= 1.8 * len(before):
            if p.read_bytes().startswith(before):
                raise _fail(
                    radio,
                    call,
                    f"{p.name} grew from {len(before)} to {size} B and starts with the last recording: a "
                    "recording replaces the files of a folder, it does not append",
                )


def _check_closing(radio: Radio, base: Path, n: int) -> None:
    """``close()`` is safe twice and a closed radio refuses ``record`` with ``LifecycleError``."""
    radio.close()
    if not radio.closed:
        raise _fail(radio, "close()", "radio.closed is False after close()")
    try:
        radio.close()
    except Exception as exc:
        raise _fail(radio, "close() twice", f"raised {type(exc).__name__}: {exc}") from exc
    try:
        radio.record(n, base / "closed")
    except LifecycleError:
        return
    except Exception as exc:
        raise _fail(
            radio, "record() after close()", f"raised {type(exc).__name__}, not LifecycleError"
        ) from exc
    raise _fail(radio, "record() after close()", "worked; a closed radio must refuse work")
