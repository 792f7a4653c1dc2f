"""Parts that plug in: one mechanism for robots, radios, followers, localizers and channel models.

A part is named by a *spec*, one of

- a built-in short name (``"pid"``, ``"paper-cnn"``, ``"image-source"``),
- the name of an installed plugin, registered by its distribution under the entry-point group of its kind
  (``opencsi.robots``, ``opencsi.radios``, ``opencsi.followers``, ``opencsi.localizers``,
  ``opencsi.channels``) as ``name = "package.module:Name"``,
- ``"package.module:Name"``, an importable object,
- ``"path/to/file.py:Name"``, an object in a Python file (a relative path is taken from the config file's
  folder first, then from the working directory).

Nothing is imported until a part is asked for, so ``import opencsi`` loads no backend. A spec that cannot
be resolved is a :class:`PluginError` (a :class:`~opencsi.errors.ConfigError`, so the CLI exits 2 without
a traceback) naming the spec, the reason and the names that are known. :func:`construct` calls a part with
the keyword parameters of its config table and names a parameter it does not take, with the ones it does.
See ``docs/extending.md`` for a worked example of each kind.
"""

from __future__ import annotations

import builtins
import collections.abc
import dataclasses
import difflib
import hashlib
import importlib
import importlib.util
import inspect
import logging
import sys
import types
import typing
from collections.abc import Callable, Mapping
from functools import cache
from pathlib import Path
from typing import Any

from opencsi.errors import ConfigError, DependencyNotInstalled
from opencsi.parts import kinds

log = logging.getLogger(__name__)

#: third-party top-level modules -> the pip install that provides them
PIP_HINTS: dict[str, str] = {
    "pybullet": "pip install pybullet",
    "serial": "pip install pyserial",
    "cv2": "pip install opencv-python-headless",
    "trimesh": "pip install trimesh",
    "torch": "pip install torch==2.13.0",
    "h5py": "pip install h5py",
    "tables": "pip install tables",
    "ray": "pip install 'opencsi-twin[distributed]'",
    "gymnasium": "pip install 'opencsi-twin[gym]'",
    "optuna": "pip install optuna",
    "sklearn": "pip install scikit-learn",
    "sionna": "pip install 'opencsi-twin[sionna]'",
    "mitsuba": "pip install 'opencsi-twin[sionna]'",
    "drjit": "pip install 'opencsi-twin[sionna]'",
}


class PluginError(ConfigError):
    """A part's spec cannot be resolved or its parameters do not fit; the message says which and why."""


@dataclasses.dataclass
class Kind:
    """One kind of part: its built-in names (name -> ``"module:Name"``) and its entry-point group."""

    name: str
    group: str
    builtins: dict[str, str]
    #: what a part of this kind is, for messages ("a Robot subclass", ...)
    what: str = ""
    #: names registered at run time by :func:`register` (tests, notebooks, a plugin's own set-up)
    registered: dict[str, str | object] = dataclasses.field(default_factory=dict)
    #: the seam's base class (``"module:Name"``, imported only when a spec is checked): a subclass is a
    #: part of this kind
    base: str = ""
    #: the methods a class that is not a subclass of ``base`` must have: name -> the positional
    #: parameters it is called with (after ``self``); ``None``: only subclasses of ``base`` serve
    methods: Mapping[str, tuple[str, ...]] | None = None
    #: keyword parameters the constructor must take (after ``self``), the project's own (``room``)
    init_takes: tuple[str, ...] = ()


#: every kind of part, from the part-name tables (:mod:`opencsi.parts.kinds`); :func:`define` adds one
KINDS: dict[str, Kind] = {
    t.name: Kind(
        t.name, t.group, dict(t.builtins), t.what, base=t.base, methods=t.methods, init_takes=t.init_takes
    )
    for t in kinds.TABLES.values()
}


def define(
    name: str,
    group: str,
    builtins: Mapping[str, str],
    what: str = "",
    *,
    base: str = "",
    methods: Mapping[str, tuple[str, ...]] | None = None,
    init_takes: tuple[str, ...] = (),
) -> Kind:
    """Declare a kind of part beyond the project's own (a study's or a test's; the project's are the
    tables of :mod:`opencsi.parts.kinds`): its built-in names, its entry-point group and what a class must
    be to serve as one (``base``, ``methods``, ``init_takes``; see :func:`check_class`)."""
    kind = Kind(name, group, dict(builtins), what, base=base, methods=methods, init_takes=init_takes)
    KINDS[name] = kind
    return kind


def kind(name: str) -> Kind:
    try:
        return KINDS[name]
    except KeyError:
        raise KeyError(f"no kind of part {name!r}; kinds: {', '.join(KINDS)}") from None


def register(kind_name: str, name: str, target: str | object) -> None:
    """Make ``name`` mean ``target`` (a ``"module:Name"`` string or the object itself) for this process."""
    kind(kind_name).registered[name] = target


def unregister(kind_name: str, name: str) -> None:
    kind(kind_name).registered.pop(name, None)


@cache
def _entry_points(group: str) -> dict[str, str]:
    from importlib.metadata import entry_points

    found: dict[str, str] = {}
    for ep in entry_points(group=group):
        found.setdefault(ep.name, ep.value)
    return found


def entry_points_of(kind_name: str) -> dict[str, str]:
    """The installed plugins of a kind: entry-point name -> ``"module:Name"``."""
    return _entry_points(kind(kind_name).group)


def known_names(kind_name: str) -> list[str]:
    """Every short name a spec of this kind may use: built-ins, installed plugins, registered names."""
    k = kind(kind_name)
    return sorted({*k.builtins, *entry_points_of(kind_name), *k.registered})


def is_builtin(kind_name: str, spec: str) -> bool:
    return spec in kind(kind_name).builtins


def is_path_spec(spec: str) -> bool:
    """``path/to/file.py:Name`` (as opposed to ``package.module:Name`` or a short name)."""
    left, sep, _ = spec.rpartition(":")
    return bool(sep) and left.endswith(".py")


def _fail(kind_name: str, spec: str, reason: str, where: str = "") -> PluginError:
    known = ", ".join(known_names(kind_name)) or "(none)"
    prefix = f"{where}: " if where else ""
    return PluginError(
        f"{prefix}{kind_name} {spec!r}: {reason}; known {kind_name}s: {known} "
        f"(or 'package.module:Name', 'path/to/file.py:Name')"
    )


def _import_module(kind_name: str, spec: str, module_name: str, where: str):
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        if top in PIP_HINTS and not module_name.startswith(top):
            raise DependencyNotInstalled(
                f"{where + ': ' if where else ''}the {kind_name} {spec!r} needs the package {top!r}: "
                f"{PIP_HINTS[top]}"
            ) from exc
        if exc.name and (module_name == exc.name or module_name.startswith(exc.name + ".")):
            raise _fail(kind_name, spec, f"no module named {exc.name!r}", where) from None
        raise _fail(kind_name, spec, f"importing {module_name} failed: {exc}", where) from None
    except Exception as exc:
        raise _fail(
            kind_name, spec, f"importing {module_name} raised {type(exc).__name__}: {exc}", where
        ) from exc


def _module_name_for(path: Path) -> str:
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:10]
    stem = "".join(c if c.isalnum() else "_" for c in path.stem)
    return f"opencsi_plugin_{stem}_{digest}"


def _load_file(kind_name: str, spec: str, file: str, base_dir: Path | None, where: str):
    candidates = (
        [Path(file)]
        if Path(file).is_absolute()
        else [*(([base_dir / file]) if base_dir else []), Path.cwd() / file]
    )
    for path in candidates:
        if path.is_file():
            break
    else:
        tried = ", ".join(str(p) for p in candidates)
        raise _fail(kind_name, spec, f"no such file (tried {tried})", where)
    path = path.resolve()
    name = _module_name_for(path)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    if name in sys.modules and getattr(sys.modules[name], "__opencsi_sha256__", None) == digest:
        return sys.modules[name]  # loaded before and unchanged since (an edited file is run again)
    module_spec = importlib.util.spec_from_file_location(name, path)
    if module_spec is None or module_spec.loader is None:  # pragma: no cover - .py files always load
        raise _fail(kind_name, spec, f"{path} is not a Python file", where)
    module = importlib.util.module_from_spec(module_spec)
    module.__opencsi_sha256__ = digest
    sys.modules[name] = module  # before exec: dataclasses, pickling and relative lookups need it
    try:
        module_spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        line = ""
        tb = exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_filename == str(path):
                line = f" (line {tb.tb_lineno})"
            tb = tb.tb_next
        if isinstance(exc, SyntaxError) and exc.lineno:
            line = f" (line {exc.lineno})"
        raise _fail(
            kind_name, spec, f"running {path}{line} raised {type(exc).__name__}: {exc}", where
        ) from None
    return module


def target_of(kind_name: str, spec: str) -> str | object:
    """What a spec points at, before import: ``"module:Name"``, ``"file.py:Name"`` or an object."""
    k = kind(kind_name)
    if spec in k.registered:
        return k.registered[spec]
    if spec in k.builtins:
        return k.builtins[spec]
    eps = entry_points_of(kind_name)
    if spec in eps:
        return eps[spec]
    return spec


def load(kind_name: str, spec: str, *, base_dir: Path | str | None = None, where: str = "") -> Any:
    """Import and return the object a spec names (a class, usually).

    Args:
        kind_name: ``"robot"``, ``"radio"``, ``"follower"``, ``"localizer"`` or ``"channel"``.
        spec: a short name, ``package.module:Name`` or ``path/to/file.py:Name``.
        base_dir: the folder a relative file path is taken from first (the config file's).
        where: what to name in an error, e.g. ``"sim.toml: follower.kind"``.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise _fail(kind_name, str(spec), "empty spec", where)
    target = target_of(kind_name, spec)
    if not isinstance(target, str):
        return target
    if ":" not in target:
        close = difflib.get_close_matches(spec, known_names(kind_name), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise _fail(kind_name, spec, f"unknown name{hint}", where)
    left, _, attr = target.rpartition(":")
    if is_path_spec(target):
        module = _load_file(kind_name, spec, left, Path(base_dir) if base_dir else None, where)
    else:
        module = _import_module(kind_name, spec, left, where)
    obj = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            public = sorted(n for n in vars(module) if not n.startswith("_"))[:20]
            raise _fail(
                kind_name, spec, f"{left} has no attribute {attr!r} (it has: {', '.join(public)})", where
            ) from None
    return obj


def _describe(obj: Any) -> str:
    """What an object is, in words, for a message: ``the built-in function os.system``."""
    if inspect.isbuiltin(obj):
        return f"the built-in function {getattr(obj, '__module__', None) or '?'}.{_qualname(obj)}"
    if inspect.isfunction(obj):
        return f"the function {obj.__module__}.{obj.__qualname__}"
    if inspect.ismodule(obj):
        return f"the module {obj.__name__}"
    if isinstance(obj, type):
        return f"the class {obj.__module__}.{obj.__qualname__}"
    return f"a {type(obj).__name__} object"


def _takes_positional(func: Any, names: tuple[str, ...], bound: bool) -> str | None:
    """Why ``func`` (a method looked up on its class) cannot be called with ``names`` positionally, or
    None when it can. ``bound``: the lookup already binds the first argument (class and static methods)."""
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return None  # no signature to judge (a C method): let the checker find out
    try:
        sig.bind(*([None] * (len(names) + (0 if bound else 1))))
    except TypeError as exc:
        return f"{sig} cannot be called as ({', '.join(['self', *names] if not bound else names)}): {exc}"
    return None


def check_class(kind_name: str, obj: Any, spec: str, *, where: str = "") -> type:
    """``obj`` (what ``spec`` resolved to) if it is a class that serves as a part of this kind, else a
    :class:`PluginError` naming the spec and what it is. Nothing is called: a class serves when it
    subclasses the kind's base, or has the kind's methods with signatures that take the seam's
    arguments, and a constructor that takes the parameters the project passes (``init_takes``)."""
    k = kind(kind_name)
    prefix = f"{where}: " if where else ""
    what = k.what or f"a {kind_name} class"
    if not isinstance(obj, type):
        raise PluginError(
            f"{prefix}{kind_name} {spec!r} is {_describe(obj)}, not a class; a {kind_name} is {what}"
        )
    base = load_object(k.base) if k.base else None
    if base is not None and issubclass(obj, base):
        return obj
    if k.methods is None:
        raise PluginError(f"{prefix}{kind_name} {spec!r} is {_describe(obj)}, not {what}")
    for name, args in k.methods.items():
        static = inspect.getattr_static(obj, name, None)
        method = getattr(obj, name, None)
        if static is None or not callable(method):
            raise PluginError(
                f"{prefix}{kind_name} {spec!r} ({_describe(obj)}) has no method {name}(); "
                f"a {kind_name} is {what}"
            )
        problem = _takes_positional(method, args, isinstance(static, (staticmethod, classmethod)))
        if problem:
            raise PluginError(f"{prefix}{kind_name} {spec!r}: {obj.__qualname__}.{name}{problem}")
    if k.init_takes:
        accepted, var_kw = parameters_of(obj)
        missing = [n for n in k.init_takes if n not in accepted and not var_kw]
        if missing:
            raise PluginError(
                f"{prefix}{kind_name} {spec!r}: {obj.__qualname__}() takes no parameter {missing[0]!r}; "
                f"a {kind_name} is built as {obj.__qualname__}({', '.join(f'{n}=...' for n in k.init_takes)}"
                ", **params)"
            )
    return obj


def load_class(kind_name: str, spec: str, *, base_dir: Path | str | None = None, where: str = "") -> type:
    """:func:`load`, then :func:`check_class`: the class a spec names, refused before anything calls it
    when it is not a part of the kind (a function such as ``os:system``, a module, an instance, a class
    without the seam's methods)."""
    return check_class(kind_name, load(kind_name, spec, base_dir=base_dir, where=where), spec, where=where)


def load_object(target: str) -> Any:
    """Import ``"package.module:Name"`` (the project's own references, such as a robot's world class)."""
    module_name, _, attr = target.partition(":")
    obj = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


# ------------------------------------------------------------------------------------------- params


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
