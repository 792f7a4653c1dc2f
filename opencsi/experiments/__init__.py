"""Experiments: split protocols by location (the paper's and honest ones), tasks, the runner, verdicts,
the benchmark and its leaderboard.

It stands on localization, preprocessing, formats, the registry (parts by name) and the core; the
workbench, the checkers, the demo and the commands stand on it. The names below are light constants (the
CLI offers them without importing numpy or torch), read from the part-name tables of
:mod:`opencsi.parts.kinds`.
"""

from opencsi.parts.kinds import TABLES as _TABLES

#: the built-in split protocols ``opencsi experiment`` and ``opencsi benchmark --split`` run
EXPERIMENTS = tuple(_TABLES["split"].builtins)
#: every built-in localization method (see :mod:`opencsi.localization.methods`)
ALL_METHODS = tuple(_TABLES["localizer"].builtins)
#: the literature's methods (:mod:`opencsi.localization.literature`)
LITERATURE_METHODS = ("horus", "confi", "deepfi", "wknn", "gp")
