"""The original OpenCSI radio-map folder, plus this project's manifest.

Layout (docs/reference.md §1.1; kept so that maps from this project open in the original tools and back)::

    <map>/ce/ce_<id>_raw.txt        ce.txt of the stop with location id <id>
    <map>/else/else_<id>_raw.txt    else.txt of that stop
    <map>/info/info_<id>_raw.txt    info.txt of that stop
    <map>/locations.json            {"<id>": [x_cm, y_cm], ...}, ids from 0
    <map>/manifest.json             this project's: config, seed, code version, odometry log, true poses

``locations.json`` is the commit point of a survey. :meth:`RadioMapFolder.add_location` first moves the
stop's three files into place and only then rewrites ``locations.json`` atomically (temp file, fsync,
``os.replace``), so a survey killed at any instant leaves either the whole stop or none of it. Files
whose id is missing from ``locations.json`` are leftovers of an interrupted stop: they are reported by
:meth:`RadioMapFolder.leftovers` and overwritten when that id is added again.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from opencsi.core.folderlock import LOCK_NAME
from opencsi.errors import FormatError
from opencsi.formats._io import atomic_write_json, fsync_dir, fsync_path

log = logging.getLogger(__name__)

LOCATIONS_FILE = "locations.json"
MANIFEST_FILE = "manifest.json"
#: folder name -> file name pattern, in the original tool's layout
KINDS: tuple[str, ...] = ("ce", "else", "info")
_NAME_RE = {k: re.compile(rf"^{k}_(\d+)_raw\.txt$") for k in KINDS}


@dataclass(frozen=True)
class LocationPaths:
    """The three files of one stop."""

    ce: Path
    else_: Path
    info: Path

    def as_dict(self) -> dict[str, Path]:
        return {"ce": self.ce, "else": self.else_, "info": self.info}


def _file_name(kind: str, loc_id: int) -> str:
    return f"{kind}_{loc_id}_raw.txt"


class RadioMapFolder:
    """A radio map folder on disk. Create with :meth:`create`, open an existing one with :meth:`open`."""

    def __init__(
        self, root: Path, locations: dict[int, tuple[float, float]], leftovers: dict[int, list[Path]]
    ) -> None:
        self.root = root
        self._locations = locations
        self._leftovers = leftovers

    # ----------------------------------------------------------------------------------------- create/open
    @classmethod
    def create(cls, root: str | os.PathLike, manifest: dict[str, Any]) -> RadioMapFolder:
        """Make a new, empty radio map at ``root`` (which must not exist or be an empty directory).

        Raises:
            FormatError: ``root`` already holds files (open it with :meth:`open` to resume a survey).
        """
        root = Path(root)
        if root.exists():
            if not root.is_dir():
                raise FormatError(f"{root}: exists and is not a directory; choose another map folder")
            if any(p.name != LOCK_NAME for p in root.iterdir()):  # a run lock is not content
                raise FormatError(
                    f"{root}: not empty; open it with RadioMapFolder.open() to resume, or choose a new folder"
                )
        root.mkdir(parents=True, exist_ok=True)
        for k in KINDS:
            (root / k).mkdir(exist_ok=True)
        atomic_write_json(root / MANIFEST_FILE, dict(manifest))
        atomic_write_json(root / LOCATIONS_FILE, {})
        log.info("created radio map folder %s", root)
        return cls(root, {}, {})

    @classmethod
    def open(cls, root: str | os.PathLike) -> RadioMapFolder:
        """Open an existing radio map and check that ``locations.json`` agrees with the three folders.

        Every id in ``locations.json`` must have its three files; files of ids that are not in
        ``locations.json`` are leftovers (logged, listed by :meth:`leftovers`), not an error.

        Raises:
            FormatError: no such folder, ``locations.json`` missing or malformed, or an id listed in it
                lacks a file (the message names every disagreement).
        """
        root = Path(root)
        if not root.is_dir():
            raise FormatError(f"{root}: no such radio map folder")
        locations = _read_locations(root / LOCATIONS_FILE)
        files, stray = _scan_files(root)
        _check_files(root, locations, files)
        leftovers: dict[int, list[Path]] = {}
        for k in KINDS:
            for i, p in files[k].items():
                if i not in locations:
                    leftovers.setdefault(i, []).append(p)
        if leftovers:
            log.warning(
                "%s: files of %d id(s) not in %s (an interrupted stop; will be overwritten): ids %s",
                root,
                len(leftovers),
                LOCATIONS_FILE,
                _abbrev(sorted(leftovers)),
            )
        if stray:
            log.warning("%s: ignoring files that do not follow the layout: %s", root, _abbrev(stray))
        return cls(root, locations, leftovers)

    # ------------------------------------------------------------------------------------------ reading
    def locations(self) -> dict[int, tuple[float, float]]:
        """Committed stops: id -> (x_cm, y_cm), in id order."""
        return dict(sorted(self._locations.items()))

    def __len__(self) -> int:
        return len(self._locations)

    def __contains__(self, loc_id: object) -> bool:
        return loc_id in self._locations

    def leftovers(self) -> dict[int, list[Path]]:
        """Files of ids that are not committed in ``locations.json`` (found by :meth:`open`)."""
        return {k: list(v) for k, v in self._leftovers.items()}

    def paths(self, loc_id: int) -> LocationPaths:
        """Where the three files of ``loc_id`` live (whether or not the id is committed yet)."""
        loc_id = _check_id(loc_id)
        return LocationPaths(
            ce=self.root / "ce" / _file_name("ce", loc_id),
            else_=self.root / "else" / _file_name("else", loc_id),
            info=self.root / "info" / _file_name("info", loc_id),
        )

    def manifest(self) -> dict[str, Any]:
        """This project's manifest; ``{}`` for a map recorded by the original tool (no manifest.json)."""
        p = self.root / MANIFEST_FILE
        if not p.exists():
            return {}
        try:
            m = json.loads(p.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise FormatError(f"{p}: not valid JSON ({exc}); restore it or delete it") from exc
        if not isinstance(m, dict):
            raise FormatError(f"{p}: must hold a JSON object, got {type(m).__name__}")
        return m

    # ------------------------------------------------------------------------------------------ writing
    def update_manifest(self, changes: dict[str, Any]) -> dict[str, Any]:
        """Merge ``changes`` (top-level keys) into the manifest, write it atomically, return it."""
        m = self.manifest()
        m.update(changes)
        atomic_write_json(self.root / MANIFEST_FILE, m)
        return m

    def add_location(
        self,
        loc_id: int,
        position_cm: tuple[float, float],
        ce_path: str | os.PathLike,
        else_path: str | os.PathLike,
        info_path: str | os.PathLike,
    ) -> LocationPaths:
        """Commit one stop: move its three files into the layout, then rewrite ``locations.json``.

        Args:
            loc_id: non-negative id, not yet committed (leftover files of that id are overwritten).
            position_cm: (x_cm, y_cm) of the stop.
            ce_path, else_path, info_path: the recorder's ``ce.txt``, ``else.txt``, ``info.txt``; they are
                moved (renamed where on the same file system), not copied.

        Raises:
            FormatError: the id is already committed, or a source file is missing.
        """
        loc_id = _check_id(loc_id)
        if loc_id in self._locations:
            raise FormatError(
                f"{self.root}: location {loc_id} is already in {LOCATIONS_FILE}; "
                "use a new id (RadioMapFolder.next_id())"
            )
        x, y = (float(v) for v in position_cm)
        srcs = {"ce": Path(ce_path), "else": Path(else_path), "info": Path(info_path)}
        for k, s in srcs.items():
            if not s.is_file():
                raise FormatError(f"{s}: no such {k} file to add as location {loc_id}")
        dst = self.paths(loc_id).as_dict()
        for k in KINDS:
            (self.root / k).mkdir(exist_ok=True)
            _move(srcs[k], dst[k])
        for k in KINDS:
            fsync_path(dst[k])
            fsync_dir(dst[k].parent)
        self._locations[loc_id] = (x, y)
        try:
            self._write_locations()
        except BaseException:
            del self._locations[loc_id]
            raise
        self._leftovers.pop(loc_id, None)
        return self.paths(loc_id)

    def next_id(self) -> int:
        """The smallest id above every committed one (0 for an empty map)."""
        return max(self._locations, default=-1) + 1

    def _write_locations(self) -> None:
        data = {str(i): [x, y] for i, (x, y) in sorted(self._locations.items())}
        atomic_write_json(self.root / LOCATIONS_FILE, data)


def _scan_files(root: Path) -> tuple[dict[str, dict[int, Path]], list[str]]:
    """The files of each kind's folder by location id, and those that do not follow the layout."""
    files: dict[str, dict[int, Path]] = {}
    stray: list[str] = []
    for k in KINDS:
        files[k] = {}
        d = root / k
        if not d.is_dir():
            continue
        for p in d.iterdir():
            m = _NAME_RE[k].match(p.name)
            if m is None:
                stray.append(f"{k}/{p.name}")
                continue
            files[k][int(m.group(1))] = p
    return files, stray


def _check_files(
    root: Path, locations: dict[int, tuple[float, float]], files: dict[str, dict[int, Path]]
) -> None:
    """Refuse a folder where a listed location lacks a file of some kind (naming every disagreement)."""
    problems = []
    missing_dirs = [k for k in KINDS if not (root / k).is_dir()]
    if missing_dirs and locations:
        problems.append(f"folders {missing_dirs} are missing")
    for k in KINDS:
        if k in missing_dirs:
            continue
        lacking = sorted(set(locations) - set(files[k]))
        if lacking:
            problems.append(
                f"{len(lacking)} location(s) in {LOCATIONS_FILE} have no {k}/ file: ids {_abbrev(lacking)}"
            )
    if problems:
        raise FormatError(
            f"{root}: {LOCATIONS_FILE} disagrees with the folders: "
            + "; ".join(problems)
            + ". Re-record those stops or remove them from "
            + LOCATIONS_FILE
        )


def _move(src: Path, dst: Path) -> None:
    """Move ``src`` onto ``dst`` (replacing a leftover), durable before returning."""
    try:
        os.replace(src, dst)
    except OSError:
        # another file system: copy to a temp name beside dst, fsync, rename, then remove the source
        tmp = dst.with_name(f".{dst.name}.tmp")
        shutil.copyfile(src, tmp)
        fsync_path(tmp)
        os.replace(tmp, dst)
        src.unlink()


def _check_id(loc_id: Any) -> int:
    if isinstance(loc_id, bool) or not hasattr(loc_id, "__index__"):
        raise FormatError(f"location id must be a non-negative integer, got {loc_id!r}")
    i = int(loc_id.__index__())
    if i < 0:
        raise FormatError(f"location id must be a non-negative integer, got {i}")
    return i


#: the largest |coordinate| of a location: 1 km, in the file's centimetres (a room is metres across)
MAX_POSITION_CM = 1e5


def _read_locations(path: Path) -> dict[int, tuple[float, float]]:
    if not path.exists():
        raise FormatError(
            f'{path}: missing; a radio map folder needs {LOCATIONS_FILE} ({{"<id>": [x_cm, y_cm], ...}})'
        )
    from opencsi.core.door import read_text

    dup: list[str] = []

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        seen: dict[str, Any] = {}
        for k, v in items:
            if k in seen:
                dup.append(k)
            seen[k] = v
        return seen

    try:
        raw = json.loads(read_text(path, LOCATIONS_FILE), object_pairs_hook=pairs)
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None
    if dup:
        raise FormatError(f"{path}: location id(s) listed twice: {_abbrev(sorted(set(dup)))}")
    if not isinstance(raw, dict):
        raise FormatError(f'{path}: must be a JSON object {{"<id>": [x_cm, y_cm]}}, got {type(raw).__name__}')
    out: dict[int, tuple[float, float]] = {}
    bad = []
    for k, v in raw.items():
        try:
            i = int(k)
            if i < 0 or str(i) != k.strip():
                raise ValueError
            if not isinstance(v, list | tuple) or len(v) != 2:
                raise ValueError
            x, y = float(v[0]), float(v[1])
            if not (abs(x) <= MAX_POSITION_CM and abs(y) <= MAX_POSITION_CM):  # NaN, inf, absurd
                raise ValueError
        except (ValueError, TypeError):
            bad.append(f"{k!r}: {v!r}")
            continue
        out[i] = (x, y)
    if bad:
        raise FormatError(
            f'{path}: entries not of the form "<id>": [x_cm, y_cm] (finite, within {MAX_POSITION_CM:g} cm): '
            f"{_abbrev(bad)}"
        )
    _check_distinct_positions(path, out)
    return out


def _check_distinct_positions(path: Path, locations: dict[int, tuple[float, float]]) -> None:
    """Raise :class:`FormatError` when two ids name one position (a location recorded twice under two
    ids would be split into train and test as two places)."""
    at: dict[tuple[float, float], int] = {}
    twins = []
    for i, xy in sorted(locations.items()):
        if xy in at:
            twins.append(f"{at[xy]} and {i} at {list(xy)} cm")
        at.setdefault(xy, i)
    if twins:
        raise FormatError(f"{path}: two location ids at one position: {_abbrev(twins)}; one id a place")


def _abbrev(items: list[Any], n: int = 10) -> str:
    s = ", ".join(str(i) for i in items[:n])
    return s + (f", ... ({len(items)} in all)" if len(items) > n else "")
