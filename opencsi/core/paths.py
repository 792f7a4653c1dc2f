"""The project's data files (URDF, meshes, floors, rooms, configs, the playground world) and built-in names.

The repository keeps them in its top-level ``assets/`` folder; the package reaches it as
``opencsi/assets`` (a link to ``../assets`` in the checkout, a real folder in a wheel, where packaging
copies it as package data). :func:`asset` is the one lookup, through :mod:`importlib.resources`, so the
same code works in the checkout, in an editable install and from an installed wheel in any folder. From a
zip (``zipimport``) the asset tree is copied once to a private temporary folder, since PyBullet needs real
files (a URDF names its meshes by relative path).

Built-in names: ``--config sim`` is ``configs/sim.toml``, ``--floor paper`` is ``floors/paper.toml``
(and ``--floor s-bend`` the follower suite's ``floors/suite/s-bend.toml``: every built-in floor by its
name, the same in ``opencsi survey`` and ``opencsi follow``), ``room = "default"`` is
``rooms/default/room.toml``. A value with a ``.toml`` suffix or a path separator is a
user file, read from where it says.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from opencsi.errors import ConfigError

#: built-in kinds -> their folder under the assets
KINDS = {"config": "configs", "floor": "floors", "room": "rooms"}
#: kinds whose built-ins are folders, ``<kind folder>/<name>/<file>`` (a room beside its README and stats)
FOLDER_FILES = {"room": "room.toml"}
#: kinds whose built-ins are also in sub-folders of their folder (the follower suite's floors), and the
#: files there that are not built-ins (the suite's index)
SUBFOLDERS = {"floor": ("suite",)}
NOT_BUILTIN = {"floor": ("suite.toml",)}


def _copy_tree(src: Traversable, dst: Path) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for child in src.iterdir():
        if child.is_dir():
            _copy_tree(child, dst / child.name)
        else:
            (dst / child.name).write_bytes(child.read_bytes())


@functools.cache
def asset_root() -> Path:
    """The folder that holds the assets, as a real directory."""
    root = resources.files("opencsi") / "assets"
    if isinstance(root, Path):  # a package on disk: the checkout, an editable install, an unpacked wheel
        return root
    tmp = Path(tempfile.mkdtemp(prefix="opencsi-assets-"))
    atexit.register(shutil.rmtree, tmp, True)
    _copy_tree(root, tmp)
    return tmp


def asset(name: str) -> Path:
    """The path of one asset by its name under the assets folder, ``"thymio/thymio.urdf"`` or a folder.

    Raises:
        FileNotFoundError: no such asset (the installed package is missing its data, or a typo).
    """
    path = asset_root().joinpath(*name.split("/"))
    if not path.exists():
        raise FileNotFoundError(f"asset {name!r}: not in the package's assets ({asset_root()})")
    return path


def builtin_names(kind: str) -> list[str]:
    """The built-in names of one kind (``"config"``, ``"floor"``, ``"room"``), sorted."""
    if kind in FOLDER_FILES:
        return sorted(p.parent.name for p in asset(KINDS[kind]).glob(f"*/{FOLDER_FILES[kind]}"))
    return sorted({p.stem for p in _builtin_files(kind)})


def _builtin_files(kind: str) -> list[Path]:
    """A flat kind's built-in files: its folder's, then its sub-folders' (:data:`SUBFOLDERS`)."""
    folder = asset(KINDS[kind])
    files = sorted(folder.glob("*.toml"))
    for sub in SUBFOLDERS.get(kind, ()):
        files += sorted(p for p in (folder / sub).glob("*.toml") if p.name not in NOT_BUILTIN.get(kind, ()))
    return files


def is_name(spec: str | Path) -> bool:
    """Whether ``spec`` is a built-in name rather than a file: no ``.toml`` suffix, no path separator."""
    s = str(spec)
    return not s.endswith(".toml") and "/" not in s and "\\" not in s and s not in ("", ".", "..")


def resolve(kind: str, spec: str | Path) -> Path:
    """A built-in name of ``kind`` or a user file, as a path.

    Raises:
        ConfigError: ``spec`` is a name that is not built in (the message lists the built-ins).
    """
    if not is_name(spec):
        return Path(spec)
    folder = asset(KINDS[kind])
    if kind in FOLDER_FILES:
        path = folder / str(spec) / FOLDER_FILES[kind]
    else:
        path = next((p for p in _builtin_files(kind) if p.stem == str(spec)), folder / f"{spec}.toml")
    if not path.is_file():
        known = ", ".join(builtin_names(kind))
        raise ConfigError(
            f"{kind} {str(spec)!r}: not a built-in {kind} (built-in: {known}); "
            f"give a file as a path ending in .toml"
        )
    return path


def origin(path: str | Path) -> str:
    """Where a file came from, for people: ``built-in floor "paper" (PATH)`` or ``file PATH``."""
    p = Path(path).absolute()
    try:
        rel = p.resolve().relative_to(asset_root().resolve())
    except ValueError:
        return f"file {p}"
    for kind, folder in KINDS.items():
        if len(rel.parts) == 2 and rel.parts[0] == folder and rel.suffix == ".toml":
            return f'built-in {kind} "{rel.stem}" ({p})'
        if (
            len(rel.parts) == 3
            and rel.parts[0] == folder
            and rel.parts[1] in SUBFOLDERS.get(kind, ())
            and rel.suffix == ".toml"
            and rel.name not in NOT_BUILTIN.get(kind, ())
        ):
            return f'built-in {kind} "{rel.stem}" ({p})'
        if kind in FOLDER_FILES and rel.parts[0] == folder and rel.parts[2:] == (FOLDER_FILES[kind],):
            return f'built-in {kind} "{rel.parts[1]}" ({p})'
    return f'built-in asset "{rel.as_posix()}" ({p})'


def __getattr__(name: str) -> Path:
    # ASSETS and DEFAULT_CONFIG, resolved on first use (an install from a zip copies the assets then)
    if name == "ASSETS":
        return asset_root()
    if name == "DEFAULT_CONFIG":
        return asset("configs/sim.toml")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
