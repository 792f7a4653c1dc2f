"""A resolved configuration written back out: plain data for JSON results, and TOML that
:func:`opencsi.config.load_config` reads back to an equal config (``opencsi config show``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from opencsi.config.tables import Config


def config_to_dict(config: Any) -> dict[str, Any]:
    """A config as plain TOML/JSON-able data (tuples as lists), without the ``source`` field."""

    def conv(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            out = {}
            for f in dataclasses.fields(v):
                if f.metadata.get("params"):
                    out.update({k: conv(x) for k, x in getattr(v, f.name).items()})
                elif f.metadata.get("key", True):
                    out[f.name] = conv(getattr(v, f.name))
            return out
        if isinstance(v, Mapping):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, tuple | list):
            return [conv(x) for x in v]
        return v

    return conv(config)


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def dumps_toml(config: Config) -> str:
    """The resolved config as a TOML document that :func:`load_config` reads back to an equal config."""
    data = config_to_dict(config)
    lines: list[str] = []
    tables: list[tuple[str, dict]] = []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {toml_value(v)}")

    def emit(name: str, table: dict) -> None:
        lines.append("")
        lines.append(f"[{name}]")
        arrays = []
        for k, v in table.items():
            if isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                arrays.append((k, v))
            elif isinstance(v, dict):
                raise TypeError("nested tables beyond one level are not used by Config")
            else:
                lines.append(f"{k} = {toml_value(v)}")
        for k, items in arrays:
            for item in items:
                lines.append("")
                lines.append(f"[[{name}.{k}]]")
                for ik, iv in item.items():
                    lines.append(f"{ik} = {toml_value(iv)}")

    for name, table in tables:
        emit(name, table)
    return "\n".join(lines) + "\n"
