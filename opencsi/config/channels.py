"""The declared keyword parameters of the built-in channel models: more keys of ``[channel]``.

They live in the config layer so that reading a config checks them (type, range, a typo named with the
keys accepted) without importing the model (:data:`opencsi.parts.kinds.TABLES` names them); each model class
points at its own as ``Params``.
"""

from __future__ import annotations

import dataclasses

from opencsi.config.schema import Table, key


@dataclasses.dataclass(frozen=True)
class ImageSourceParams(Table):
    """The keyword parameters of ``ImageSourceModel``: more keys of ``[channel]``, checked (type and range)
    when the config is read."""

    #: paths through obstacles lose their penetration loss (false: obstacles are transparent, only their
    #: scatterers count)
    blocking: bool = True
    #: people walking through the room during the survey (twin/channel/people.py; the paper's 3983 stops
    #: took two working days, docs/reference.md §1); the response then depends on the time
    people: int = key(0, unit="1", ge=0, le=100)
    #: loss of a path segment through a person: about 10 dB at 2 GHz, an assumption standing for the
    #: 5-15 dB body shadowing of the literature (twin/channel/people.py)
    person_loss_db: float = key(10.0, unit="dB", ge=0.0, le=60.0)
    #: walking speed of the people (1 m/s: an assumption, an unhurried walk through an office)
    walking_speed_m_s: float = key(1.0, unit="m/s", ge=0.0, le=10.0)
    #: seed of the people's start positions and directions (not ``[channel] seed``: geometry, not noise)
    people_seed: int = key(0, unit="1", ge=0)
    #: 0: the people keep walking; above 0 they walk from spot to spot and stay at each for an exponential
    #: time of this mean (an office in use: twin/channel/people.py, ``DwellingPeople``)
    dwell_s: float = key(0.0, unit="s", ge=0.0, le=86_400.0)


@dataclasses.dataclass(frozen=True)
class SionnaRtParams(Table):
    """The keyword parameters of ``SionnaRtModel``: more keys of ``[channel]``, checked (type and range)
    when the config is read. (Its solver ``seed`` is not
    one: ``[channel] seed`` is the noise's.)"""

    #: interactions per path; unset: ``[channel] max_reflection_order``, at most 6
    max_depth: int | None = key(None, unit="1", ge=0, le=12)
    #: trace diffuse reflections (with ``scattering_coefficient`` > 0)
    diffuse_reflection: bool = False
    #: Sionna's scattering coefficient S of every material (0: specular only)
    scattering_coefficient: float = key(0.0, unit="1", ge=0.0, le=1.0)
    #: trace (wedge) diffraction
    diffraction: bool = False
    #: rays shot from each Dot to find path candidates
    samples_per_src: int = key(200_000, unit="1", ge=1, le=100_000_000)
    #: slab thickness of every material: 10 m makes a lossy slab reflect as the image-source half-space
    thickness_m: float = key(10.0, unit="m", gt=0.0, le=1000.0)
