"""What declares a kind of part: one :class:`Declaration` in the kind's seam module.

A declaration is pure data (strings, imported only when a part is asked for), so the config parser and
the CLI read it without importing any backend. The registry builds parts from it
(:func:`opencsi.registry.make`), :mod:`opencsi.parts.plugins` resolves specs against it, and
:mod:`opencsi.testing` finds each kind's checker in it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import MappingProxyType


def _frozen_map(value: Mapping | None) -> Mapping:
    return MappingProxyType(dict(value or {}))


@dataclasses.dataclass(frozen=True)
class Declaration:
    """One kind of part.

    Attributes:
        name: the kind's name (``"robot"``); its entry-point group is ``opencsi.<name>s``.
        builtins: built-in short name -> ``"module:Name"`` (``""``: a name that builds no part, such as
            the radio ``none``), in the order lists show them.
        what: what a part of this kind is, in words, for messages.
        base: ``"module:Name"`` of the seam's abstract base class: a subclass (or a class the base
            recognises by its methods, :meth:`abc.ABCMeta.__subclasshook__`) is a part of this kind.
        checker: ``"module:function"`` of the kind's checker in :mod:`opencsi.testing`.
        methods: the methods a part must have: name -> the positional parameters it is called with
            (after ``self``); ``None``: only subclasses of ``base`` serve.
        init_takes: keyword parameters the constructor must take, supplied by the project (``room``).
        given: what the project passes the constructor where it takes the name (``seed``, ``train``,
            ``clock``, ...); a config may not set these.
        from_config: built by the base class's ``from_config(config, ctx)`` hook (robot, radio) rather
            than by calling the class.
        params: built-in name -> ``"module:Name"`` of its declared parameters (a config-layer Table
            dataclass), so that reading a config never imports the part itself.
        registered: names given at run time (:func:`opencsi.parts.plugins.register`): tests, notebooks,
            a plugin's own set-up.
    """

    name: str
    builtins: Mapping[str, str]
    what: str
    base: str = ""
    checker: str = ""
    methods: Mapping[str, tuple[str, ...]] | None = None
    init_takes: tuple[str, ...] = ()
    given: tuple[str, ...] = ()
    from_config: bool = False
    params: Mapping[str, str] = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    registered: dict[str, str | object] = dataclasses.field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "builtins", _frozen_map(self.builtins))
        object.__setattr__(self, "params", _frozen_map(self.params))
        if self.methods is not None:
            object.__setattr__(self, "methods", _frozen_map(self.methods))

    @property
    def group(self) -> str:
        """The entry-point group installed plugins of this kind register under (``opencsi.robots``)."""
        return f"opencsi.{self.name}s"


def has_methods(cls: type, names: tuple[str, ...]) -> bool | type(NotImplemented):
    """For an ABC's ``__subclasshook__``: True when ``cls`` (or a class it inherits from) defines every
    method in ``names``, else ``NotImplemented`` (the normal subclass check decides), as
    :mod:`collections.abc` recognises an ``Iterable``."""
    for name in names:
        for klass in cls.__mro__:
            if name in klass.__dict__:
                if klass.__dict__[name] is None:
                    return NotImplemented
                break
        else:
            return NotImplemented
    return True
