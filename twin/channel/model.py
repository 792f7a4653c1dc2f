"""The channel seam: a model turns antenna positions (and times) into per-port frequency responses.

``[channel] model`` names it: ``"image-source"`` (:class:`ImageSourceModel`, the default),
``"sionna-rt"`` (:class:`opencsi.twin.channel.sionna_rt.SionnaRtModel`, the optional extra ``sionna``) or a
plugin
spec (``package.module:Name``, ``path/to/file.py:Name``, an entry point of ``opencsi.channels``). The
model is built by :func:`opencsi.registry.make_channel_model` as ``Model(room=..., channel=..., **params)``
with the ``[channel]`` table's extra keys as its parameters. Everything above it (srsLTE's estimator,
noise, impairments, the per-port drift, the file faults: :class:`opencsi.twin.channel.twin.ChannelTwin`) is
shared by every model.

A model is any object with

* ``room``: the :class:`~opencsi.twin.channel.geometry.Room` it simulates (survey area, Dots, box);
* ``n_ports``: the number of antenna ports (4 for the paper's cell);
* ``fc_hz``: the carrier frequency;
* ``frequency_response(positions_m [L, 3], f_offset_hz [K], times_s [L] or None) -> [L, n_ports, K]``
  complex64, the true channel (no noise) at offsets from the carrier, deterministic for given arguments;

and optionally ``paths(positions_m) -> Paths`` (delay spread, K-factor and path statistics use it; a model
without it is measured from its frequency responses). :func:`opencsi.testing.check_channel` checks one.
"""

from __future__ import annotations

import numpy as np

from opencsi.config import ChannelConfig
from opencsi.config.channels import ImageSourceParams
from opencsi.parts import channel as seam
from opencsi.twin.channel import lte
from opencsi.twin.channel.geometry import Room
from opencsi.twin.channel.paths import Paths, cfr, compute_paths
from opencsi.twin.channel.people import DwellingPeople, People


class ChannelModel(seam.ChannelModel):
    """Base class of the built-in channel models (:class:`opencsi.parts.channel.ChannelModel` at the
    twin's carrier); a subclass implements :meth:`frequency_response`.

    Args:
        room: the room, Dots at their configured positions.
        channel: the ``[channel]`` section (antenna polarization, reflection order, ...).
    """

    def __init__(self, room: Room, channel: ChannelConfig) -> None:
        super().__init__(room, channel, lte.FC_HZ)


class ImageSourceModel(ChannelModel):
    """Image sources of the box room up to ``[channel] max_reflection_order``, the room's fixed
    scatterers, and penetration loss through its obstacles (:mod:`opencsi.twin.channel.paths`). Static: the
    response does not depend on the time.

    Args:
        room, channel: as :class:`ChannelModel`.
        blocking: paths through obstacles lose their penetration loss (False: obstacles are transparent,
            only their scatterers count).
        people: people walking through the room during the survey (:mod:`opencsi.twin.channel.people`); the
            response then depends on the time of each recording.
        person_loss_db, walking_speed_m_s, people_seed: their body loss, speed and seed.
        dwell_s: 0: the people keep walking (:class:`~opencsi.twin.channel.people.People`); above 0 they
            walk from spot to spot and stay at each for an exponential time of this mean
            (:class:`~opencsi.twin.channel.people.DwellingPeople`: an office in use).

    The ``[channel]`` table's other keys are these parameters (``people = 3`` beside ``model =
    "image-source"``), declared with their units and ranges in :class:`ImageSourceParams`.
    """

    #: the declared parameters, with units and ranges: the config parser checks the keys against it
    Params = ImageSourceParams

    def __init__(
        self,
        room: Room,
        channel: ChannelConfig,
        *,
        blocking: bool = True,
        people: int = 0,
        person_loss_db: float = 10.0,
        walking_speed_m_s: float = 1.0,
        people_seed: int = 0,
        dwell_s: float = 0.0,
    ) -> None:
        super().__init__(room, channel)
        self.blocking = bool(blocking)
        if people < 0 or person_loss_db < 0 or walking_speed_m_s < 0 or dwell_s < 0:
            raise ValueError("people, person_loss_db, walking_speed_m_s and dwell_s must be >= 0")
        self.people = None
        if people:
            kw = {"seed": people_seed, "speed_m_s": walking_speed_m_s, "loss_db": person_loss_db}
            if dwell_s > 0:
                self.people = DwellingPeople.draw(room, int(people), dwell_s=dwell_s, **kw)
            else:
                self.people = People.draw(room, int(people), **kw)

    def paths(
        self,
        positions_m: np.ndarray,
        times_s: np.ndarray | None = None,
        *,
        max_order: int | None = None,
        scatterers: bool | None = None,
    ) -> Paths:
        """Propagation paths to ``[L, 3]`` antenna positions (at ``times_s [L]``, when people walk)."""
        pos = self.check_positions(positions_m)
        moving = ()
        if self.people is not None:
            t = np.zeros(len(pos)) if times_s is None else np.asarray(times_s, dtype=np.float64)
            moving = self.people.boxes(t)
        return compute_paths(
            self.room,
            pos,
            fc_hz=self.fc_hz,
            max_order=self.channel.max_reflection_order if max_order is None else max_order,
            rx_polarization_deg=self.channel.rx_polarization_deg,
            scatterers=self.channel.scatterers if scatterers is None else scatterers,
            blocking=self.blocking,
            moving=moving,
        )

    def frequency_response(
        self, positions_m: np.ndarray, f_offset_hz: np.ndarray, times_s: np.ndarray | None = None
    ) -> np.ndarray:
        return cfr(self.paths(positions_m, times_s), f_offset_hz)
