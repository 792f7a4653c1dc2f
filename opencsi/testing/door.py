"""The checkers' one front door: a built-in name, a spec, a class or an instance, made into a part.

Every ``check_*`` of :mod:`opencsi.testing` takes its part the same four ways. A name or spec is built as a
run builds it (:func:`opencsi.registry.make`, on the default config); a class is built with its defaults;
an instance is taken as it is, once it is seen to be of its kind. Whatever stops a part from being built
(an unknown name, a missing file, a class of another kind, a constructor that refuses) is a
:class:`~opencsi.testing.ContractError` that names the part as the caller wrote it.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Iterator
from typing import Any

from opencsi.config import Config
from opencsi.errors import OpenCSIError
from opencsi.parts import plugins
from opencsi.parts.rig import Rig
from opencsi.testing import ContractError


def label_of(part: Any) -> str:
    """How a message names a part: the spec as written, a class's name, an instance's class name."""
    if isinstance(part, str):
        return repr(part)
    if isinstance(part, type):
        return part.__qualname__
    return type(part).__qualname__


def build(kind_name: str, checker: str, part: Any, builder: Callable[[Any], Any]) -> Any:
    """``part`` built by ``builder`` when it is a name, spec or class, else ``part`` itself; an instance
    not of the kind, or a part that cannot be built, is a :class:`ContractError` naming it."""
    if not isinstance(part, str | type):
        base = plugins.load_object(plugins.kind(kind_name).base)
        if not isinstance(part, base):
            raise ContractError(
                f"{checker}: {part!r} is neither a {kind_name} spec, a {kind_name} class nor a "
                f"{kind_name} ({plugins.kind(kind_name).what})"
            )
        return part
    try:
        return builder(part)
    except (OpenCSIError, TypeError, ValueError) as exc:
        raise ContractError(f"{checker}: {kind_name} {label_of(part)} cannot be built: {exc}") from exc


@contextlib.contextmanager
def spec_for(kind_name: str, part: str | type) -> Iterator[str]:
    """A spec naming ``part``: the spec itself, or a class registered under a passing name."""
    if isinstance(part, str):
        yield part
        return
    name = f"check-{kind_name}-{part.__module__}.{part.__qualname__}"
    plugins.register(kind_name, name, part)
    try:
        yield name
    finally:
        plugins.unregister(kind_name, name)


@contextlib.contextmanager
def default_rig(kind_name: str, part: str | type, checker: str) -> Iterator[Rig]:
    """A rig on the default config (the PyBullet twin) around a robot or a radio named by a spec or a
    class: the robot alone (no radio) for a robot, the twin's robot for a radio. Closed afterwards."""
    from opencsi.registry import make_rig

    config = Config()
    with spec_for(kind_name, part) as spec:
        if kind_name == "robot":
            config = dataclasses.replace(
                config,
                robot=dataclasses.replace(config.robot, kind=spec),
                radio=dataclasses.replace(config.radio, kind="none"),
            )
        else:
            config = dataclasses.replace(config, radio=dataclasses.replace(config.radio, kind=spec))
        rig = build(kind_name, checker, part, lambda _: make_rig(config))
    try:
        yield rig
    finally:
        rig.close()
