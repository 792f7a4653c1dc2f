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
  are traced (:func:`trace_lines`): the dark region (reflectance below 0.5) is thinned to its skeleton
  (Zhang and Suen, "A fast parallel algorithm for thinning digital patterns", CACM 27(3), 1984), the
  skeleton split into branches at its junctions, and the branches chained into lines that run straight
  through each crossing (at a junction of four branches the most nearly opposite branches are joined, as
  the suite's x-crossing floor has its two lines); a chain that comes back to where it began is a closed
  loop. A skeleton that cannot be read that way (a junction of three or of more than four branches, a
  dark region wider than tape can be) is a :class:`~opencsi.errors.ConfigError` naming the place in
  metres and in image pixels.
- **Start rule** (a traced line, which has no start of its own): an open line starts at its end nearest
  the image's origin (its lower-left corner); a closed loop starts at its point nearest the origin,
  heading along the loop in the direction nearer to the world's +x. Lines are numbered by the distance of
  their start from the origin, nearest first.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np

from opencsi.errors import ConfigError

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


# ------------------------------------------------------------------------------------------ skeleton


def thin(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a boolean mask to a one-pixel-wide 8-connected skeleton (vectorised)."""
    img = np.pad(mask.astype(np.uint8), 1)
    while True:
        changed = False
        for step in (0, 1):
            p = img
            n = [
                p[:-2, 1:-1],  # P2 north
                p[:-2, 2:],  # P3
                p[1:-1, 2:],  # P4 east
                p[2:, 2:],  # P5
                p[2:, 1:-1],  # P6 south
                p[2:, :-2],  # P7
                p[1:-1, :-2],  # P8 west
                p[:-2, :-2],  # P9
            ]
            b = sum(x.astype(np.int32) for x in n)
            seq = n + [n[0]]
            a = sum(((seq[i] == 0) & (seq[i + 1] == 1)).astype(np.int32) for i in range(8))
            c = p[1:-1, 1:-1] == 1
            if step == 0:
                cond = (n[0] * n[2] * n[4] == 0) & (n[2] * n[4] * n[6] == 0)
            else:
                cond = (n[0] * n[2] * n[6] == 0) & (n[0] * n[4] * n[6] == 0)
            kill = c & (b >= 2) & (b <= 6) & (a == 1) & cond
            if kill.any():
                img[1:-1, 1:-1][kill] = 0
                changed = True
        if not changed:
            return img[1:-1, 1:-1].astype(bool)


#: 4-neighbours first (a chain walked through them stays on the skeleton's staircase), then diagonals
_NEIGHBOURS = ((-1, 0), (0, -1), (0, 1), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))


def _neighbour_count(skel: np.ndarray) -> np.ndarray:
    import cv2

    k = np.ones((3, 3), np.float32)
    k[1, 1] = 0
    n = cv2.filter2D(skel.astype(np.float32), -1, k, borderType=cv2.BORDER_CONSTANT)
    return np.rint(n).astype(np.int32) * skel


def _crossing_number(skel: np.ndarray) -> np.ndarray:
    """The 0 -> 1 transitions around each skeleton pixel's eight neighbours (Zhang and Suen's A(P)): 1 at
    an end, 2 along a line (its staircase steps included, where a neighbour count says 3), 3 or more at a
    junction; 0 off the skeleton."""
    p = np.pad(skel.astype(np.uint8), 1)
    ring = [
        p[:-2, 1:-1],
        p[:-2, 2:],
        p[1:-1, 2:],
        p[2:, 2:],
        p[2:, 1:-1],
        p[2:, :-2],
        p[1:-1, :-2],
        p[:-2, :-2],
    ]
    ring.append(ring[0])
    a = sum(((ring[i] == 0) & (ring[i + 1] == 1)).astype(np.int32) for i in range(8))
    return a * skel


def _walk(start: tuple[int, int], free: set[tuple[int, int]]) -> list[tuple[int, int]]:
    """An ordered chain of pixels from ``start`` through ``free`` (taken out of it as it goes)."""
    chain = [start]
    free.discard(start)
    r, c = start
    while True:
        nxt = None
        for dr, dc in _NEIGHBOURS:
            q = (r + dr, c + dc)
            if q in free:
                nxt = q
                break
        if nxt is None:
            return chain
        free.discard(nxt)
        chain.append(nxt)
        r, c = nxt


class _Trace:
    """The skeleton of a dark region as branches between nodes (junction clusters), chained into lines."""

    def __init__(self, dark: np.ndarray, pixel_m: float, where) -> None:
        import cv2

        self.where = where  # (col, row) -> "at (x, y) m, image pixel (col, row)"
        dist = cv2.distanceTransform(dark.astype(np.uint8), cv2.DIST_L2, 5)
        skel = thin(dark)
        if not skel.any():
            raise ConfigError("no dark line to trace")
        half_px = float(np.median(dist[skel]))
        self.width_px = max(2.0 * half_px, 2.0)
        widest = int(np.argmax(np.where(skel, dist, 0)))
        r, c = divmod(widest, dark.shape[1])
        if 2.0 * dist[r, c] * pixel_m > MAX_WIDTH_M:
            raise ConfigError(
                f"a dark region {200 * dist[r, c] * pixel_m:.0f} cm wide {where(c, r)}: wider than tape "
                f"can be ({100 * MAX_WIDTH_M:.0f} cm); not a line to trace"
            )
        junction = (_crossing_number(skel) >= 3) & skel
        # junction pixels within a tape width of each other are one node (a crossing's skeleton forks in
        # two or more places close together)
        radius = max(int(round(0.75 * self.width_px)), 2)
        disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        region = cv2.dilate(junction.astype(np.uint8), disk) > 0
        n_nodes, labels = cv2.connectedComponents(region.astype(np.uint8), connectivity=8)
        self.node_of = labels  # 0: no node
        self.nodes: dict[int, tuple[float, float]] = {}
        for k in range(1, n_nodes):
            rr, cc = np.nonzero((labels == k) & junction)
            self.nodes[k] = (float(cc.mean()), float(rr.mean()))
        rest = skel & ~region
        free = {(int(r), int(c)) for r, c in zip(*np.nonzero(rest), strict=True)}
        rest_count = _neighbour_count(rest)
        # branches: chains of the skeleton outside the nodes, walked from an end (one neighbour), or
        # anywhere on a loop without ends
        self.branches: list[dict] = []
        ends = sorted(zip(*np.nonzero((rest_count <= 1) & rest), strict=True))
        for r0, c0 in ends:
            if (int(r0), int(c0)) in free:
                self._branch(_walk((int(r0), int(c0)), free))
        while free:  # loops without a junction, and what a walk left beside the skeleton's staircase
            chain = _walk(min(free), free)
            if len(chain) < 2.0 * self.width_px:
                continue  # a fragment
            closes = max(abs(chain[0][0] - chain[-1][0]), abs(chain[0][1] - chain[-1][1])) <= 1
            self._branch(chain, loop=closes)

    def _touching_node(self, px: tuple[int, int]) -> int:
        r, c = px
        h, w = self.node_of.shape
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and self.node_of[rr, cc]:
                    return int(self.node_of[rr, cc])
        return 0

    def _branch(self, chain: list[tuple[int, int]], loop: bool = False) -> None:
        pts = np.array([(c, r) for r, c in chain], dtype=np.float64)
        if loop:
            self.branches.append({"pts": pts, "ends": (0, 0), "loop": True})
            return
        ends = (self._touching_node(chain[0]), self._touching_node(chain[-1]))
        if ends == (0, 0) and len(chain) * 1.0 < 0.5 * self.width_px:
            return  # a speck of skeleton
        self.branches.append({"pts": pts, "ends": ends, "loop": False})

    def _prune_spurs(self) -> None:
        """Drop short branches from a node to a free end (the skeleton's whiskers at a tape's corners)."""
        keep = []
        for b in self.branches:
            a, z = b["ends"]
            short = len(b["pts"]) < 1.5 * self.width_px
            spur = short and (a == 0) != (z == 0)
            knot = short and a == z != 0  # a scrap of skeleton looping inside one node
            if not (spur or knot):
                keep.append(b)
        self.branches = keep

    def _direction(self, b: dict, at_start: bool) -> np.ndarray:
        """Unit vector from a branch's end into the branch (over about a tape width)."""
        pts = b["pts"] if at_start else b["pts"][::-1]
        k = min(len(pts) - 1, max(int(round(1.5 * self.width_px)), 1))
        d = pts[k] - pts[0]
        n = float(np.hypot(*d))
        return d / n if n > 0 else np.zeros(2)

    def chains(self) -> list[tuple[np.ndarray, bool]]:
        """The lines as ``(points [n, 2] in image (col, row), closed)``."""
        self._prune_spurs()
        # slots: (branch index, 0 = its start, 1 = its end) at each node
        at_node: dict[int, list[tuple[int, int]]] = {}
        for i, b in enumerate(self.branches):
            if b["loop"]:
                continue
            for side, node in enumerate(b["ends"]):
                if node:
                    at_node.setdefault(node, []).append((i, side))
        partner: dict[tuple[int, int], tuple[int, int]] = {}
        for node, slots in at_node.items():
            if len(slots) == 1:
                continue  # a line's end (its whiskers pruned)
            if len(slots) == 2:
                partner[slots[0]], partner[slots[1]] = slots[1], slots[0]
                continue
            if len(slots) != 4:
                c, r = self.nodes[node]
                raise ConfigError(
                    f"a junction of {len(slots)} branches {self.where(c, r)}: only a crossing of two lines "
                    "(four branches) can be traced through"
                )
            dirs = [self._direction(self.branches[i], side == 0) for i, side in slots]
            pairings = [((0, 1), (2, 3)), ((0, 2), (1, 3)), ((0, 3), (1, 2))]
            best = min(pairings, key=lambda pp: sum(float(dirs[a] @ dirs[b]) for a, b in pp))
            for a, b in best:
                partner[slots[a]], partner[slots[b]] = slots[b], slots[a]
        used = [False] * len(self.branches)
        out: list[tuple[np.ndarray, bool]] = []

        def run(i: int, side: int) -> tuple[list[np.ndarray], bool]:
            """Follow from branch i entered at ``side`` until a free end or back to the start."""
            parts, first = [], (i, side)
            while True:
                used[i] = True
                b = self.branches[i]
                parts.append(b["pts"] if side == 0 else b["pts"][::-1])
                exit_slot = (i, 1 - side)
                nxt = partner.get(exit_slot)
                if nxt is None:
                    return parts, False
                node = b["ends"][1 - side]
                parts.append(np.array([self.nodes[node]]))
                if nxt == first:
                    return parts, True
                i, side = nxt
                if used[i]:
                    return parts, False

        for i, b in enumerate(self.branches):  # open lines: from each free end (or unpaired node end)
            if used[i] or b["loop"]:
                continue
            for side in (0, 1):
                if partner.get((i, side)) is None and not used[i]:
                    parts, closed = run(i, side)
                    out.append((np.concatenate(parts), closed))
        for i, b in enumerate(self.branches):  # what is left are closed loops
            if used[i]:
                continue
            if b["loop"]:
                used[i] = True
                out.append((b["pts"], True))
                continue
            parts, closed = run(i, 0)
            out.append((np.concatenate(parts), closed))
        return out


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


def trace_lines(
    reflectance: np.ndarray, pixel_m: float, origin_m=(0.0, 0.0), rotation_deg: float = 0.0, source: str = ""
) -> list[np.ndarray]:
    """The centrelines of the dark lines of a floor image (see the module): world polylines ``[n, 2]``
    (x_m, y_m), each started by the start rule, nearest the origin first; a closed loop's last point is
    its first.

    Raises:
        ConfigError: nothing dark to trace, or a drawing that cannot be traced (the message names where).
    """
    import cv2

    what = f"{source}: " if source else ""
    shape = reflectance.shape
    dark = reflectance < DARK_BELOW
    # a drawing's slits and notches (a thick polyline's joints) closed: they would sprout whiskers
    close_px = max(int(round(CLOSE_M / pixel_m)) | 1, 3)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_px, close_px))
    dark = cv2.morphologyEx(dark.astype(np.uint8), cv2.MORPH_CLOSE, kernel) > 0
    n, labels, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8)
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < SPECK_PX:
            dark[labels == k] = False
    light = (~dark).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(light, connectivity=4)
    for k in range(1, n):
        x, y, w, h, area = stats[k]
        inside = x > 0 and y > 0 and x + w < shape[1] and y + h < shape[0]
        if inside and area * pixel_m**2 < HOLE_M2:
            dark[labels == k] = True
    if not dark.any():
        raise ConfigError(f"{what}no dark region (reflectance below {DARK_BELOW}) to trace a line from")
    rr, cc = np.nonzero(dark)
    r0, r1, c0, c1 = max(rr.min() - 2, 0), rr.max() + 3, max(cc.min() - 2, 0), cc.max() + 3
    crop = dark[r0:r1, c0:c1]

    def where(c: float, r: float) -> str:
        x, y = image_to_world(np.array([c + c0, r + r0]), shape, pixel_m, origin_m, rotation_deg)
        return f"at ({x:.3f}, {y:.3f}) m, image pixel (column {c + c0:.0f}, row {r + r0:.0f})"

    try:
        tr = _Trace(crop, pixel_m, where)
        chains = tr.chains()
    except ConfigError as exc:
        raise ConfigError(f"{what}{exc}; give the centrelines as [[floor.lines]]") from None
    origin = np.asarray(origin_m, dtype=np.float64)
    lines = []
    window = max(int(round(0.5 * tr.width_px)) | 1, 3)
    for pts, closed in chains:
        length_px = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        if length_px < 2.0 * tr.width_px and not closed:
            continue  # a dot, not a line
        sm = _smooth(pts, closed, window) + np.array([c0, r0], dtype=np.float64)
        world = image_to_world(sm, shape, pixel_m, origin_m, rotation_deg)
        world = _resample(world, POINT_SPACING_M, closed)
        lines.append(_start_by_rule(world, closed, origin))
    if not lines:
        raise ConfigError(f"{what}no dark line long enough to follow; give [[floor.lines]]")
    lines.sort(key=lambda p: float(np.linalg.norm(p[0] - origin)))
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
