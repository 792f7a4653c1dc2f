"""The follower seam: a line follower maps the two ground sensors' readings to both wheel targets.

What it must do: ``reset(calibration)`` once per line, with the start-up calibration's white and black
level per sensor (:class:`opencsi.acquisition.follower.Calibration`, ``prox.ground.delta`` units, 0..1023);
then ``step(reading) -> (left, right)`` every control period with a
:class:`~opencsi.core.rig.GroundReading` (stamped by the rig's clock, seconds), returning two integer
Thymio motor targets within ±500 (≈0.33 mm/s per unit, docs/reference.md "Thymio II"). It only maps
readings to targets: the survey, the odometry's stops and the line watch stay around it
(:mod:`opencsi.acquisition.guard` checks each answer). Who calls it: the survey
(:mod:`opencsi.acquisition.survey`) and the workbench (``opencsi follow``), built by
:func:`opencsi.registry.build_follower` from ``[follower] kind``. Its checker:
:func:`opencsi.testing.check_follower`.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from opencsi.core.rig import GroundReading


@runtime_checkable
class Follower(Protocol):
    """A line follower (see the module's doc); any class with these two methods is one."""

    def reset(self, calibration: Any) -> None:
        """Start a line with the start-up calibration (white and black per sensor)."""

    def step(self, reading: GroundReading) -> tuple[int, int]:
        """Both wheel targets, integer Thymio units within ±500, for the latest ground reading."""
