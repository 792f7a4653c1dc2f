"""The channel seam: a channel model turns antenna positions (and times) into per-port frequency responses.

What it must do: hold ``room`` (the :class:`opencsi.twin.channel.geometry.Room` it simulates: survey area,
Radio Dots, box), ``n_ports`` (4 for the paper's cell) and ``fc_hz`` (the carrier, Hz), and answer
``frequency_response(positions_m [L, 3] metres, f_offset_hz [K] Hz, times_s [L] seconds or None) ->
[L, n_ports, K]`` complex64: the true channel, no noise, deterministic for given arguments. It only makes
frequency responses: srsLTE's estimator, noise, impairments and file faults above it are shared
(:class:`opencsi.twin.channel.twin.ChannelTwin`). Who calls it: the channel twin (the sim radio,
``opencsi generate``, the stand-in srsue, the room statistics), built by
:func:`opencsi.registry.make_channel_model` from ``[channel] model`` as ``Model(room=..., channel=...,
**params)``. The built-ins subclass :class:`ChannelModel` (through
:class:`opencsi.twin.channel.model.ChannelModel`). Its checker:
:func:`opencsi.testing.check_channel`.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

from opencsi.parts.declaration import Declaration, has_methods


class ChannelModel(abc.ABC):
    """A channel model (see the module's doc). The base holds ``room``, ``channel`` and ``fc_hz`` and
    checks positions against the room; a subclass implements :meth:`frequency_response`. Any class with
    ``frequency_response`` is one without inheriting from it (``issubclass`` says so).

    Args:
        room: the room, Dots at their configured positions.
        channel: the ``[channel]`` section (antenna polarization, reflection order, ...).
        fc_hz: the carrier frequency, Hz.
    """

    def __init__(self, room: Any, channel: Any, fc_hz: float) -> None:
        self.room = room
        self.channel = channel
        self.fc_hz = fc_hz

    @property
    def n_ports(self) -> int:
        """The room's antenna ports (4 for the paper's cell)."""
        return self.room.n_ports

    def check_positions(self, positions_m: np.ndarray) -> np.ndarray:
        """``[L, 3]`` float64 positions, or a ``ValueError`` naming the first one outside the room."""
        p = np.asarray(positions_m, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"positions_m must be [L, 3], got shape {p.shape}")
        inside = self.room.contains(p, margin_m=0.01)
        if not inside.all():
            raise ValueError(
                f"position {p[~inside][0].tolist()} is outside room {self.room.name!r} ({self.room.source})"
            )
        return p

    @abc.abstractmethod
    def frequency_response(
        self, positions_m: np.ndarray, f_offset_hz: np.ndarray, times_s: np.ndarray | None = None
    ) -> np.ndarray:
        """``[L, n_ports, K]`` complex64 at ``positions_m`` ``[L, 3]`` m and ``f_offset_hz`` ``[K]`` Hz from
        the carrier, at ``times_s`` ``[L]`` s (None: a static model's any time); deterministic."""

    @classmethod
    def __subclasshook__(cls, other: type) -> Any:
        return has_methods(other, ("frequency_response",)) if cls is ChannelModel else NotImplemented


#: the channel kind: chosen by ``[channel] model``, entry-point group ``opencsi.channels``
KIND = Declaration(
    "channel",
    {
        "image-source": "opencsi.twin.channel.model:ImageSourceModel",
        "sionna-rt": "opencsi.twin.channel.sionna_rt:SionnaRtModel",
    },
    "a channel model class: Name(room=..., channel=..., **params) with "
    "frequency_response(positions_m, f_offset_hz, times_s=None)",
    base="opencsi.parts.channel:ChannelModel",
    checker="opencsi.testing.channel:check_channel",
    methods={"frequency_response": ("positions_m", "f_offset_hz")},
    init_takes=("room", "channel"),
    params={
        "image-source": "opencsi.config.channels:ImageSourceParams",
        "sionna-rt": "opencsi.config.channels:SionnaRtParams",
    },
)
