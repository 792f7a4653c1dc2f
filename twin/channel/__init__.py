"""The channel twin: room geometry, propagation paths, LTE estimation and impairments, file faults.

Entry points: :class:`twin.channel.twin.ChannelTwin` and :func:`twin.channel.twin.generate_snapshots`
(streamed CSI for many positions); :class:`twin.radio.SimRadio` (the twin's :class:`~opencsi.rig.Radio`).
"""
