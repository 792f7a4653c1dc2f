"""Part specs: one mechanism for every kind of part (:data:`opencsi.parts.kinds.TABLES`).

A part is named by a *spec*, one of

- a built-in short name (``"pid"``, ``"paper-cnn"``, ``"image-source"``),
- the name of an installed plugin, registered by its distribution under the entry-point group of its kind
  (``opencsi.robots``, ``opencsi.radios``, ``opencsi.followers``, ``opencsi.localizers``,
  ``opencsi.channels``, ``opencsi.splits``) as ``name = "package.module:Name"``,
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

import difflib
import hashlib
import importlib
import importlib.util
import inspect
import logging
import sys
from collections.abc import Mapping
from functools import cache
from pathlib import Path
from typing import Any

from opencsi.errors import DependencyNotInstalled
from opencsi.parts import kinds
from opencsi.parts.declaration import Declaration
from opencsi.parts.params import (  # noqa: F401 (the parameter checks, named here as before)
    PluginError,
    _qualname,
    check_param_types,
    check_params,
    construct,
    parameters_of,
)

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


#: a kind of part (the name kept for plugins that declare one with :func:`define`)
Kind = Declaration

#: every kind of part: the project's six (:data:`opencsi.parts.kinds.TABLES`) and any :func:`define` adds
KINDS: dict[str, Declaration] = dict(kinds.TABLES)


def define(
    name: str,
    builtins: Mapping[str, str],
    what: str = "",
    **fields: Any,
) -> Declaration:
    """Declare a kind of part beyond the project's own (a study's or a test's): its built-in names, what
    a part of it is and the :class:`~opencsi.parts.declaration.Declaration`'s other fields (``base``,
    ``methods``, ``init_takes``, ``checker``, ...; see :func:`check_class`)."""
    declared = Declaration(name, builtins, what, **fields)
    KINDS[name] = declared
    return declared


def kind(name: str) -> Declaration:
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
        return f"the function {module_label(obj.__module__)}.{obj.__qualname__}"
    if inspect.ismodule(obj):
        return f"the module {module_label(obj.__name__)}"
    if isinstance(obj, type):
        return f"the class {module_label(obj.__module__)}.{obj.__qualname__}"
    return f"a {type(obj).__name__} object"


def module_label(module_name: str) -> str:
    """A module as a user knows it: a plugin file by its path, not the name it was loaded under."""
    module = sys.modules.get(module_name)
    if module_name.startswith("opencsi_plugin_") and getattr(module, "__file__", None):
        return module.__file__
    return module_name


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
    if base is not None and issubclass(obj, base) and k.methods is None:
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
