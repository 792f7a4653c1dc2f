"""Tape layouts on a light floor: polylines of black tape rendered into a reflectance raster.

Tape edges are exact: each pixel's value is its coverage by the tape (distance from the pixel centre to
the centreline against half the tape width, antialiased over one pixel).

The raster is what the ground IR sensors see: ``uint8`` reflectance (255 = light floor, 0 = black tape)
at ``resolution_m`` per pixel (≤ 1 mm). Row ``i`` covers ``y = origin_y_m + i * resolution_m`` (rows
grow with y, unlike an image file), column ``j`` covers ``x = origin_x_m + j * resolution_m``.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from opencsi.config import FloorConfig
from opencsi.errors import FormatError
from opencsi.floors.painted import image_to_world, reflectance_of, world_to_image_affine

FLOOR_LEVEL = 255
#: the rendered floors this process keeps (:meth:`Floor.from_config`), in raster bytes: the follower
#: suite's fourteen floors take ~17 MB, and a workbench run drives each once per follower (a tuning run
#: once per trial), so each is rendered once
RENDER_CACHE_BYTES = 64 * 2**20
_RENDERED: OrderedDict[str, Floor] = OrderedDict()


def clear_render_cache() -> None:
    """Forget the floors :meth:`Floor.from_config` rendered (a benchmark starts each run as a fresh
    process would)."""
    _RENDERED.clear()


def _segment_distance_px(
    dist: np.ndarray, arc: np.ndarray, a: np.ndarray, b: np.ndarray, s0_px: float, reach_px: float
) -> None:
    """Lower ``dist`` (pixels) to the distance from each pixel centre to segment a-b, near the segment, and
    set ``arc`` to the arc length (pixels, ``s0_px`` at ``a``) of the nearest point where it did."""
    rows, cols = dist.shape
    c0 = max(int(math.floor(min(a[0], b[0]) - reach_px)), 0)
    c1 = min(int(math.ceil(max(a[0], b[0]) + reach_px)) + 1, cols)
    r0 = max(int(math.floor(min(a[1], b[1]) - reach_px)), 0)
    r1 = min(int(math.ceil(max(a[1], b[1]) + reach_px)) + 1, rows)
    if c0 >= c1 or r0 >= r1:
        return
    yy, xx = np.mgrid[r0:r1, c0:c1].astype(np.float32)
    ab = (b - a).astype(np.float32)
    denom = max(float(ab @ ab), 1e-12)
    t = np.clip(((xx - a[0]) * ab[0] + (yy - a[1]) * ab[1]) / denom, 0.0, 1.0)
    d = np.hypot(xx - (a[0] + t * ab[0]), yy - (a[1] + t * ab[1]))
    win = (slice(r0, r1), slice(c0, c1))
    closer = d < dist[win]
    dist[win][closer] = d[closer]
    arc[win][closer] = (s0_px + t * math.sqrt(denom))[closer]


def _mottle(shape: tuple[int, int], px_m: float, scale_m: float, sd: float, seed: int) -> np.ndarray:
    """Smooth reflectance variation ``[rows, cols]`` float32 of standard deviation about ``sd``: Gaussian
    values on a grid ``scale_m`` apart, interpolated (bicubic)."""
    # heavy (OpenCV): only the floors that resample images load it
    import cv2

    rng = np.random.default_rng(seed)
    step = max(int(round(scale_m / px_m)), 1)
    coarse = rng.normal(0.0, sd, size=(shape[0] // step + 3, shape[1] // step + 3)).astype(np.float32)
    big = cv2.resize(coarse, (coarse.shape[1] * step, coarse.shape[0] * step), interpolation=cv2.INTER_CUBIC)
    return big[step : step + shape[0], step : step + shape[1]]


@dataclasses.dataclass(frozen=True)
class TapeLine:
    """How one line's tape is laid: width, the stretches without tape, reflectance along it."""

    width_m: float
    #: ``[[from_m, to_m], ...]`` arc-length stretches without tape
    gaps_m: tuple[tuple[float, float], ...] = ()
    #: ``[[s_m, reflectance], ...]`` along the line (empty: black)
    reflectance: tuple[tuple[float, float], ...] = ()

    def level(self, s_m: np.ndarray) -> np.ndarray:
        """The tape's reflectance (0..1) at arc lengths ``s_m``."""
        if not self.reflectance:
            return np.zeros_like(s_m)
        pts = np.asarray(self.reflectance, dtype=np.float64)
        return np.interp(s_m, pts[:, 0], pts[:, 1]).astype(s_m.dtype)


def tape_coverage(lines_px: Sequence[np.ndarray], shape: tuple[int, int], half_width_px: float) -> np.ndarray:
    """How much of each pixel black tape covers: float32 ``[rows, cols]`` in [0, 1].

    Aseba Playground's ground texture comes from it; the twin's floor raster (:meth:`Floor.render`) runs
    the same segment distances line by line, to lay each line's width, gaps and reflectance.
    ``lines_px`` are polylines ``[n, 2]`` in pixel coordinates (column, row;
    pixel centres at whole numbers); the tape is ``2 * half_width_px`` wide around them, its edges exact
    and antialiased over one pixel. Distances are computed only near each segment.
    """
    dist = np.full(shape, np.inf, dtype=np.float32)
    arc = np.zeros(shape, dtype=np.float32)  # arc length along the tape: unused by a uniform tape
    for poly in lines_px:
        s_px = 0.0
        for a, b in zip(poly[:-1], poly[1:], strict=True):
            _segment_distance_px(dist, arc, a, b, s_px, half_width_px + 2.0)
            s_px += float(np.linalg.norm(b - a))
    return np.clip(half_width_px + 0.5 - dist, 0.0, 1.0)


def _lay_tape(base: np.ndarray, pp: np.ndarray, tape: TapeLine, px: float) -> None:
    """Lay one tape polyline ``pp`` (pixels) over the reflectance raster ``base``, in place."""
    shape = base.shape
    half_px = 0.5 * tape.width_m / px
    reach = half_px + 2.0
    c0 = max(int(math.floor(pp[:, 0].min() - reach)), 0)
    c1 = min(int(math.ceil(pp[:, 0].max() + reach)) + 1, shape[1])
    r0 = max(int(math.floor(pp[:, 1].min() - reach)), 0)
    r1 = min(int(math.ceil(pp[:, 1].max() + reach)) + 1, shape[0])
    if c0 >= c1 or r0 >= r1:
        return
    win = (slice(r0, r1), slice(c0, c1))
    dist = np.full((r1 - r0, c1 - c0), np.inf, dtype=np.float32)
    arc = np.zeros_like(dist)
    s_px = 0.0
    for a, b in zip(pp[:-1], pp[1:], strict=True):
        off = np.array([c0, r0], dtype=np.float64)
        _segment_distance_px(dist, arc, a - off, b - off, s_px, reach)
        s_px += float(np.linalg.norm(b - a))
    # exact tape edges, antialiased over one pixel: coverage of the pixel by the tape
    coverage = np.clip(half_px + 0.5 - dist, 0.0, 1.0)
    s_m = arc * np.float32(px)
    for g0, g1 in tape.gaps_m:
        coverage[(s_m >= g0) & (s_m < g1)] = 0.0
    level = tape.level(s_m)
    base[win] = base[win] * (1.0 - coverage) + level * coverage


@dataclasses.dataclass(frozen=True)
class Floor:
    """A rendered tape layout.

    Attributes:
        lines: polylines in metres, each ``[n_points, 2]`` float64 (x, y), followed from the first point.
        tape_width_m: tape width.
        resolution_m: raster pixel size.
        origin_m: floor coordinates of the centre of pixel ``[0, 0]``.
        raster: ``[rows, cols]`` uint8 reflectance, rows along +y.
    """

    lines: tuple[np.ndarray, ...]
    tape_width_m: float
    resolution_m: float
    origin_m: tuple[float, float]
    raster: np.ndarray
    #: patches of ambient infrared light, ``(x_m, y_m, radius_m, level, edge_m)`` each
    ambient_patches: tuple[tuple[float, float, float, float, float], ...] = ()
    #: what was computed from a read-only raster, by key (:meth:`derived`)
    _derived: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def derived(self, key: Any, make: Callable[[], Any]) -> Any:
        """``make()``, kept under ``key`` while this floor's raster is read-only (a floor of
        :meth:`from_config`: the worlds sharing it share what is made from it, e.g. the ground sensors'
        blurred reflectance); computed afresh each time for a raster that may change."""
        if self.raster.flags.writeable:
            return make()
        if key not in self._derived:
            self._derived[key] = make()
        return self._derived[key]

    @classmethod
    def from_config(cls, cfg: FloorConfig) -> Floor:
        """The floor a ``[floor]`` table describes. Rendered once per process for the same table (up to
        :data:`RENDER_CACHE_BYTES` of rasters, least recently used dropped first): the floor is data, and
        its raster is made read-only so that the worlds sharing it cannot change it."""
        key = repr(cfg)
        floor = _RENDERED.get(key)
        if floor is not None:
            _RENDERED.move_to_end(key)
            return floor
        floor = cls._from_config(cfg)
        floor.raster.setflags(write=False)
        if floor.raster.nbytes <= RENDER_CACHE_BYTES:
            _RENDERED[key] = floor
            while sum(f.raster.nbytes for f in _RENDERED.values()) > RENDER_CACHE_BYTES:
                _RENDERED.popitem(last=False)
        return floor

    @classmethod
    def _from_config(cls, cfg: FloorConfig) -> Floor:
        if cfg.image:
            floor = cls.painted(
                cfg.image,
                cfg.pixel_m,
                cfg.origin_m,
                cfg.rotation_deg,
                [line.points for line in cfg.lines],
                tape_width_m=cfg.tape_width_m,
                resolution_m=cfg.resolution_m,
                margin_m=cfg.margin_m,
            )
            patches = tuple(
                (a.center_m[0], a.center_m[1], a.radius_m, a.level, a.edge_m) for a in cfg.ambient
            )
            return dataclasses.replace(floor, ambient_patches=patches)
        tapes = [
            TapeLine(line.width_m or cfg.tape_width_m, line.gaps_m, line.tape_reflectance)
            for line in cfg.lines
        ]
        floor = cls.render(
            [line.points for line in cfg.lines],
            cfg.tape_width_m,
            cfg.resolution_m,
            cfg.margin_m,
            tapes=tapes,
            floor_reflectance=cfg.floor_reflectance,
            mottle=(cfg.mottle_sd, cfg.mottle_scale_m, cfg.mottle_seed),
        )
        patches = tuple((a.center_m[0], a.center_m[1], a.radius_m, a.level, a.edge_m) for a in cfg.ambient)
        return dataclasses.replace(floor, ambient_patches=patches)

    def ambient(self, points_m: np.ndarray) -> np.ndarray | None:
        """``prox.ground.ambiant`` (0..1023) at floor points ``[..., 2]``; ``None`` on a floor without
        ambient light (the common case, so that callers skip the work)."""
        if not self.ambient_patches:
            return None
        pts = np.asarray(points_m, dtype=np.float64)
        out = np.zeros(pts.shape[:-1])
        for x, y, r, level, edge in self.ambient_patches:
            d = np.hypot(pts[..., 0] - x, pts[..., 1] - y)
            w = np.clip(1.0 - (d - r) / edge, 0.0, 1.0) if edge > 0 else (d <= r).astype(float)
            out = np.maximum(out, level * w)
        return out

    @classmethod
    def render(
        cls,
        lines: Sequence[Sequence[Sequence[float]]],
        tape_width_m: float = 0.019,
        resolution_m: float = 0.001,
        margin_m: float = 0.3,
        *,
        tapes: Sequence[TapeLine] | None = None,
        floor_reflectance: float = 1.0,
        mottle: tuple[float, float, int] = (0.0, 0.03, 0),
    ) -> Floor:
        """Render polylines (metres) of tape ``tape_width_m`` wide into a raster with ``margin_m`` around.

        ``tapes`` (one per line) give a line its own width, gaps and reflectance along it; the bare floor
        has ``floor_reflectance``, mottled by ``mottle = (sd, scale_m, seed)``. Crossing tapes darken each
        other (each line covers what is below it by its pixel coverage).
        """
        if not 0 < resolution_m <= 0.001:
            raise ValueError(f"resolution_m must be in (0, 0.001] (≤ 1 mm per pixel), got {resolution_m}")
        polys = tuple(np.asarray(line, dtype=np.float64).reshape(-1, 2) for line in lines)
        if not polys:
            raise ValueError("a floor needs at least one tape line")
        allpts = np.concatenate(polys)
        lo = allpts.min(axis=0) - margin_m
        hi = allpts.max(axis=0) + margin_m
        shape = (
            int(math.ceil((hi[1] - lo[1]) / resolution_m)) + 1,
            int(math.ceil((hi[0] - lo[0]) / resolution_m)) + 1,
        )
        px = resolution_m
        base = np.full(shape, np.float32(floor_reflectance))
        if mottle[0] > 0:
            base = np.clip(base + _mottle(shape, px, mottle[1], mottle[0], int(mottle[2])), 0.0, 1.0)
        if tapes is None:
            tapes = [TapeLine(tape_width_m)] * len(polys)
        for poly, tape in zip(polys, tapes, strict=True):
            _lay_tape(base, (poly - lo) / px, tape, px)
        raster = np.round(FLOOR_LEVEL * base).astype(np.uint8)
        return cls(polys, float(tape_width_m), float(resolution_m), (float(lo[0]), float(lo[1])), raster)

    @classmethod
    def painted(
        cls,
        image: str,
        pixel_m: float,
        origin_m: tuple[float, float] = (0.0, 0.0),
        rotation_deg: float = 0.0,
        lines: Sequence[Sequence[Sequence[float]]] = (),
        *,
        tape_width_m: float = 0.019,
        resolution_m: float = 0.001,
        margin_m: float = 0.3,
    ) -> Floor:
        """A painted floor: the image's reflectance (:func:`opencsi.floors.painted.reflectance_of`) placed
        in the world (``pixel_m`` per pixel, its lower-left corner at ``origin_m``, turned by
        ``rotation_deg``) and resampled (bilinear) into the raster the sensors see, ``resolution_m`` per
        pixel with ``margin_m`` of white floor around the image; ``lines`` are its centrelines (the
        config's, or traced), for scoring and start-up. The sensors read it exactly as a polyline floor's
        raster."""
        # heavy (OpenCV): only the floors that resample images load it
        import cv2

        if not 0 < resolution_m <= 0.001:
            raise ValueError(f"resolution_m must be in (0, 0.001] (≤ 1 mm per pixel), got {resolution_m}")
        refl = reflectance_of(image)
        rows, cols = refl.shape
        corners = image_to_world(
            np.array([[-0.5, -0.5], [cols - 0.5, -0.5], [-0.5, rows - 0.5], [cols - 0.5, rows - 0.5]]),
            refl.shape,
            pixel_m,
            origin_m,
            rotation_deg,
        )
        # the raster's pixel centres on the image's grid (half a raster pixel in from the image's
        # corner): at pixel_m == resolution_m, unturned, each raster pixel is an image pixel, exactly
        pad = math.ceil(margin_m / resolution_m - 1e-9) * resolution_m
        lo = corners.min(axis=0) + 0.5 * resolution_m - pad
        span = corners.max(axis=0) - corners.min(axis=0)
        n = np.maximum(np.round(span / resolution_m - 1e-9).astype(int), 1)
        shape = (int(n[1] + 2 * round(pad / resolution_m)), int(n[0] + 2 * round(pad / resolution_m)))
        # raster pixel (col j, row i) is the world point lo + (j, i) * resolution_m: composed with the
        # world -> image map, one affine warp (its inverse map) samples the image for every raster pixel
        to_image = world_to_image_affine(refl.shape, pixel_m, origin_m, rotation_deg)
        to_world = np.array([[resolution_m, 0.0, lo[0]], [0.0, resolution_m, lo[1]], [0.0, 0.0, 1.0]])
        m = to_image @ to_world
        level = cv2.warpAffine(
            np.ascontiguousarray(refl),
            m,
            (shape[1], shape[0]),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=1.0,
        )
        raster = np.round(FLOOR_LEVEL * np.clip(level, 0.0, 1.0)).astype(np.uint8)
        polys = tuple(np.asarray(line, dtype=np.float64).reshape(-1, 2) for line in lines)
        return cls(polys, float(tape_width_m), float(resolution_m), (float(lo[0]), float(lo[1])), raster)

    @property
    def size_m(self) -> tuple[float, float]:
        rows, cols = self.raster.shape
        return (cols * self.resolution_m, rows * self.resolution_m)

    def reflectance(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray:
        """Reflectance in [0, 1] at floor points (bilinear); outside the raster: light floor (1.0)."""
        x = (np.asarray(x_m, dtype=np.float64) - self.origin_m[0]) / self.resolution_m
        y = (np.asarray(y_m, dtype=np.float64) - self.origin_m[1]) / self.resolution_m
        rows, cols = self.raster.shape
        x0 = np.floor(x).astype(np.int64)
        y0 = np.floor(y).astype(np.int64)
        fx, fy = x - x0, y - y0
        out = np.zeros(np.broadcast(x, y).shape, dtype=np.float64)
        for dy, wy in ((0, 1 - fy), (1, fy)):
            for dx, wx in ((0, 1 - fx), (1, fx)):
                r, c = y0 + dy, x0 + dx
                inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
                val = np.full(out.shape, float(FLOOR_LEVEL))
                val[inside] = self.raster[r[inside], c[inside]]
                out += wx * wy * val
        return out / FLOOR_LEVEL

    def distance_to_tape_m(self, x_m: float, y_m: float) -> float:
        """Distance from a point to the nearest tape centreline (metres)."""
        p = np.array([x_m, y_m], dtype=np.float64)
        best = math.inf
        for poly in self.lines:
            a, b = poly[:-1], poly[1:]
            ab = b - a
            t = np.clip(
                np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-30), 0, 1
            )
            d = np.linalg.norm(a + t[:, None] * ab - p, axis=1)
            best = min(best, float(d.min()))
        return best

    def line_length_m(self, index: int) -> float:
        """Length of tape line ``index`` along its polyline."""
        return float(np.linalg.norm(np.diff(self.lines[index], axis=0), axis=1).sum())

    def texture_image(self, max_px: int = 4096) -> np.ndarray:
        """The raster as an image for a floor texture: ``[h, w, 3]`` uint8 RGB, top row = largest y.

        Downsampled by area averaging (opencv) so that neither side exceeds ``max_px`` pixels.
        """
        # heavy (OpenCV): only the floors that resample images load it
        import cv2

        img = np.ascontiguousarray(self.raster[::-1])
        rows, cols = img.shape
        f = min(1.0, max_px / max(rows, cols))
        if f < 1.0:
            size = (max(int(cols * f), 1), max(int(rows * f), 1))
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        return np.repeat(img[:, :, None], 3, axis=2)

    def write_texture(self, path, max_px: int = 4096):
        """Write :meth:`texture_image` as a PNG (PyBullet's ``loadTexture`` reads files); returns the path."""
        # heavy (OpenCV): only the floors that resample images load it
        import cv2

        if not cv2.imwrite(str(path), self.texture_image(max_px)):
            raise FormatError(f"{path}: could not write the floor texture PNG")
        return path
