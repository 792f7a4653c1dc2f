"""The split seam: a protocol that divides a map's locations into train, validation and test splits.

The built-in protocols (the paper's random TP, holes and spacing; line-out and buffer) and the
:class:`~opencsi.experiments.splits.Split` value they return live in :mod:`opencsi.experiments.splits`;
this module is only the protocol, so the registry can check a plugin's class without importing the
experiments.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

#: the learning rate of the paper's networks on a split its protocol says nothing about: the paper's
#: random TP's (docs/reference.md §1.4)
SPLIT_DEFAULT_LR = 1e-2


class SplitProtocol(abc.ABC):
    """The split seam: a way of dividing a map's locations into train, validation and test.

    What it must do: :meth:`splits` returns the :class:`~opencsi.experiments.splits.Split` s of a map
    (one per disposition or group), location-disjoint, the same every time for the same map and scale
    (draw only from ``numpy.random.default_rng`` seeded by the disposition). Units: the positions of
    :class:`~opencsi.formats.locations.Locations`, metres.
    Who calls it: ``opencsi experiment NAME[:ARG]`` and ``opencsi benchmark --split NAME[:ARG]`` (through
    :func:`opencsi.registry.make_split`), once per map. Its checker: :func:`opencsi.testing.check_split`.

    A protocol is named like every part (a built-in short name, ``package.module:Name``,
    ``path/to/file.py:Name``, an entry point of the group ``opencsi.splits``); the text after the colon of
    ``NAME:ARG`` is its constructor's one argument (``spacing:50``: 50 cm). ``scale`` is the run's
    :class:`~opencsi.experiments.runner.Scale` (dispositions, seeds, snapshots, ...), for a protocol that
    sizes itself by it.
    """

    #: the protocol's name in results and reports (a plugin: its class name unless it sets one)
    name: ClassVar[str] = ""
    #: what ``NAME:ARG`` takes after the colon, for help and errors (``"a distance in cm"``); None: no
    #: argument. A benchmark cell is one value of it, so ``opencsi benchmark`` asks for it
    takes_arg: ClassVar[str | None] = None

    def __init__(self, arg: str | None = None) -> None:
        if arg is not None:
            raise ValueError(f"split {self.name!r} takes no value (got {arg!r})")
        self.arg = arg

    @property
    def label(self) -> str:
        """``NAME`` or ``NAME:ARG``, as the command line names it (leaderboard columns)."""
        return self.name if self.arg is None else f"{self.name}:{self.arg}"

    @abc.abstractmethod
    def splits(self, locs: Any, scale: Any, sha: str = "") -> list[Any]:
        """The splits of a map (empty, with a logged warning, when the map does not fit)."""

    def lr(self, split: Any) -> float:
        """The learning rate the paper's networks train with on ``split``: the paper's random TP's."""
        return SPLIT_DEFAULT_LR

    def seeds(self, scale: Any) -> int:
        """How many seeds a trained method runs on each split at ``scale``."""
        return int(scale.seeds)
