"""Building materials of the channel twin: ITU-R P.2040-1 Table 3 and their complex permittivity.

``eta' = a f^b``, ``sigma = c f^d`` with f in GHz, ``eta'' = 17.98 sigma / f`` (ITU-R P.2040-1 §5). Read by
the room geometry (walls, furniture) and the mesh scenes (a mesh named after its material).
"""

from __future__ import annotations

from opencsi.errors import ConfigError

#: ITU-R P.2040-1 Table 3: name -> (a, b, c, d); valid 1-10 GHz for most entries (metal: perfect conductor).
ITU_P2040_MATERIALS: dict[str, tuple[float, float, float, float]] = {
    "vacuum": (1.0, 0.0, 0.0, 0.0),
    "concrete": (5.24, 0.0, 0.0462, 0.7822),
    "brick": (3.91, 0.0, 0.0238, 0.16),
    "plasterboard": (2.73, 0.0, 0.0085, 0.9395),
    "wood": (1.99, 0.0, 0.0047, 1.0718),
    "glass": (6.31, 0.0, 0.0036, 1.3394),
    "ceiling_board": (1.48, 0.0, 0.0011, 1.0750),
    "chipboard": (2.58, 0.0, 0.0217, 0.7800),
    "floorboard": (3.66, 0.0, 0.0044, 1.3515),
    "metal": (1.0, 0.0, 1e7, 0.0),
}


def relative_permittivity(material: str, f_hz: float) -> complex:
    """Complex relative permittivity ``eta' - j eta''`` of an ITU-R P.2040 material at ``f_hz``."""
    try:
        a, b, c, d = ITU_P2040_MATERIALS[material]
    except KeyError:
        known = ", ".join(sorted(ITU_P2040_MATERIALS))
        raise ConfigError(f"unknown material {material!r}; known materials: {known}") from None
    f_ghz = f_hz / 1e9
    return complex(a * f_ghz**b, -17.98 * c * f_ghz**d / f_ghz)
