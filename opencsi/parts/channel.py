"""The channel seam: a channel model turns antenna positions (and times) into per-port frequency responses.

What it must do: hold ``room`` (the :class:`opencsi.twin.channel.geometry.Room` it simulates: survey area,
Radio Dots, box), ``n_ports`` (4 for the paper's cell) and ``fc_hz`` (the carrier, Hz), and answer
``frequency_response(positions_m [L, 3] metres, f_offset_hz [K] Hz, times_s [L] seconds or None) ->
[L, n_ports, K]`` complex64: the true channel, no noise, deterministic for given arguments. It only makes
frequency responses: srsLTE's estimator, noise, impairments and file faults above it are shared
(:class:`opencsi.twin.channel.twin.ChannelTwin`). Who calls it: the channel twin (the sim radio,
``opencsi generate``, the stand-in srsue, the room statistics), built by
:func:`opencsi.registry.make_channel_model` from ``[channel] model`` as ``Model(room=..., channel=...,
**params)``. The built-ins subclass :class:`opencsi.twin.channel.model.ChannelModel`. Its checker:
:func:`opencsi.testing.check_channel`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class ChannelModel(Protocol):
    """A channel model (see the module's doc); any object with these members is one."""

    room: Any
    n_ports: int
    fc_hz: float

    def frequency_response(self, positions_m: Any, f_offset_hz: Any, times_s: Any = None) -> Any:
        """``[L, n_ports, K]`` complex64 at ``positions_m`` ``[L, 3]`` m and ``f_offset_hz`` ``[K]`` Hz."""
