"""The channel twin: room geometry, propagation paths, LTE estimation and impairments, file faults.

Entry points: :class:`opencsi.twin.channel.twin.ChannelTwin` and
:func:`opencsi.twin.channel.twin.generate_snapshots`
(streamed CSI for many positions); :class:`opencsi.twin.radio.SimRadio` (the twin's
:class:`~opencsi.parts.radio.Radio`).
"""
