"""Inputs are never outputs: a command refuses an output that is, or lies inside, one of its inputs.

Every subcommand module names the arguments that are its inputs and its outputs (``INPUTS`` and
``OUTPUTS``: tuples of argparse ``dest`` names); :func:`check_outputs` compares them before the command
does any work, so ``opencsi preprocess s.h5 --out s.h5`` or ``opencsi convert MAP --out MAP/ce/x.txt``
stops with exit 2 and the input untouched. Paths are compared resolved (symbolic links, ``..``), and an
existing output that is the same file as an input under another name (a hard link) is caught by its
device and inode.

Only inputs that exist are compared (a built-in name such as ``--config sim`` is not a path, and a
missing input is the command's own error to report). A value ``NAME=FILE`` (``benchmark --map``) is
compared by its ``FILE``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from opencsi.errors import OpenCSIError

__all__ = [
    "OutputOnInputError",
    "OutputPathError",
    "check_output_paths",
    "check_outputs",
    "check_special_paths",
    "paths_of",
]


class OutputOnInputError(OpenCSIError):
    """An output that would overwrite, or write inside, one of the command's inputs."""


class OutputPathError(OpenCSIError):
    """An output path that cannot be written: a folder where a file is meant, a file where a folder is
    meant, a parent that is a file, or a place that is not writable (read-only)."""


def paths_of(value: Any) -> list[Path]:
    """The paths an argument's value names: a path, a string (``NAME=FILE`` taken as ``FILE``), or a
    list of them; ``None`` names none."""
    if value is None:
        return []
    if isinstance(value, (list, tuple)):
        return [p for v in value for p in paths_of(v)]
    text = os.fspath(value) if isinstance(value, os.PathLike) else str(value)
    if not text:
        return []
    if not Path(text).exists() and "=" in text:
        text = text.partition("=")[2]
    return [Path(text)]


def _inside(child: Path, parent: Path) -> bool:
    return child == parent or parent in child.parents


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: Mapping[str, Iterable[Path]], inputs: Mapping[str, Iterable[Path]]) -> None:
    """Raise :class:`OutputOnInputError` when an output path is an input, lies inside an input folder, or
    is an input under another name (a hard link).

    Args:
        outputs: option name (``"--out"``) -> the paths it names.
        inputs: option name (``"map_dir"``, ``"--features"``) -> the paths it names.
    """
    existing = [(name, p, p.resolve()) for name, ps in inputs.items() for p in ps if p.exists()]
    for out_name, outs in outputs.items():
        for out in outs:
            resolved = out.resolve()
            for in_name, given, inp in existing:
                if resolved == inp or _same_file(resolved, inp):
                    raise OutputOnInputError(
                        f"{out_name} {out} is the input {in_name} {given}: it would be overwritten; "
                        "write the output to another path"
                    )
                if inp.is_dir() and _inside(resolved, inp):
                    raise OutputOnInputError(
                        f"{out_name} {out} lies inside the input {in_name} {given}/: the input would be "
                        "changed; write the output outside it"
                    )


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _special(path: Path) -> str | None:
    """What a path that exists is when it is neither a regular file nor a folder (a FIFO, a device)."""
    import stat

    try:
        mode = path.stat().st_mode
    except OSError:
        return None
    for test, kind in (
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return kind
    return None


def check_special_paths(inputs: Mapping[str, Iterable[Path]], outputs: Mapping[str, Iterable[Path]]) -> None:
    """Raise :class:`OutputPathError` at once for an input or an output that is a FIFO, a device or a
    socket: reading one blocks for ever or never ends (``/dev/zero``), and a file written there is
    lost."""
    for role, named in (("input", inputs), ("output", outputs)):
        for name, paths in named.items():
            for p in paths:
                kind = _special(p)
                if kind:
                    raise OutputPathError(
                        f"{name} {p}: is {kind}, not a regular file or folder; an {role} must be one"
                    )


def check_output_paths(outputs: Mapping[str, Iterable[Path]], kinds: Mapping[str, str]) -> None:
    """Raise :class:`OutputPathError` for an output that the command could not write, before it starts:
    an existing folder given as a file output (``kinds[name] == "file"``), an existing file given as a
    folder output (``"dir"``), a parent that is a file, or a nearest existing folder that is not
    writable (a read-only folder or file system)."""
    for name, outs in outputs.items():
        want = kinds.get(name, "")
        for out in outs:
            if want == "file" and out.is_dir():
                raise OutputPathError(f"{name} {out}: is a folder; give the path of a file to write")
            if want == "dir" and out.exists() and not out.is_dir():
                raise OutputPathError(f"{name} {out}: is a file; give the path of a folder to write")
            base = _nearest_existing(out if want == "dir" or not out.exists() else out.parent)
            if base != out and not base.is_dir():
                raise OutputPathError(f"{name} {out}: {base} is a file, not a folder")
            target = out if out.exists() and base == out else base
            if not os.access(target, os.W_OK | (os.X_OK if target.is_dir() else 0)):
                raise OutputPathError(f"{name} {out}: {target} is not writable (read-only or no permission)")
