"""Painted floors: a floor image read as reflectance, placed in the world, and its dark lines traced.

A ``[floor]`` table may name an image (``image = "floor.png"``) instead of, or beside, its
``[[floor.lines]]``:

- **Reflectance.** The image is read as 8-bit (PNG, or any format OpenCV reads): a grey image's value is
  the reflectance (255 = the white floor, 1.0; 0 = black tape, 0.0), linear in the 8-bit value as the
  polyline floor's raster is (no gamma); an RGB image goes through its luminance, ITU-R BT.601's
  ``Y = 0.299 R + 0.587 G + 0.114 B`` (OpenCV's ``COLOR_BGR2GRAY``); an alpha channel is laid over white
  (a transparent pixel is bare floor). Other depths (16-bit, float) are refused by name.
- **Placement.** Each pixel is ``pixel_m`` square; ``origin_m`` is the world position of the image's
  lower-left corner and ``rotation_deg`` turns the image about it, counter-clockwise (image rows run
  down, the world's y up: the image is seen from above as it is drawn).
- **Centrelines.** The scoring and start-up lines are the ``[[floor.lines]]`` when given; otherwise they
  are traced (:func:`trace_lines`): the box of the image that holds the ink, averaged to
  :data:`TRACE_PIXEL_M` where the image is finer, is thresholded (reflectance below 0.5) and thinned to
  its skeleton, and the skeleton's branches chained into lines that run straight through each crossing
  (:mod:`opencsi.floors.skeleton`: a crossing thinned to two 3-way junctions and a short bridge
  included); a chain that comes back to where it began is a closed loop. A skeleton that cannot be read
  that way (a junction of three branches that is not half a crossing, or of more than four, a dark
  region wider than tape can be) is a :class:`~opencsi.errors.ConfigError` naming the place in metres
  and in image pixels.
- **Start rule** (a traced line, which has no start of its own): an open line starts at its end nearest
  the image's origin (its lower-left corner); a closed loop starts at its point nearest the origin,
  heading along the loop in the direction nearer to the world's +x. Lines are numbered by the distance of
  their start from the origin, nearest first.
"""

from __future__ import annotations

import functools
import logging
import math
from pathlib import Path

import numpy as np

from opencsi.errors import ConfigError

log = logging.getLogger(__name__)

#: reflectance below this is tape (the middle of white 1.0 and black 0.0)
DARK_BELOW = 0.5
#: dark components smaller than this (pixels) are specks, not tape
SPECK_PX = 16
#: white holes in the dark region smaller than this (m², a 2 x 2 cm square) are a drawing's slips (a thick
#: line's joints), filled before thinning
HOLE_M2 = 0.02**2
#: the dark region is closed (morphology) over this size before thinning: a drawing's slits narrower than
#: it (a thick polyline's notches at its joints) would sprout whiskers on the skeleton
CLOSE_M = 0.005
#: the widest tape a line can be (``[floor] tape_width_m`` is at most 10 cm): a wider dark region is a blot
MAX_WIDTH_M = 0.1
#: the traced lines' point spacing (m): the Projector's segments; the follower suite's arcs use ~1 cm
POINT_SPACING_M = 0.004
#: the finest pixel the tape is thinned at: 1 mm, the twin's floor raster (``[floor] resolution_m`` is at
#: most 1 mm), 12 pixels across the narrowest suite tape; a finer image is averaged to it first
TRACE_PIXEL_M = 0.001
#: an image pixel this much finer than :data:`TRACE_PIXEL_M` is warned of: the ground sensors see a 2 x 2 cm
#: patch (docs/reference.md §2) and the twin samples the floor at 1 mm at the finest, so a quarter-mm pixel
#: holds sixteen times the pixels a 1 mm one does, for nothing a sensor or the tracer sees
FINE_PIXEL_M = TRACE_PIXEL_M / 4


#: the most pixels a floor image may have: 64 megapixels, an 8 m x 8 m floor at 1 mm a pixel (256 MB as
#: float32 reflectance); a larger one is refused from its header, before it is decoded
MAX_FLOOR_PIXELS = 64_000_000


def _check_image_size(p: Path) -> None:
    """Read the image's size from its header (Pillow opens lazily: no pixel is decoded) and refuse one of
    more than :data:`MAX_FLOOR_PIXELS`; an image Pillow cannot size is left to OpenCV to judge."""
    import warnings

    from opencsi.core.door import check_input

    check_input(p, "floor image")
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Pillow's DecompressionBombWarning: the check below says it
        try:
            with Image.open(p) as im:
                w, h = im.size
        except Image.DecompressionBombError as exc:
            raise ConfigError(f"{p}: {exc}; a floor image has at most {MAX_FLOOR_PIXELS} pixels") from None
        except Exception:
            return
    if w * h > MAX_FLOOR_PIXELS:
        raise ConfigError(
            f"{p}: a {w} x {h} image ({w * h} pixels), more than the {MAX_FLOOR_PIXELS} a floor image may "
            "have; scale it down"
        )


def read_reflectance(path: str | Path) -> np.ndarray:
    """The image at ``path`` as reflectance: ``[rows, cols]`` float32 in 0..1, row 0 the image's top.

    Raises:
        ConfigError: no such file, not an image, or not 8-bit.
    """
    import cv2

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such floor image")
    _check_image_size(p)
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ConfigError(f"{p}: not an image OpenCV can read (a PNG, 8-bit grey or RGB)")
    if img.dtype != np.uint8:
        raise ConfigError(f"{p}: a {img.dtype} image; a floor image is 8-bit (grey or RGB, 0..255)")
    if img.ndim == 2:
        return img.astype(np.float32) / 255.0
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ConfigError(f"{p}: an image of shape {img.shape}; expected grey, RGB or RGBA")
    grey = cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_BGR2GRAY).astype(np.float32) / 255.0
    if img.shape[2] == 4:
        alpha = img[:, :, 3].astype(np.float32) / 255.0
        grey = grey * alpha + (1.0 - alpha)  # over the white floor
    return grey


@functools.lru_cache(maxsize=16)
def _read_cached(path: str, mtime_ns: int, size: int) -> np.ndarray:
    out = read_reflectance(path)
    out.setflags(write=False)
    return out


def reflectance_of(path: str | Path) -> np.ndarray:
    """:func:`read_reflectance`, read once per process while the file is unchanged (read-only array)."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        raise ConfigError(f"{p}: no such floor image") from None
    return _read_cached(str(p.resolve()), st.st_mtime_ns, st.st_size)


def image_to_world(
    cols_rows: np.ndarray, shape: tuple[int, int], pixel_m: float, origin_m, rotation_deg: float
) -> np.ndarray:
    """Image positions ``[..., 2]`` (column, row; pixel centres at whole numbers, row 0 the top) in the
    world: ``[..., 2]`` (x_m, y_m)."""
    p = np.asarray(cols_rows, dtype=np.float64)
    u = (p[..., 0] + 0.5) * pixel_m
    v = (shape[0] - (p[..., 1] + 0.5)) * pixel_m
    c, s = math.cos(math.radians(rotation_deg)), math.sin(math.radians(rotation_deg))
    return np.stack([origin_m[0] + c * u - s * v, origin_m[1] + s * u + c * v], axis=-1)


def world_to_image_affine(
    shape: tuple[int, int], pixel_m: float, origin_m, rotation_deg: float
) -> np.ndarray:
    """The ``2 x 3`` affine map from world (x_m, y_m, 1) to image (column, row): the inverse of
    :func:`image_to_world`."""
    c, s = math.cos(math.radians(rotation_deg)), math.sin(math.radians(rotation_deg))
    # local u, v = R^T (world - origin); col = u / px - 0.5, row = rows - v / px - 0.5
    a = np.array([[c, s], [-s, c]]) / pixel_m
    t = -a @ np.asarray(origin_m, dtype=np.float64)
    m = np.vstack([a[0], -a[1]])
    off = np.array([t[0] - 0.5, shape[0] - 0.5 - t[1]])
    return np.column_stack([m, off])


def _smooth(pts: np.ndarray, closed: bool, window: int) -> np.ndarray:
    """A moving average of ``window`` points along a chain (wrapping round a closed one; an open one's
    ends are kept)."""
    if window < 3 or len(pts) < window:
        return pts
    k = np.ones(window) / window
    half = window // 2
    if closed:
        ext = np.concatenate([pts[-half:], pts, pts[:half]])
        return np.column_stack([np.convolve(ext[:, j], k, mode="valid") for j in (0, 1)])[: len(pts)]
    out = pts.copy()
    inner = np.column_stack([np.convolve(pts[:, j], k, mode="valid") for j in (0, 1)])
    out[half : half + len(inner)] = inner
    return out


def _resample(pts: np.ndarray, step: float, closed: bool) -> np.ndarray:
    """Points every ``step`` of arc length along a polyline (its ends kept; a closed one ends at its
    start)."""
    if closed:
        pts = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    pts, s = pts[keep], np.concatenate([[0.0], np.cumsum(seg[seg > 1e-12])])
    n = max(int(math.ceil(s[-1] / step)), 1)
    t = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])])


def _start_by_rule(world: np.ndarray, closed: bool, origin: np.ndarray) -> np.ndarray:
    """The module's start rule applied to a traced line in world metres (a closed one ends at its
    start)."""
    if not closed:
        return (
            world if np.linalg.norm(world[0] - origin) <= np.linalg.norm(world[-1] - origin) else world[::-1]
        )
    ring = world[:-1]
    k = int(np.argmin(np.linalg.norm(ring - origin, axis=1)))
    ring = np.roll(ring, -k, axis=0)
    if ring[1, 0] - ring[0, 0] < ring[-1, 0] - ring[0, 0]:  # the other way round is nearer +x
        ring = np.vstack([ring[:1], ring[1:][::-1]])
    return np.vstack([ring, ring[:1]])


def working_scale(pixel_m: float) -> int:
    """How many image pixels (a whole number, each way) make one pixel of the mask that is thinned: the
    image is traced at :data:`TRACE_PIXEL_M` or its own pixel, whichever is coarser."""
    return max(int(TRACE_PIXEL_M / pixel_m + 1e-9), 1)


def _ink_box(reflectance: np.ndarray, margin_px: int) -> tuple[int, int, int, int] | None:
    """The rows ``r0:r1`` and columns ``c0:c1`` that hold every dark pixel, ``margin_px`` wider, or None
    where nothing is dark (row and column minima: no image-sized temporary)."""
    rows = np.flatnonzero(reflectance.min(axis=1) < DARK_BELOW)
    if not rows.size:
        return None
    cols = np.flatnonzero(reflectance[rows[0] : rows[-1] + 1].min(axis=0) < DARK_BELOW)
    h, w = reflectance.shape
    return (
        max(int(rows[0]) - margin_px, 0),
        min(int(rows[-1]) + 1 + margin_px, h),
        max(int(cols[0]) - margin_px, 0),
        min(int(cols[-1]) + 1 + margin_px, w),
    )


def dark_mask(reflectance: np.ndarray, pixel_m: float, scale: int, box) -> np.ndarray:
    """The tape of the image's ``box`` (rows r0:r1, columns c0:c1) as a bool mask at ``scale`` image
    pixels a pixel (the mean reflectance of each block below :data:`DARK_BELOW`; a box's last rows and
    columns short of a whole block left out: they are its white margin, or the image's edge), cleaned:
    slits closed over :data:`CLOSE_M`, specks under :data:`SPECK_PX` dropped, holes under
    :data:`HOLE_M2` filled."""
    import cv2

    r0, r1, c0, c1 = box
    crop = reflectance[r0:r1, c0:c1]  # a view: OpenCV reads its strides
    if scale > 1:
        size = ((c1 - c0) // scale, (r1 - r0) // scale)
        crop = cv2.resize(crop[: size[1] * scale, : size[0] * scale], size, interpolation=cv2.INTER_AREA)
    work_m = pixel_m * scale
    dark = (crop < DARK_BELOW).astype(np.uint8)
    del crop
    close_px = max(int(round(CLOSE_M / work_m)) | 1, 3)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_px, close_px))
    dark = cv2.morphologyEx(dark, cv2.MORPH_CLOSE, kernel)
    labels = np.empty(dark.shape, np.int32)  # one buffer for both labellings
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark, labels=labels, connectivity=8)
    speck = stats[:, cv2.CC_STAT_AREA] < max(SPECK_PX / scale**2, 2)
    speck[0] = False
    dark[speck[labels]] = 0
    n, labels, stats, _ = cv2.connectedComponentsWithStats(1 - dark, labels=labels, connectivity=4)
    x, y, w, h, area = stats.T
    hole = (
        (x > 0) & (y > 0) & (x + w < dark.shape[1]) & (y + h < dark.shape[0]) & (area * work_m**2 < HOLE_M2)
    )
    hole[0] = False
    dark[hole[labels]] = 1
    return dark.astype(bool)


def _skeleton_lines(dark: np.ndarray, where) -> tuple[list, float, tuple[float, int, int]]:
    """The mask's lines as ``(points [n, 2] (col, row) of the mask, closed)``, the tape width (mask
    pixels: twice the median distance from the skeleton to the region's edge) and the widest place on
    the skeleton: ``(half width in pixels, col, row)``."""
    import cv2
    from scipy.spatial import cKDTree

    from opencsi.floors.skeleton import SkeletonGraph, thin

    skel = thin(dark)
    rows, cols = np.nonzero(skel)
    if not rows.size:
        raise ConfigError("no dark line to trace")
    del skel
    # the distance to the nearest pixel outside, as cv2.distanceTransform gives it: one more than to the
    # region's edge pixels (a tree of the edge, not a transform of the whole box)
    edge = dark & ~(cv2.erode(dark.astype(np.uint8), np.ones((3, 3), np.uint8), borderValue=0) > 0)
    half = cKDTree(np.column_stack(np.nonzero(edge))).query(np.column_stack([rows, cols]))[0] + 1.0
    del edge
    width_px = max(2.0 * float(np.median(half)), 2.0)
    k = int(np.argmax(half))
    widest = (float(half[k]), int(cols[k]), int(rows[k]))
    return SkeletonGraph(rows, cols, width_px, where).chains(), width_px, widest


def trace_lines(
    reflectance: np.ndarray, pixel_m: float, origin_m=(0.0, 0.0), rotation_deg: float = 0.0, source: str = ""
) -> list[np.ndarray]:
    """The centrelines of the dark lines of a floor image (see the module): world polylines ``[n, 2]``
    (x_m, y_m), each started by the start rule, nearest the origin first; a closed loop's last point is
    its first. Only the box that holds the ink is read, at :func:`working_scale` image pixels a pixel.

    Raises:
        ConfigError: nothing dark to trace, or a drawing that cannot be traced (the message names where).
    """
    what = f"{source}: " if source else ""
    shape = reflectance.shape
    if pixel_m < FINE_PIXEL_M:
        log.warning(
            "%s%g mm pixels are far finer than the ground sensors see (a 2 cm patch; the twin samples the "
            "floor at 1 mm): traced at %g mm; an image at 1 mm a pixel reads %d times faster",
            what,
            pixel_m * 1000,
            TRACE_PIXEL_M * 1000,
            round((TRACE_PIXEL_M / pixel_m) ** 2),
        )
    scale = working_scale(pixel_m)
    box = _ink_box(reflectance, 4 * scale + scale)
    dark = dark_mask(reflectance, pixel_m, scale, box) if box is not None else None
    if dark is None or not dark.any():
        raise ConfigError(f"{what}no dark region (reflectance below {DARK_BELOW}) to trace a line from")
    r0, c0 = box[0], box[2]

    def to_image(pts: np.ndarray) -> np.ndarray:
        """Mask pixels (col, row) to image pixels (col, row), pixel centres at whole numbers."""
        return (np.asarray(pts, dtype=np.float64) + 0.5) * scale - 0.5 + np.array([c0, r0])

    def where(c: float, r: float) -> str:
        ci, ri = to_image(np.array([c, r]))
        x, y = image_to_world(np.array([ci, ri]), shape, pixel_m, origin_m, rotation_deg)
        return f"at ({x:.3f}, {y:.3f}) m, image pixel (column {ci:.0f}, row {ri:.0f})"

    try:
        chains, width_px, (half, wc, wr) = _skeleton_lines(dark, where)
        if 2.0 * half * pixel_m * scale > MAX_WIDTH_M:
            raise ConfigError(
                f"a dark region {200 * half * pixel_m * scale:.0f} cm wide {where(wc, wr)}: wider than tape "
                f"can be ({100 * MAX_WIDTH_M:.0f} cm); not a line to trace"
            )
    except ConfigError as exc:
        raise ConfigError(f"{what}{exc}; give the centrelines as [[floor.lines]]") from None
    lines = _world_lines(chains, width_px, to_image, shape, pixel_m, origin_m, rotation_deg)
    if not lines:
        raise ConfigError(f"{what}no dark line long enough to follow; give [[floor.lines]]")
    origin = np.asarray(origin_m, dtype=np.float64)
    lines.sort(key=lambda p: float(np.linalg.norm(p[0] - origin)))
    return lines


def _world_lines(
    chains, width_px: float, to_image, shape, pixel_m, origin_m, rotation_deg
) -> list[np.ndarray]:
    """The chains smoothed over half a tape width, in world metres every :data:`POINT_SPACING_M`, started
    by the rule; dots (an open chain under two tape widths) left out."""
    origin = np.asarray(origin_m, dtype=np.float64)
    window = max(int(round(0.5 * width_px)) | 1, 3)
    lines = []
    for pts, closed in chains:
        length_px = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        if length_px < 2.0 * width_px and not closed:
            continue  # a dot, not a line
        world = image_to_world(to_image(_smooth(pts, closed, window)), shape, pixel_m, origin_m, rotation_deg)
        world = _resample(world, POINT_SPACING_M, closed)
        lines.append(_start_by_rule(world, closed, origin))
    return lines


@functools.lru_cache(maxsize=16)
def _traced(path: str, mtime_ns: int, size: int, pixel_m: float, origin_m, rotation_deg: float):
    refl = _read_cached(path, mtime_ns, size)
    return tuple(
        tuple((float(x), float(y)) for x, y in line)
        for line in trace_lines(refl, pixel_m, origin_m, rotation_deg, source=path)
    )


def traced_lines(
    path: str | Path, pixel_m: float, origin_m=(0.0, 0.0), rotation_deg: float = 0.0
) -> tuple[tuple[tuple[float, float], ...], ...]:
    """:func:`trace_lines` of the image at ``path``, as point tuples, traced once per process while the
    file is unchanged."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        raise ConfigError(f"{p}: no such floor image") from None
    return _traced(
        str(p.resolve()), st.st_mtime_ns, st.st_size, float(pixel_m), tuple(origin_m), rotation_deg
    )
