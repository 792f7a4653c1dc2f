"""The radio seam: record N consecutive 1 ms subframes into a folder as the modified srsLTE's three files.

What it must do: :meth:`Radio.record` writes ``ce.txt``, ``else.txt`` and ``info.txt`` (docs/formats.md
§1, faults such as torn records included) and returns a :class:`Recording`. A backend subclasses
:class:`Radio` and overrides one hook, ``_record``; the base checks the count, replaces old files, stamps
the recording with the rig's clock and owns the lifecycle. Who calls it: the survey, once per stop, through
a :class:`~opencsi.parts.rig.Rig` built by :func:`opencsi.registry.make_rig` from ``[radio] kind``. Its
checker: :func:`opencsi.testing.check_radio`.
"""

from __future__ import annotations

import abc
import dataclasses
from pathlib import Path
from typing import Any, ClassVar

from opencsi.core.lifecycle import Closeable
from opencsi.errors import RadioError
from opencsi.parts.clock import BuildContext, Clock, construct_from_context
from opencsi.parts.declaration import Declaration


@dataclasses.dataclass(frozen=True, slots=True)
class Recording:
    """The three files the modified srsLTE UE wrote for one stop, and when."""

    ce_path: Path
    else_path: Path
    info_path: Path
    n_subframes: int
    t_start_s: float
    t_end_s: float


class Radio(Closeable, abc.ABC):
    """Records consecutive 1 ms subframes into a folder as the modified srsLTE's three files."""

    FILES = ("ce.txt", "else.txt", "info.txt")
    #: True for a radio that records what arrives in real time until it is stopped (srsue): a recording
    #: may hold more subframes than asked for, and checks of a recording's size allow for it
    realtime: ClassVar[bool] = False
    #: what :meth:`from_config` passes the constructor itself, by name, from the :class:`BuildContext`
    #: (``"clock"``, ``"world"``, ``"robot"``, ``"channel"``); a config cannot set these
    FROM_CONFIG_GIVES: ClassVar[tuple[str, ...]] = ("clock",)
    #: True for a radio that measures through the channel model: ``make_rig`` builds the model
    #: ``[channel]`` names and hands it over as ``BuildContext.channel``
    USES_CHANNEL: ClassVar[bool] = False

    def __init__(self, clock: Clock) -> None:
        self.clock = clock

    @classmethod
    def from_config(cls, config: Any, ctx: BuildContext) -> Radio:
        """Build the radio a :class:`~opencsi.config.Config` describes (``ctx.robot`` is the rig's robot).

        The default calls ``cls(clock=..., **params)`` with the ``[radio]`` table's extra keys, plus the
        rig's robot (or world) where the class lists ``"robot"`` (``"world"``) in :attr:`FROM_CONFIG_GIVES`.
        """
        return construct_from_context(cls, config, ctx, "radio")

    def record(self, n_subframes: int, out_dir: Path | str, *, recording_id: int | None = None) -> Recording:
        """Record ``n_subframes`` into ``out_dir/ce.txt``, ``else.txt`` and ``info.txt``.

        Existing files of those names in ``out_dir`` are replaced. ``recording_id`` is a stable label of
        this recording (the survey passes the location id); a twin seeds the recording's noise and faults
        from it, so that a resumed survey records exactly what an uninterrupted one would have.
        """
        self._check_open("record")
        if isinstance(n_subframes, bool) or not isinstance(n_subframes, int) or n_subframes <= 0:
            raise ValueError(f"n_subframes must be a positive integer, got {n_subframes!r}")
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for name in self.FILES:
            (out / name).unlink(missing_ok=True)
        t0 = self.clock.now()
        self._record(n_subframes, out, recording_id)
        t1 = self.clock.now()
        missing = [name for name in self.FILES if not (out / name).is_file()]
        if missing:
            raise RadioError(f"{type(self).__name__} did not write {', '.join(missing)} in {out}")
        return Recording(out / "ce.txt", out / "else.txt", out / "info.txt", n_subframes, t0, t1)

    @abc.abstractmethod
    def _record(self, n_subframes: int, out_dir: Path, recording_id: int | None) -> None:
        """Hook: write the three files of ``n_subframes`` subframes into ``out_dir`` (``recording_id``: the
        stable label :meth:`record` was given, or None)."""


#: the radio kind: chosen by ``[radio] kind`` (``none``: a rig that only drives), entry-point group
#: ``opencsi.radios``
KIND = Declaration(
    "radio",
    {"sim": "opencsi.twin.radio:SimRadio", "srsue": "opencsi.hardware.srsue:SrsueRadio", "none": ""},
    "an opencsi.parts.radio.Radio subclass",
    base="opencsi.parts.radio:Radio",
    checker="opencsi.testing.radio:check_radio",
    given=("clock", "world", "robot", "channel"),
    from_config=True,
)
