"""Every kind of part that plugs in, collected from the kinds' own declarations.

Each kind is declared once, as ``KIND`` (a :class:`~opencsi.parts.declaration.Declaration`) in its seam
module: :mod:`~opencsi.parts.robot`, :mod:`~opencsi.parts.radio`, :mod:`~opencsi.parts.follower`,
:mod:`~opencsi.parts.localizer`, :mod:`~opencsi.parts.channel`, :mod:`~opencsi.parts.split`. This module
only gathers them, in :data:`SEAMS`' order (the order the docs list them): the registry, the config
parser, the CLI's choices, the checkers and the docs' lists of kinds are all derived from :data:`TABLES`.
A seventh kind is a new seam module with its ``KIND`` and one more entry in :data:`SEAMS`.

Pure data: reading it imports no backend. A built-in is ``name -> "module:Name"``, imported only when
chosen.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from types import MappingProxyType

from opencsi.parts.declaration import Declaration
from opencsi.parts.robot import SCHEMES, SIM_ROBOTS, robot_is_plugin

__all__ = ["SCHEMES", "SEAMS", "SIM_ROBOTS", "TABLES", "Declaration", "robot_is_plugin"]

#: the seam modules of :mod:`opencsi.parts`, one per kind, in the order the docs list the kinds
SEAMS: tuple[str, ...] = ("robot", "radio", "follower", "localizer", "channel", "split")

#: kind name -> its declaration
TABLES: Mapping[str, Declaration] = MappingProxyType(
    {d.name: d for d in (importlib.import_module(f"opencsi.parts.{m}").KIND for m in SEAMS)}
)
