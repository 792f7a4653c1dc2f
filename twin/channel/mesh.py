"""A room from a mesh scene (``.obj``, ``.glb``/``.gltf``, ``.ply``, anything trimesh reads).

Each mesh (an OBJ object or group, a glTF node, a PLY file) is named after its ITU-R P.2040 material
(``concrete``, ``metal_cabinet``, ``wood-desk.001``: the longest material name the mesh's name starts
with), or the room file's ``[mesh_materials]`` table maps a mesh's name to a material.

How the image-source engine reads the scene:

* the room box is the scene's axis-aligned bounds; the faces that lie in a plane of the bounds (within
  :data:`PLANE_TOL_M`) are its walls, floor and ceiling, and each side takes the material of the mesh
  with the most area on it (every side must have one);
* every other connected part of a mesh is an obstacle, which must be a closed (watertight) solid: paths
  through it lose its material's penetration loss (:mod:`opencsi.twin.channel.obstacles`) and its surface
  carries
  the room's scatterers.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.errors import ConfigError
from opencsi.twin.channel.materials import ITU_P2040_MATERIALS
from opencsi.twin.channel.obstacles import Obstacle

#: how far a face may lie from a plane of the bounds and still count as wall, floor or ceiling
PLANE_TOL_M = 0.01
_SIDES = ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")


@dataclass(frozen=True)
class MeshScene:
    """What a room takes from a mesh scene."""

    box_min_m: np.ndarray
    box_max_m: np.ndarray
    materials: tuple[str, ...]
    obstacles: tuple[Obstacle, ...]


def material_of(mesh_name: str, mapping: dict, where: str) -> str:
    """The ITU-R P.2040 material of a mesh: ``mapping[mesh_name]`` or the longest material name that
    ``mesh_name`` starts with; a :class:`ConfigError` naming the mesh otherwise."""
    name = str(mapping.get(mesh_name, mesh_name))
    low = name.lower()
    hits = [m for m in ITU_P2040_MATERIALS if low == m or low.startswith(m) and not low[len(m)].isalpha()]
    if not hits:
        known = ", ".join(sorted(ITU_P2040_MATERIALS))
        raise ConfigError(
            f"{where}: mesh {mesh_name!r}: unknown material {name!r} (name each mesh after an ITU-R P.2040 "
            f"material, or map it in [mesh_materials]); known materials: {known}"
        )
    return max(hits, key=len)


def _named_meshes(path: Path, where: str) -> list[tuple[str, object]]:
    """The named meshes of a scene file (each with faces), a ConfigError naming ``where`` if unreadable."""
    import trimesh  # heavy: only a room with a mesh scene pays for it

    try:
        extra = (
            {"split_objects": True, "split_groups": True, "group_material": False}
            if path.suffix.lower() == ".obj"
            else {}
        )
        loaded = trimesh.load(str(path), force="scene", **extra)
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds for a bad file
        raise ConfigError(f"{where}: cannot read mesh {path}: {type(exc).__name__}: {exc}") from None
    out = []
    for node in loaded.graph.nodes_geometry:
        transform, geom_name = loaded.graph[node]
        geom = loaded.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        out.append(
            (
                str(geom_name if len(loaded.geometry) > 1 else geom_name or path.stem),
                geom.copy().apply_transform(transform),
            )
        )
    if len(out) == 1 and path.suffix.lower() == ".ply":
        out = [(path.stem, out[0][1])]
    return out


def load_mesh_scene(path: Path, mapping: dict, where: str) -> MeshScene:
    """Read a mesh scene into a room's box, side materials and obstacles (see the module's doc)."""
    if not path.is_file():
        raise ConfigError(f"{where}: mesh: no file {path}")
    meshes = _named_meshes(path, f"{where}: mesh {path.name}")
    if not meshes:
        raise ConfigError(f"{where}: mesh {path}: the scene has no faces (an empty mesh)")
    where_mesh = f"{where}: mesh {path.name}"
    named = [(n, material_of(n, mapping, where_mesh), m) for n, m in meshes]
    verts = np.concatenate([np.asarray(m.vertices) for _, _, m in named])
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    if np.any(hi - lo <= PLANE_TOL_M):
        raise ConfigError(f"{where_mesh}: the scene is flat ({lo.tolist()} .. {hi.tolist()})")
    side_area = np.zeros((6, len(named)))
    obstacles = []
    for j, (name, material, mesh) in enumerate(named):
        for k, part in enumerate(_connected_parts(mesh)):
            label = name if k == 0 else f"{name}#{k}"
            obstacle, area = _scene_part(label, material, part, lo, hi, where_mesh)
            if obstacle is not None:
                obstacles.append(obstacle)
            else:
                side_area[:, j] += area
    materials = []
    for s in range(6):
        if side_area[s].max() <= 0:
            raise ConfigError(
                f"{where_mesh}: no face on the {_SIDES[s]} side of the scene's bounds "
                f"({lo.tolist()} .. {hi.tolist()}): the image-source engine needs walls, floor and ceiling "
                "there"
            )
        materials.append(named[int(np.argmax(side_area[s]))][1])
    return MeshScene(lo, hi, tuple(materials), tuple(obstacles))


def _connected_parts(mesh: Any) -> Iterator[Any]:
    """The connected parts of a mesh, each as it is (not Trimesh.split: it closes open parts)."""
    import trimesh  # heavy: only a room with a mesh scene pays for it

    mesh.merge_vertices()
    comps = trimesh.graph.connected_components(
        mesh.face_adjacency, nodes=np.arange(len(mesh.faces)), min_len=1
    )
    return (mesh.submesh([np.sort(c)], append=True) for c in comps)


def _scene_part(
    label: str, material: str, part: Any, lo: np.ndarray, hi: np.ndarray, where_mesh: str
) -> tuple[Obstacle | None, np.ndarray | None]:
    """A part of the scene as an obstacle (a closed solid inside the box) or its ``[6]`` area (m^2) on the
    box's sides (walls, floor, ceiling); any other part is a ConfigError."""
    tri = np.asarray(part.triangles)
    area = np.asarray(part.area_faces)
    on_side = np.zeros((6, len(tri)), dtype=bool)
    for s in range(6):
        axis, value = s // 2, (lo, hi)[s % 2][s // 2]
        on_side[s] = np.all(np.abs(tri[:, :, axis] - value) <= PLANE_TOL_M, axis=1)
    if part.is_watertight and not on_side.any(axis=0).all():
        if part.volume <= 0:
            raise ConfigError(f"{where_mesh}: mesh {label!r} encloses no volume (inverted normals?)")
        obstacle = Obstacle(
            label,
            material,
            part.bounds[0].copy(),
            part.bounds[1].copy(),
            np.asarray(part.triangles, dtype=np.float64),
        )
        return obstacle, None
    if not on_side.any(axis=0).all():
        raise ConfigError(
            f"{where_mesh}: mesh {label!r} is not watertight (an open surface inside the room): "
            "obstacles must be closed solids; walls, floor and ceiling must lie on the scene's "
            "bounding box"
        )
    return None, (on_side * area[None]).sum(axis=1)


def room_scene(room) -> list[tuple[str, str, object]]:
    """A room as named meshes ``[(name, material, trimesh.Trimesh), ...]``: one quad per wall, floor and
    ceiling (normals into the room), one mesh per obstacle. For exports (Sionna RT, ``.obj`` files)."""
    import trimesh  # heavy: only an export pays for it

    lo, hi = room.box_min_m, room.box_max_m
    out = []
    for s, side in enumerate(_SIDES):
        axis, at_max = s // 2, s % 2
        others = [a for a in range(3) if a != axis]
        corners = []
        for u, v in ((0, 0), (1, 0), (1, 1), (0, 1)):
            p = np.empty(3)
            p[axis] = (lo, hi)[at_max][axis]
            p[others[0]] = (lo, hi)[u][others[0]]
            p[others[1]] = (lo, hi)[v][others[1]]
            corners.append(p)
        quad = trimesh.Trimesh(np.array(corners), [[0, 1, 2], [0, 2, 3]], process=False)
        normal = np.zeros(3)
        normal[axis] = -1.0 if at_max else 1.0
        if np.dot(quad.face_normals[0], normal) < 0:
            quad.invert()
        out.append((side, room.materials[s], quad))
    for ob in room.obstacles:
        if ob.triangles_m is None:
            mesh = trimesh.creation.box(bounds=np.stack([ob.lo_m, ob.hi_m]))
        else:
            n = len(ob.triangles_m)
            mesh = trimesh.Trimesh(ob.triangles_m.reshape(-1, 3), np.arange(3 * n).reshape(n, 3))
            mesh.merge_vertices()
        out.append((ob.name, ob.material, mesh))
    return out
