"""The follower seam: a line follower maps the two ground sensors' readings to both wheel targets.

What it must do: ``reset(calibration)`` once per line, with the start-up calibration's white and black
level per sensor (:class:`opencsi.acquisition.follower.Calibration`, ``prox.ground.delta`` units, 0..1023);
then ``step(reading) -> (left, right)`` every control period with a
:class:`~opencsi.parts.robot.GroundReading` (stamped by the rig's clock, seconds), returning two integer
Thymio motor targets within ±500 (≈0.33 mm/s per unit, docs/reference.md "Thymio II"). It only maps
readings to targets: the survey, the odometry's stops and the line watch stay around it
(:mod:`opencsi.acquisition.guard` checks each answer). Who calls it: the survey
(:mod:`opencsi.acquisition.survey`) and the workbench (``opencsi follow``), built by
:func:`opencsi.registry.build_follower` from ``[follower] kind``. Its checker:
:func:`opencsi.testing.check_follower`.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any

from opencsi.parts.declaration import Declaration, has_methods
from opencsi.parts.robot import GroundReading

#: bounds of the "no tape" level: never below 0.6 (a centred reading that dark is a calibration off the
#: tape's centre) nor above 0.97 (the noise of white readings)
GONE_LEVEL_MIN = 0.6
GONE_LEVEL_MAX = 0.97


@dataclasses.dataclass(frozen=True)
class Calibration:
    """White and black ``prox.ground.delta`` per sensor, ``(left, right)``, from the start-up calibration.

    ``centred`` is each sensor's normalised reading with the robot centred on the tape: how much of the tape
    a sensor sees there depends on the tape's width and the sensor's patch (0.6 in the twin with 19 mm
    tape, 0.9 in Aseba Playground's narrower patch), so the level at which "both white" means the tape is
    gone sits half way between it and white (:meth:`gone_level`), never at a fixed value.
    """

    white: tuple[float, float]
    black: tuple[float, float]
    centred: tuple[float, float] = (0.5, 0.5)

    def __post_init__(self) -> None:
        for i, side in enumerate(("left", "right")):
            if not self.white[i] - self.black[i] > 1.0:
                from opencsi.errors import SurveyError

                raise SurveyError(
                    f"{side} ground sensor calibration has white {self.white[i]} not above black "
                    f"{self.black[i]}: the sweep did not cross the tape; place the robot on it"
                )

    def gone_level(self) -> tuple[float, float]:
        """Per sensor, the normalised level above which it sees no tape (half way from centred to white)."""
        lv = [min(max(c + 0.5 * (1.0 - c), GONE_LEVEL_MIN), GONE_LEVEL_MAX) for c in self.centred]
        return lv[0], lv[1]

    def sees_no_tape(self, reading: GroundReading) -> bool:
        """Both sensors above their :meth:`gone_level`."""
        n = self.normalise(reading)
        g = self.gone_level()
        return n[0] > g[0] and n[1] > g[1]

    def normalise(self, reading: GroundReading) -> tuple[float, float]:
        """Readings as 0 (black) .. 1 (white) per sensor, clipped."""
        (b0, b1), (w0, w1) = self.black, self.white
        x0 = (reading.left - b0) / (w0 - b0)
        x1 = (reading.right - b1) / (w1 - b1)
        # (clamps as comparisons, not min/max calls: a follower normalises every 10 ms)
        return (
            1.0 if x0 > 1.0 else 0.0 if x0 < 0.0 else x0,
            1.0 if x1 > 1.0 else 0.0 if x1 < 0.0 else x1,
        )


class Follower(abc.ABC):
    """A line follower (see the module's doc). A class with ``reset`` and ``step`` is one without
    inheriting from it (``issubclass`` says so, as :mod:`collections.abc` does for ``Iterable``)."""

    @abc.abstractmethod
    def reset(self, calibration: Calibration) -> None:
        """Start a line with the start-up calibration (white and black per sensor)."""

    @abc.abstractmethod
    def step(self, reading: GroundReading) -> tuple[int, int]:
        """Both wheel targets, integer Thymio units within ±500, for the latest ground reading."""

    @classmethod
    def __subclasshook__(cls, other: type) -> Any:
        return has_methods(other, ("reset", "step")) if cls is Follower else NotImplemented


#: the follower kind: chosen by ``[follower] kind``, entry-point group ``opencsi.followers``
KIND = Declaration(
    "follower",
    {
        "pid": "opencsi.acquisition.follower:PidFollower",
        "original": "opencsi.acquisition.original:OriginalFollower",
        "careful": "opencsi.acquisition.careful:CarefulFollower",
    },
    "a class with reset(calibration) and step(reading) -> (left, right)",
    base="opencsi.parts.follower:Follower",
    checker="opencsi.testing.follower:check_follower",
    methods={"reset": ("calibration",), "step": ("reading",)},
)
