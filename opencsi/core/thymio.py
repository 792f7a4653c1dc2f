"""The Thymio II's dimensions, read once from ``assets/thymio/twin.toml`` (``[geometry]``), the single
place they are written (each with its source there). The config defaults, the twins, the odometry and the
calibration study take them from :data:`GEOMETRY`; a test checks ``assets/thymio/thymio.urdf`` against
them. Reading the file costs a ``tomllib`` parse of a few kB and imports no backend.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

from opencsi.core.paths import asset

TWIN_TOML = asset("thymio/twin.toml")


@dataclasses.dataclass(frozen=True)
class ThymioGeometry:
    """Metres, in the robot frame (x forward, y left, origin at the axle midpoint)."""

    wheel_radius_m: float
    axle_track_m: float
    ground_sensor_x_m: float
    ground_sensor_y_m: float
    caster_radius_m: float

    @property
    def axle_height_m(self) -> float:
        """The axle stands one wheel radius above the floor."""
        return self.wheel_radius_m


def load_geometry(path: Path = TWIN_TOML) -> ThymioGeometry:
    """The ``[geometry]`` table of ``twin.toml``."""
    with open(path, "rb") as f:
        table = tomllib.load(f)["geometry"]
    return ThymioGeometry(**{f.name: float(table[f.name]) for f in dataclasses.fields(ThymioGeometry)})


#: the Thymio II's geometry (``assets/thymio/twin.toml`` ``[geometry]``)
GEOMETRY = load_geometry()
