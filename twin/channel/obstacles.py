"""Obstacles of a room: closed solids (furniture boxes, mesh objects) that a path passes through at a loss.

A path is a polyline (Dot -> reflection points -> antenna, or Dot -> scatterer -> antenna). Every segment
is tested against every obstacle: first the obstacle's axis-aligned bounding box (a slab test, exact for
box furniture), then, for a mesh obstacle whose box the segment meets, its triangles (Moller-Trumbore);
a closed solid is entered and left once per two crossings. Each penetration costs the obstacle's loss.

Penetration loss per material: 3GPP TR 38.901 V17 Table 7.4.3-1 (``L = a + b f``, f in GHz): standard
multi-pane glass 2 + 0.2 f, IRR glass 23 + 0.3 f, concrete 5 + 4 f, wood 4.85 + 0.12 f. The table has no
entry for the boards (plasterboard, chipboard, ceiling board, floorboard): they take wood's, an
assumption; brick takes concrete's; metal is opaque in the table's sense, 40 dB (an assumption standing
for the little that diffracts round a cabinet). A room may set ``loss_db`` per obstacle instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: TR 38.901 Table 7.4.3-1: material -> (a dB, b dB/GHz) of ``L = a + b f_GHz``
PENETRATION_LOSS_DB: dict[str, tuple[float, float]] = {
    "glass": (2.0, 0.2),
    "concrete": (5.0, 4.0),
    "brick": (5.0, 4.0),
    "wood": (4.85, 0.12),
    "plasterboard": (4.85, 0.12),
    "chipboard": (4.85, 0.12),
    "ceiling_board": (4.85, 0.12),
    "floorboard": (4.85, 0.12),
    "metal": (40.0, 0.0),
    "vacuum": (0.0, 0.0),
}

_EPS = 1e-9


def penetration_loss_db(material: str, f_hz: float) -> float:
    """The loss of one pass through an obstacle of ``material`` at ``f_hz`` (TR 38.901 Table 7.4.3-1)."""
    a, b = PENETRATION_LOSS_DB[material]
    return a + b * f_hz / 1e9


@dataclass(frozen=True)
class Obstacle:
    """A closed solid inside the room.

    Attributes:
        name: label (the room file's item or the mesh group).
        material: ITU-R P.2040 material name.
        lo_m, hi_m: ``[3]`` corners of its axis-aligned bounding box.
        triangles_m: ``[T, 3, 3]`` float64 triangles of its surface, or None for an axis-aligned box
            (the bounding box is the solid).
        loss_db: loss of one pass through it; None for the material's (:func:`penetration_loss_db`).
    """

    name: str
    material: str
    lo_m: np.ndarray
    hi_m: np.ndarray
    triangles_m: np.ndarray | None = None
    loss_db: float | None = None

    def loss_at(self, f_hz: float) -> float:
        return penetration_loss_db(self.material, f_hz) if self.loss_db is None else float(self.loss_db)

    @property
    def area_m2(self) -> float:
        if self.triangles_m is None:
            s = self.hi_m - self.lo_m
            return float(2 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2]))
        e1 = self.triangles_m[:, 1] - self.triangles_m[:, 0]
        e2 = self.triangles_m[:, 2] - self.triangles_m[:, 0]
        return float(0.5 * np.linalg.norm(np.cross(e1, e2), axis=1).sum())

    def contains(self, points_m: np.ndarray) -> np.ndarray:
        """``[N]`` bool: points inside the bounding box (inside the solid for a box)."""
        p = np.asarray(points_m, dtype=np.float64)
        return np.all((p > self.lo_m) & (p < self.hi_m), axis=-1)


def _slab(a: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``[N]`` bool: the segments ``a + t d`` (``t`` in (0, 1)) meet the open box ``(lo, hi)``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (lo - a) * inv
        t1 = (hi - a) * inv
    tmin = np.nanmax(np.minimum(t0, t1), axis=-1)
    tmax = np.nanmin(np.maximum(t0, t1), axis=-1)
    # a segment parallel to a slab and outside it gives t0 = t1 = +-inf of one sign: excluded by tmin < tmax
    return (tmax > tmin + _EPS) & (tmax > _EPS) & (tmin < 1 - _EPS)


def _triangle_crossings(a: np.ndarray, d: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """``[N]`` int: how many of the triangles ``tri [T, 3, 3]`` the segments ``a + t d`` cross."""
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]  # [T, 3]
    count = np.zeros(len(a), dtype=np.int64)
    for lo in range(0, len(a), 4096):  # bound the [n, T] temporaries
        aa, dd = a[lo : lo + 4096, None, :], d[lo : lo + 4096, None, :]
        p = np.cross(dd, e2[None])  # [n, T, 3]
        det = np.einsum("ntk,tk->nt", p, e1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = aa - v0[None]
        u = np.einsum("ntk,ntk->nt", s, p) * inv
        q = np.cross(s, e1[None])
        v = np.einsum("ntk,ntk->nt", dd, q) * inv
        t = np.einsum("tk,ntk->nt", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > _EPS) & (t < 1 - _EPS)
        count[lo : lo + 4096] = hit.sum(axis=1)
    return count


def segment_loss_db(a_m: np.ndarray, b_m: np.ndarray, obstacles, f_hz: float) -> np.ndarray:
    """Total penetration loss of the segments ``a_m -> b_m`` (``[..., 3]`` each) through the obstacles.

    Returns an array of the segments' shape without the last axis, in dB (0 where nothing is in the way).
    """
    a_m, b_m = np.broadcast_arrays(np.asarray(a_m, dtype=np.float64), np.asarray(b_m, dtype=np.float64))
    shape = a_m.shape[:-1]
    a = a_m.reshape(-1, 3)
    d = b_m.reshape(-1, 3) - a
    loss = np.zeros(len(a))
    for ob in obstacles:
        hit = _slab(a, d, ob.lo_m, ob.hi_m)
        if not hit.any():
            continue
        idx = np.flatnonzero(hit)
        if ob.triangles_m is None:
            passes = np.ones(len(idx))
        else:
            # entering and leaving a closed solid is two crossings; one (an end inside) counts as a pass
            passes = np.ceil(_triangle_crossings(a[idx], d[idx], ob.triangles_m) / 2)
        loss[idx] += passes * ob.loss_at(f_hz)
    return loss.reshape(shape)


def sample_surfaces(obstacles, count: int, rng: np.random.Generator) -> np.ndarray:
    """``[count, 3]`` points uniform over the surfaces of the given obstacles (by area)."""
    tris = []
    for ob in obstacles:
        if ob.triangles_m is not None:
            tris.append(ob.triangles_m)
        else:
            # heavy (trimesh): loaded only when scatterers are drawn on a box obstacle
            import trimesh

            box = trimesh.creation.box(bounds=np.stack([ob.lo_m, ob.hi_m]))
            tris.append(np.asarray(box.triangles))
    t = np.concatenate(tris)
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    pick = rng.choice(len(t), size=count, p=area / area.sum())
    r1, r2 = rng.random(count), rng.random(count)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], axis=1)
    return np.einsum("nk,nkd->nd", w, t[pick])


def moving_box_loss_db(a_m: np.ndarray, b_m: np.ndarray, boxes) -> np.ndarray:
    """Loss of segments ``[L, ..., 3]`` through boxes that differ per position: ``boxes`` is a sequence of
    ``(lo_m [L, 3], hi_m [L, 3], loss_db)`` (people walking through the room while the survey records)."""
    a_m, b_m = np.broadcast_arrays(np.asarray(a_m, dtype=np.float64), np.asarray(b_m, dtype=np.float64))
    shape = a_m.shape[:-1]
    L = shape[0]
    a = a_m.reshape(L, -1, 3)
    d = b_m.reshape(L, -1, 3) - a
    loss = np.zeros(a.shape[:2])
    for lo, hi, loss_db in boxes:
        loss += _slab(a, d, lo[:, None, :], hi[:, None, :]) * float(loss_db)
    return loss.reshape(shape)
