"""Import paths that moved, kept for one release: importing one warns and hands over the new module.

0.2.0 gathered the seams into :mod:`opencsi.parts` and the lower layers into :mod:`opencsi.core` and
:mod:`opencsi.config` (``CHANGELOG.md`` lists every move). Each old path below still imports, as a thin
module that forwards every attribute to the new one, after a :class:`DeprecationWarning` naming it; the
old paths go in 0.3.0. Nothing here is imported until an old path is.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

#: old module -> the module that holds its names now
MOVED: dict[str, str] = {
    # 0.2.0, the floor plan: the package's root split into core/, config/, mission/ and the commands
    "opencsi.cli": "opencsi.commands.cli",
    "opencsi.config_doc": "opencsi.config.doc",
    "opencsi.config_io": "opencsi.config.toml_io",
    "opencsi.config_schema": "opencsi.config.schema",
    "opencsi.demo": "opencsi.mission.demo",
    "opencsi.demo_report": "opencsi.mission.page",
    "opencsi.experiments.sweep": "opencsi.core.executors",
    "opencsi.generate": "opencsi.acquisition.generate",
    "opencsi.gym": "opencsi.workbench.gym",
    "opencsi.lifecycle": "opencsi.core.lifecycle",
    "opencsi.paths": "opencsi.core.paths",
    "opencsi.plugins": "opencsi.parts.plugins",
    "opencsi.preprocessing.config": "opencsi.preprocessing.steps",
    "opencsi.preprocessing.store": "opencsi.preprocessing.run",
    "opencsi.progress": "opencsi.core.progress",
    "opencsi.report": "opencsi.plots.pages",
    "opencsi.rig": "opencsi.parts.rig",
    "opencsi.thymio_geometry": "opencsi.core.thymio",
    # 0.2.0, one declaration per kind: the seams and their value types in opencsi.parts
    "opencsi.core.rig": "opencsi.parts.rig",
    "opencsi.core.follower": "opencsi.parts.follower",
    "opencsi.core.localizer": "opencsi.parts.localizer",
    "opencsi.core.channel": "opencsi.parts.channel",
    "opencsi.core.split": "opencsi.parts.split",
    "opencsi.core.parts": "opencsi.parts.kinds",
    "opencsi.core.plugins": "opencsi.parts.plugins",
    "opencsi.core.painted": "opencsi.floors.painted",
    "opencsi.core.outputs": "opencsi.commands.outputs",
    "opencsi.formats.locations": "opencsi.parts.locations",
}


class _Forward(types.ModuleType):
    """An old path: every attribute is the new module's."""

    def __getattr__(self, name: str):
        return getattr(importlib.import_module(MOVED[self.__name__]), name)

    def __dir__(self) -> list[str]:
        return dir(importlib.import_module(MOVED[self.__name__]))


class _MovedFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old paths of :data:`MOVED` (and only those)."""

    def find_spec(self, fullname: str, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec):
        warnings.warn(
            f"{spec.name} moved to {MOVED[spec.name]} in opencsi 0.2.0; import that instead "
            "(the old path goes in 0.3.0)",
            DeprecationWarning,
            stacklevel=4,
        )
        return _Forward(spec.name)

    def exec_module(self, module) -> None:
        importlib.import_module(MOVED[module.__name__])  # the new module's own side effects (gym: register)


def install() -> None:
    """Put the finder on ``sys.meta_path`` once (``import opencsi`` does)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedFinder())
