"""A part's keyword parameters, checked by name and annotated type before it is built, and the build.

Below the part-name tables on purpose: a seam's base class (a robot's ``from_config``) builds with
:func:`construct` without importing the tables of every kind.
"""

from __future__ import annotations

import builtins
import collections.abc
import dataclasses
import difflib
import inspect
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

from opencsi.errors import ConfigError


class PluginError(ConfigError):
    """A part's spec cannot be resolved or its parameters do not fit; the message says which and why."""


def parameters_of(factory: Callable) -> tuple[dict[str, inspect.Parameter], bool]:
    """The keyword parameters ``factory`` takes (name -> Parameter), and whether it takes ``**kwargs``."""
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # pragma: no cover - builtins without signatures
        return {}, True
    params: dict[str, inspect.Parameter] = {}
    var_kw = False
    for name, p in sig.parameters.items():
        if p.kind is p.VAR_KEYWORD:
            var_kw = True
        elif p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
            params[name] = p
    return params, var_kw


def check_params(
    factory: Callable,
    params: Mapping[str, Any],
    *,
    where: str,
    reserved: tuple[str, ...] = (),
) -> None:
    """Raise a :class:`PluginError` naming the first key of ``params`` that ``factory`` does not take.

    ``where`` is the config table the keys come from (``"sim.toml: follower"``); ``reserved`` are
    parameters the project passes itself (a clock, a world), which a config may not set.
    """
    accepted, var_kw = parameters_of(factory)
    names = [n for n in accepted if n not in reserved and n != "self"]
    for key in params:
        if key in reserved:
            raise PluginError(f"{where}.{key}: set by the project, not by the config")
        if key not in accepted and not var_kw:
            close = difflib.get_close_matches(key, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise PluginError(
                f"{where}.{key}: not a parameter of {_qualname(factory)}{hint}; "
                f"its parameters: {', '.join(names) or '(none)'}"
            )
    missing = [
        n
        for n, p in accepted.items()
        if p.default is p.empty and n not in params and n not in reserved and n != "self"
    ]
    if missing:
        raise PluginError(f"{where}.{missing[0]}: missing required parameter of {_qualname(factory)}")
    check_param_types(factory, params, where=where, reserved=reserved)


def _annotations(factory: Callable) -> dict[str, Any]:
    """The constructor's (or function's) resolved annotations (``typing.get_type_hints``); where one of
    them does not resolve (a plugin's annotation may name a type it imports only for type checkers), the
    plain names among them are looked up and the rest left out."""
    target = factory.__init__ if isinstance(factory, type) else factory
    try:
        return typing.get_type_hints(target)
    except Exception:
        raw = getattr(target, "__annotations__", {}) or {}
        out = {}
        glb = getattr(target, "__globals__", {})
        for name, ann in raw.items():
            if isinstance(ann, str):  # only a plain name is looked up (nothing is evaluated)
                if not ann.isidentifier():
                    continue
                if ann in glb:
                    ann = glb[ann]
                elif hasattr(builtins, ann):
                    ann = getattr(builtins, ann)
                else:
                    continue
            out[name] = ann
        return out


def _fits(value: Any, tp: Any) -> bool | None:
    """Whether a config value (a TOML value: bool, int, float, str, list, table) fits an annotation:
    True, False, or None where the annotation is not one a config value can be judged against (a class of
    the part's own, which it may build from the value)."""
    if tp is Any or tp is inspect.Parameter.empty:
        return True
    if tp is None or tp is type(None):
        return value is None
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is typing.Union or origin is types.UnionType:
        verdicts = [_fits(value, a) for a in args]
        return True if any(v is True for v in verdicts) else None if None in verdicts else False
    if origin is typing.Literal:
        return value in args
    if origin is typing.Annotated:
        return _fits(value, args[0])
    if tp is bool:
        return isinstance(value, bool)
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if tp is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if tp is str:
        return isinstance(value, str)
    if tp in (list, tuple) or origin in (list, tuple, collections.abc.Sequence):
        if not isinstance(value, (list, tuple)):
            return False
        item = args[0] if args and (origin is not tuple or (len(args) == 2 and args[1] is Ellipsis)) else None
        if item is not None:
            verdicts = [_fits(v, item) for v in value]
            return False if False in verdicts else True if all(verdicts) else None
        return True
    if tp is dict or origin in (dict, collections.abc.Mapping):
        return isinstance(value, dict)
    return None


def _type_name(tp: Any) -> str:
    return tp.__name__ if isinstance(tp, type) else str(tp).replace("typing.", "")


def check_param_types(
    factory: Callable, params: Mapping[str, Any], *, where: str, reserved: tuple[str, ...] = ()
) -> None:
    """Raise a :class:`PluginError` naming the first parameter whose value does not fit its type: the
    type of the part's declared schema (a dataclass ``Params`` on the class, whose fields are the
    parameters; a :class:`~opencsi.config.schema.Table` also checks its ranges) or else the constructor's
    annotation. Builds no part; a parameter whose annotation is a class of the part's own is not judged."""
    schema = getattr(factory, "Params", None) if isinstance(factory, type) else None
    if dataclasses.is_dataclass(schema) and isinstance(schema, type):
        try:
            hints = typing.get_type_hints(schema)
        except Exception:
            hints = {}
        fields = {f.name for f in dataclasses.fields(schema)}
    else:
        schema, hints, fields = None, _annotations(factory), set()
    for key, value in params.items():
        if key in reserved or key not in hints:
            continue
        if _fits(value, hints[key]) is False:
            raise PluginError(
                f"{where}.{key}: expected {_type_name(hints[key])} (a parameter of {_qualname(factory)}), "
                f"got {type(value).__name__} {value!r}"
            )
    # a Table (opencsi.config.schema, above this layer: named, not imported) checks its ranges when built
    is_table = schema is not None and any(
        c.__module__ == "opencsi.config.schema" and c.__name__ == "Table" for c in schema.__mro__
    )
    if is_table and all(k in fields for k in params if k not in reserved):
        try:
            schema(**{k: v for k, v in params.items() if k not in reserved})
        except (TypeError, ValueError) as exc:
            sep = "." if hasattr(exc, "key") else ": "
            raise PluginError(f"{where}{sep}{exc}") from None


def construct(factory: Callable, params: Mapping[str, Any], *, where: str, **given: Any) -> Any:
    """``factory(**given, **params)`` with the parameters checked first; a ``ValueError`` or
    ``TypeError`` the factory raises on a value becomes a :class:`PluginError` naming the table."""
    check_params(factory, params, where=where, reserved=tuple(given))
    try:
        return factory(**given, **params)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise PluginError(f"{where}: {_qualname(factory)} rejected its parameters: {exc}") from exc


def _qualname(obj: Any) -> str:
    return getattr(obj, "__qualname__", None) or type(obj).__name__
