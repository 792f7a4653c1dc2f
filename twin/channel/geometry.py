"""Room and cell geometry of the channel twin.

A room is a box (walls, floor and ceiling each of one material), obstacles inside it (furniture boxes or
the closed solids of a mesh scene, :mod:`opencsi.twin.channel.obstacles`: paths through them lose the
material's
penetration loss), a set of fixed point scatterers on the obstacles and walls, and the cell: Ericsson Radio
Dots on the ceiling, two cross-polarized ports each (docs/reference.md §1: two Dots 1 m apart, 4 ports). Rooms
are data files, ``assets/rooms/<name>/room.toml`` in the library (or any path); :func:`load_room` reads
one. A room file either describes the box and its furniture itself or names a mesh scene beside it
(``mesh = "scene.obj"``, read by :mod:`opencsi.twin.channel.mesh`).

Coordinates: metres, the world frame of the survey (x along the taped lines, y across them, z up).
Everything here is deterministic: the scatterers are drawn from the room file's own ``seed``, so the
geometry never changes with the channel's noise seed.

Materials (ITU-R P.2040-1 Table 3) are :mod:`opencsi.twin.channel.materials`.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from opencsi.core.door import loads_toml, read_text
from opencsi.core.paths import asset, builtin_names, is_name, resolve
from opencsi.errors import ConfigError
from opencsi.twin.channel.materials import relative_permittivity
from opencsi.twin.channel.mesh import load_mesh_scene
from opencsi.twin.channel.obstacles import Obstacle, sample_surfaces

#: the room library (``assets/rooms/<name>/room.toml``, each with its README and measured statistics)
ROOMS = asset("rooms")

#: the six faces of the box, in the order used by every array here: axis-major, min side first
BOX_SIDES: tuple[str, ...] = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
#: the antenna ports of the twin's LTE cell: srsLTE's files and the features hold 4 (two Dots of two
#: cross-polarized ports, docs/reference.md §1); a room's Dots must give exactly these
CELL_PORTS = 4
#: the keys a room file may hold, per table (a typo such as ``colour`` or ``postion_m`` is an error that
#: names it, as in the config files)
ROOM_KEYS: dict[str, tuple[str, ...]] = {
    "": (
        "description",
        "box",
        "materials",
        "dots",
        "furniture",
        "scatterers",
        "survey_area",
        "mesh",
        "mesh_materials",
    ),
    "box": ("min_m", "max_m"),
    "materials": BOX_SIDES,
    "dots": ("name", "position_m", "polarization_deg", "front_to_back_db"),
    "furniture": ("name", "center_m", "size_m", "material", "loss_db"),
    "scatterers": ("seed", "on_furniture", "on_walls", "amplitude_median_m", "xpr_db"),
    "survey_area": ("min_m", "max_m"),
}


def _check_room_keys(doc: dict, where: str) -> None:
    """Refuse a key a room file does not have, naming the table, the key and the keys it takes."""

    def check(table: str, t: object, label: str) -> None:
        if not isinstance(t, dict):
            raise ConfigError(f"{where}: {label}: expected a table, got {type(t).__name__}")
        known = ROOM_KEYS[table]
        for k in t:
            if k not in known:
                close = difflib.get_close_matches(k, known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ConfigError(f"{where}: {label}{k}: unknown key{hint}; known: {', '.join(known)}")

    check("", doc, "")
    for table in ("box", "materials", "scatterers", "survey_area"):
        if table in doc:
            check(table, doc[table], f"[{table}] ")
    for table in ("dots", "furniture"):
        items = doc.get(table, [])
        if not isinstance(items, list):
            raise ConfigError(f"{where}: {table}: expected [[{table}]] tables")
        for i, item in enumerate(items):
            check(table, item, f"[[{table}]] #{i} ")


def fresnel(eta: complex | np.ndarray, cos_theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fresnel reflection coefficients of a dielectric half-space (non-magnetic).

    Args:
        eta: complex relative permittivity, scalar or broadcastable to ``cos_theta``.
        cos_theta: cosine of the angle of incidence from the surface normal, any shape, in [0, 1].

    Returns:
        ``(gamma_te, gamma_tm)``, complex arrays of the shape of ``cos_theta``: E perpendicular and parallel
        to the plane of incidence (ITU-R P.2040-1 eq. 31a/31b with a thick slab).
    """
    cos_theta = np.asarray(cos_theta, dtype=np.float64)
    sin2 = 1.0 - cos_theta**2
    root = np.sqrt(eta - sin2 + 0j)
    gamma_te = (cos_theta - root) / (cos_theta + root)
    gamma_tm = (eta * cos_theta - root) / (eta * cos_theta + root)
    return gamma_te, gamma_tm


@dataclass(frozen=True)
class Dot:
    """One Radio Dot: a ceiling antenna with two cross-polarized ports.

    Attributes:
        name: label.
        position_m: ``[3]`` float64, x, y, z in metres.
        polarization_deg: slant of each port's E field from vertical, degrees (``+45, -45``).
        front_to_back_db: how much weaker the Dot radiates toward the ceiling than toward the floor.
    """

    name: str
    position_m: np.ndarray
    polarization_deg: tuple[float, ...]
    front_to_back_db: float = 20.0


@dataclass(frozen=True)
class Box:
    """A piece of furniture: an axis-aligned box (``center_m``, ``size_m``, ``[3]`` each) of a material."""

    name: str
    center_m: np.ndarray
    size_m: np.ndarray
    material: str
    #: loss of a path through it; None: the material's (TR 38.901 Table 7.4.3-1)
    loss_db: float | None = None

    def obstacle(self) -> Obstacle:
        return Obstacle(
            self.name,
            self.material,
            self.center_m - self.size_m / 2,
            self.center_m + self.size_m / 2,
            None,
            self.loss_db,
        )

    def mesh(self):
        """The box as a ``trimesh.Trimesh`` (imported here: trimesh is only needed for geometry work)."""
        # heavy: only geometry work on meshes pays for it
        import trimesh

        transform = np.eye(4)
        transform[:3, 3] = self.center_m
        return trimesh.creation.box(extents=self.size_m, transform=transform)


@dataclass(frozen=True)
class Scatterers:
    """Fixed point scatterers (single bounce, Dot -> scatterer -> antenna).

    Attributes:
        position_m: ``[S, 3]`` float64 positions in metres.
        amplitude_m: ``[S]`` float64 scattering amplitude ``sqrt(RCS / 4 pi)`` in metres.
        jones: ``[S, 2, 2]`` complex128 polarization matrix (V, H basis), co-polar terms of unit mean power,
            cross-polar terms ``xpr_db`` below them, random phases.
    """

    position_m: np.ndarray
    amplitude_m: np.ndarray
    jones: np.ndarray


@dataclass(frozen=True)
class Room:
    """A box office with its cell, furniture and scatterers.

    Attributes:
        name: the room's name (the asset file's stem).
        box_min_m, box_max_m: ``[3]`` float64 corners of the room box.
        materials: material of each face, in :data:`BOX_SIDES` order.
        dots: the Radio Dots; ports are numbered dot by dot (dot 0 -> ports 0, 1; dot 1 -> ports 2, 3).
        furniture: boxes inside the room.
        scatterers: the fixed scatterers (drawn from ``scatterer_seed``).
        survey_min_m, survey_max_m: ``[2]`` float64 corners of the survey area on the floor.
        source: the file it was read from, for provenance.
        obstacles: every solid paths pass through at a loss: the furniture's boxes and a mesh scene's
            objects.
        mesh: the mesh scene the room was read from, or "".
        description: the room file's one-line ``description``.
    """

    name: str
    box_min_m: np.ndarray
    box_max_m: np.ndarray
    materials: tuple[str, ...]
    dots: tuple[Dot, ...]
    furniture: tuple[Box, ...]
    scatterers: Scatterers
    survey_min_m: np.ndarray
    survey_max_m: np.ndarray
    source: str = ""
    obstacles: tuple[Obstacle, ...] = ()
    mesh: str = ""
    description: str = ""

    @property
    def n_ports(self) -> int:
        return sum(len(d.polarization_deg) for d in self.dots)

    def contains(self, points_m: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """``[N]`` bool: which of ``points_m`` ``[N, 3]`` lie inside the box, ``margin_m`` from every face."""
        p = np.asarray(points_m, dtype=np.float64)
        return np.all((p >= self.box_min_m + margin_m) & (p <= self.box_max_m - margin_m), axis=-1)


def _vec(table: dict, key: str, n: int, where: str) -> np.ndarray:
    try:
        v = np.asarray(table[key], dtype=np.float64)
    except KeyError:
        raise ConfigError(f"{where}: missing key {key!r}") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: {key!r} must be a list of {n} numbers, got {table[key]!r}") from None
    if v.shape != (n,):
        raise ConfigError(f"{where}: {key!r} must be a list of {n} numbers, got {table[key]!r}")
    return v


def _sample_surface(
    boxes_and_walls: list[tuple[np.ndarray, np.ndarray]], count: int, rng: np.random.Generator
) -> np.ndarray:
    """``count`` points uniform over the surfaces of the given axis-aligned boxes ``(min_m, max_m)``."""
    faces = []  # (area, fixed axis, fixed value, lo[3], hi[3])
    for lo, hi in boxes_and_walls:
        size = hi - lo
        for axis in range(3):
            others = [a for a in range(3) if a != axis]
            area = size[others[0]] * size[others[1]]
            for value in (lo[axis], hi[axis]):
                faces.append((area, axis, value, lo, hi))
    areas = np.array([f[0] for f in faces])
    pick = rng.choice(len(faces), size=count, p=areas / areas.sum())
    u = rng.random((count, 3))
    pts = np.empty((count, 3))
    for i, f in enumerate(pick):
        _, axis, value, lo, hi = faces[f]
        pts[i] = lo + u[i] * (hi - lo)
        pts[i, axis] = value
    return pts


def room_path(name_or_path: str | Path, base_dir: Path | str | None = None) -> Path:
    """The file of a room: a name of the library (``assets/rooms/<name>/room.toml``) or a path to a
    ``.toml`` (relative: to ``base_dir``, then the working directory)."""
    if is_name(name_or_path):
        return resolve("room", name_or_path)
    path = Path(name_or_path)
    if not path.is_absolute() and base_dir is not None and (Path(base_dir) / path).is_file():
        path = Path(base_dir) / path
    if not path.is_file():
        known = ", ".join(library_rooms())
        raise ConfigError(f"room {str(name_or_path)!r}: no file {path}; rooms of the library: {known}")
    return path


def library_rooms() -> list[str]:
    """The names of the rooms of the library (``assets/rooms/<name>/room.toml``)."""
    return builtin_names("room")


def _material(name: object, where: str) -> str:
    try:
        relative_permittivity(str(name), 2e9)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return str(name)


def _box_room(doc: dict, where: str) -> tuple[np.ndarray, np.ndarray, tuple[str, ...], tuple[Box, ...]]:
    box = doc["box"]
    box_min = _vec(box, "min_m", 3, f"{where} [box]")
    box_max = _vec(box, "max_m", 3, f"{where} [box]")
    if np.any(box_max <= box_min):
        raise ConfigError(f"{where} [box]: max_m must exceed min_m in every axis")
    mats = doc["materials"]
    materials = tuple(_material(mats[s], f"{where} [materials] {s}") for s in BOX_SIDES)
    furniture = []
    for i, f in enumerate(doc.get("furniture", [])):
        item = f"{where} [[furniture]] #{i} ({f.get('name', f'box{i}')!r})"
        b = Box(
            name=str(f.get("name", f"box{i}")),
            center_m=_vec(f, "center_m", 3, item),
            size_m=_vec(f, "size_m", 3, item),
            material=_material(f.get("material", "wood"), f"{item} material"),
            loss_db=None if f.get("loss_db") is None else float(f["loss_db"]),
        )
        if np.any(b.size_m <= 0):
            raise ConfigError(f"{item}: size_m must be positive, got {b.size_m.tolist()}")
        if np.any(b.center_m - b.size_m / 2 < box_min - 1e-9) or np.any(
            b.center_m + b.size_m / 2 > box_max + 1e-9
        ):
            raise ConfigError(
                f"{item}: the box {b.center_m.tolist()} +- {(b.size_m / 2).tolist()} is "
                f"outside the room box {box_min.tolist()} .. {box_max.tolist()}"
            )
        furniture.append(b)
    return box_min, box_max, materials, tuple(furniture)


def load_room(name_or_path: str | Path, base_dir: Path | str | None = None) -> Room:
    """Read a room: a name under ``assets/rooms/`` (``"office"``) or a path to a ``.toml`` file.

    Raises:
        ConfigError: the file is missing or a key is wrong; the message names the file and key.
    """
    path = room_path(name_or_path, base_dir)
    doc = loads_toml(read_text(path, "room file"), path)
    where = str(path)
    _check_room_keys(doc, where)
    try:
        box_min, box_max, materials, furniture, obstacles = _room_body(doc, path, where)
        dots = _room_dots(doc, where)
        sc = doc.get("scatterers", {})  # a room without scatterers is a sensible default
        survey = doc["survey_area"]
        survey_min = _vec(survey, "min_m", 2, f"{where} [survey_area]")
        survey_max = _vec(survey, "max_m", 2, f"{where} [survey_area]")
    except KeyError as exc:
        raise ConfigError(f"{where}: missing key {exc.args[0]!r}") from None
    _check_dots(dots, box_min, box_max, where)
    _check_survey_area(survey_min, survey_max, box_min, box_max, where)
    return Room(
        name=path.parent.name if path.name == "room.toml" else path.stem,
        box_min_m=box_min,
        box_max_m=box_max,
        materials=materials,
        dots=dots,
        furniture=furniture,
        scatterers=_room_scatterers(sc, furniture, obstacles, box_min, box_max),
        survey_min_m=survey_min,
        survey_max_m=survey_max,
        source=str(path),
        obstacles=obstacles,
        mesh=str(path.parent / str(doc["mesh"])) if "mesh" in doc else "",
        description=str(doc.get("description", "")),
    )


def _room_body(
    doc: dict, path: Path, where: str
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...], tuple[Box, ...], tuple[Obstacle, ...]]:
    """The room's box, wall materials, furniture and obstacles, from its mesh scene or its own boxes."""
    if "mesh" in doc:
        scene = load_mesh_scene(path.parent / str(doc["mesh"]), doc.get("mesh_materials", {}), where)
        return scene.box_min_m, scene.box_max_m, scene.materials, (), scene.obstacles
    box_min, box_max, materials, furniture = _box_room(doc, where)
    return box_min, box_max, materials, furniture, tuple(b.obstacle() for b in furniture)


def _room_dots(doc: dict, where: str) -> tuple[Dot, ...]:
    """The room's ``[[dots]]`` as :class:`Dot` values (a KeyError for a missing key)."""
    return tuple(
        Dot(
            name=str(d.get("name", f"dot{i}")),
            position_m=_vec(d, "position_m", 3, f"{where} [[dots]] #{i}"),
            polarization_deg=tuple(float(x) for x in d.get("polarization_deg", (45.0, -45.0))),
            front_to_back_db=float(d.get("front_to_back_db", 20.0)),
        )
        for i, d in enumerate(doc["dots"])
    )


def _check_dots(dots: tuple[Dot, ...], box_min: np.ndarray, box_max: np.ndarray, where: str) -> None:
    """Refuse a room whose Dots do not give the cell's ports or sit outside its box."""
    if not dots:
        raise ConfigError(f"{where}: no [[dots]]: a room needs at least one Radio Dot")
    n_ports = sum(len(d.polarization_deg) for d in dots)
    if n_ports != CELL_PORTS:
        raise ConfigError(
            f"{where}: [[dots]]: {len(dots)} Dot(s) with {n_ports} antenna port(s); the twin's LTE cell has "
            f"{CELL_PORTS} ports (two Dots of two cross-polarized ports each, polarization_deg = [45.0, "
            "-45.0]): give two [[dots]]"
        )
    for d in dots:
        if not np.all((d.position_m > box_min) & (d.position_m < box_max)):
            raise ConfigError(
                f"{where}: dot {d.name!r} at {d.position_m.tolist()} is outside the room "
                f"{box_min.tolist()} .. {box_max.tolist()}"
            )


def _check_survey_area(
    survey_min: np.ndarray, survey_max: np.ndarray, box_min: np.ndarray, box_max: np.ndarray, where: str
) -> None:
    """Refuse an empty survey area or one outside the room's floor."""
    if np.any(survey_max <= survey_min):
        raise ConfigError(
            f"{where} [survey_area]: max_m must exceed min_m, got {survey_min.tolist()} .. "
            f"{survey_max.tolist()}"
        )
    if np.any(survey_min < box_min[:2]) or np.any(survey_max > box_max[:2]):
        raise ConfigError(
            f"{where} [survey_area]: {survey_min.tolist()} .. {survey_max.tolist()} is outside the room's "
            f"floor {box_min[:2].tolist()} .. {box_max[:2].tolist()}"
        )


def _room_scatterers(
    sc: dict,
    furniture: tuple[Box, ...],
    obstacles: tuple[Obstacle, ...],
    box_min: np.ndarray,
    box_max: np.ndarray,
) -> Scatterers:
    """The room's fixed point scatterers, drawn from its ``[scatterers]`` table's own seed."""
    rng = np.random.default_rng(int(sc.get("seed", 0)))
    n_furn = int(sc.get("on_furniture", 0))
    n_wall = int(sc.get("on_walls", 0))
    inset = 0.02  # m: keep scatterers just inside the box so image geometry stays valid
    walls = [(box_min + inset, box_max - inset)]
    pts = []
    if n_furn and furniture:
        pts.append(
            _sample_surface(
                [(b.center_m - b.size_m / 2, b.center_m + b.size_m / 2) for b in furniture], n_furn, rng
            )
        )
    elif n_furn and obstacles:
        pts.append(sample_surfaces(obstacles, n_furn, rng))
    if n_wall:
        pts.append(_sample_surface(walls, n_wall, rng))
    position = np.concatenate(pts) if pts else np.zeros((0, 3))
    n_sc = len(position)
    amp_median_m = float(sc.get("amplitude_median_m", 0.1))
    # Rayleigh-distributed scattering amplitude with the given median: sigma = median / sqrt(2 ln 2)
    amplitude = rng.rayleigh(amp_median_m / np.sqrt(2 * np.log(2)), n_sc)
    xpr_db = float(sc.get("xpr_db", 11.0))  # TR 38.901 InH-Office LOS XPR mean, Table 7.5-6
    phases = np.exp(2j * np.pi * rng.random((n_sc, 2, 2)))
    mag = np.ones((n_sc, 2, 2))
    mag[:, 0, 1] = mag[:, 1, 0] = 10 ** (-xpr_db / 20)
    return Scatterers(position_m=position, amplitude_m=amplitude, jones=mag * phases)


def survey_grid(
    room: Room | None = None,
    *,
    n_lines: int = 8,
    line_length_m: float = 5.0,
    line_spacing_m: float = 0.5,
    step_m: float = 0.01,
) -> np.ndarray:
    """The paper's survey grid: ``n_lines`` lines along x, ``step_m`` apart along each line.

    Returns ``[n_lines * n_points, 2]`` float64 positions in metres, line by line (reference.md §1: 8 lines
    of 5 m, 50 cm apart; 1 cm steps; 8 x 500 = 4000 points, the release keeps 3983). The grid starts at the
    room's survey-area corner (the origin when ``room`` is None).
    """
    origin = np.zeros(2) if room is None else room.survey_min_m
    n_points = int(round(line_length_m / step_m))
    x = origin[0] + step_m * np.arange(n_points)
    y = origin[1] + line_spacing_m * np.arange(n_lines)
    xx, yy = np.meshgrid(x, y)
    return np.stack([xx.ravel(), yy.ravel()], axis=1)


def centroid_errors_m(positions_m: np.ndarray) -> np.ndarray:
    """``[N]`` distances from each position ``[N, 2]`` to their centroid: the no-information baseline."""
    p = np.asarray(positions_m, dtype=np.float64)
    return np.linalg.norm(p - p.mean(axis=0), axis=1)
