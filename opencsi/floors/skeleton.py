"""A dark region's skeleton as a graph of branches between nodes, and the lines chained through it.

:func:`thin` is Zhang and Suen's thinning ("A fast parallel algorithm for thinning digital patterns", CACM
27(3), 1984), evaluated at the region's border pixels only, so that its cost follows the ink, not the
image. :class:`SkeletonGraph` splits the skeleton at its junctions (pixels with three or more 0 -> 1
transitions round them) into branches, prunes the whiskers a thick line sprouts at its corners, and
chains the branches into lines:

- at a node of two branches the line runs on;
- at a node of four (a crossing) the two most nearly opposite pairs of branches are joined, their
  directions measured about three tape widths out, beyond where the crossing bends the skeleton; the line
  runs straight through the point where the two pairs' chords cross;
- thinning turns a crossing into two 3-way junctions joined by a short bridge (the longer, the shallower
  the crossing: :data:`BRIDGE_MAX_WIDTHS`); such a pair is one crossing node, and it is one only where the
  straight-through pairing joins a branch of one junction to a branch of the other (two T-junctions joined
  by a bar, an H, are not a crossing).

A node of three branches that is not half of a crossing, or of more than four, cannot be read as lines: a
:class:`~opencsi.errors.ConfigError` naming the place (through the caller's ``where``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from opencsi.errors import ConfigError

#: the eight neighbours (row, column) in Zhang and Suen's order P2 .. P9: north, then clockwise
_RING = ((-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1))
#: 4-neighbours first (a chain walked through them stays on the skeleton's staircase), then diagonals
_NEIGHBOURS = ((-1, 0), (0, -1), (0, 1), (1, 0), (-1, -1), (-1, 1), (1, -1), (1, 1))
#: the longest bridge between two 3-way junctions that are one crossing, in tape widths: two strips of
#: width w crossing at angle a thin to junctions about ``w / (2 tan(a / 2))`` apart; 4.5 widths holds
#: crossings down to about 25 degrees (:func:`bridge_max_widths`)
BRIDGE_MAX_WIDTHS = 4.5
#: how far out (tape widths from a node's centre) a branch's direction is taken: beyond the stretch a
#: crossing of 30 degrees bends (about ``1 / (2 sin 15°) = 1.9`` widths)
DIRECTION_WIDTHS = 3.0

Where = Callable[[float, float], str]


def thin(mask: np.ndarray) -> np.ndarray:
    """Zhang-Suen thinning of a boolean mask ``[rows, cols]`` to a one-pixel-wide 8-connected skeleton
    (bool, same shape). Only border pixels are tested each pass (an inner pixel has eight dark neighbours
    and is never removed), so the cost is about the dark area's, not the mask's."""
    img = np.pad(mask.astype(np.uint8), 1)
    flat = img.reshape(-1)
    offs = np.array([dr * img.shape[1] + dc for dr, dc in _RING], dtype=np.int64)
    idx = np.flatnonzero(flat)
    idx = idx[flat[idx[:, None] + offs].sum(axis=1) < 8]
    queued = np.zeros_like(flat)  # 1: tested every pass (on the border, or once was)
    queued[idx] = 1
    changed = True
    while changed and idx.size:
        changed = False
        for step in (0, 1):
            n = flat[idx[:, None] + offs]  # [k, 8]: P2 .. P9
            b = n.sum(axis=1, dtype=np.int32)
            a = ((n == 0) & (np.roll(n, -1, axis=1) == 1)).sum(axis=1)
            if step == 0:
                cond = (n[:, 0] * n[:, 2] * n[:, 4] == 0) & (n[:, 2] * n[:, 4] * n[:, 6] == 0)
            else:
                cond = (n[:, 0] * n[:, 2] * n[:, 6] == 0) & (n[:, 0] * n[:, 4] * n[:, 6] == 0)
            kill = (b >= 2) & (b <= 6) & (a == 1) & cond
            if not kill.any():
                continue
            dead = idx[kill]
            flat[dead] = 0
            changed = True
            near = (dead[:, None] + offs).reshape(-1)
            near = np.unique(near[(flat[near] == 1) & (queued[near] == 0)])  # newly on the border
            queued[near] = 1
            idx = np.concatenate([idx[~kill], near])
    return img[1:-1, 1:-1].astype(bool)


def _one_group(ring: list[bool]) -> bool:
    """Whether the set neighbours (``ring`` in :data:`_RING` order) are 8-connected among themselves."""
    cells = [_RING[k] for k in range(8) if ring[k]]
    seen, todo = {cells[0]}, [cells[0]]
    while todo:
        r, c = todo.pop()
        for q in cells:
            if q not in seen and abs(q[0] - r) <= 1 and abs(q[1] - c) <= 1:
                seen.add(q)
                todo.append(q)
    return len(seen) == len(cells)


def slim(pixels: set[tuple[int, int]]) -> set[tuple[int, int]]:
    """The skeleton ``pixels`` ((row, col) each) with its staircase corners taken out, in raster order,
    one at a time: a pixel of two or three neighbours that are 8-connected among themselves joins nothing
    they do not join already. What is left has two neighbours along a line, one at an end and three or
    more at a junction."""
    out = set(pixels)
    for r, c in sorted(pixels):
        ring = [(r + dr, c + dc) in out for dr, dc in _RING]
        if 2 <= sum(ring) <= 3 and _one_group(ring):
            out.discard((r, c))
    return out


def junctions(pixels: set[tuple[int, int]]) -> list[tuple[int, int]]:
    """The pixels of a :func:`slim` skeleton that are junctions (three or more neighbours), sorted."""
    return sorted((r, c) for r, c in pixels if sum((r + dr, c + dc) in pixels for dr, dc in _RING) >= 3)


def bridge_max_widths(angle_deg: float) -> float:
    """The bridge (tape widths) between the two 3-way junctions a crossing at ``angle_deg`` thins to, with
    half as much again for the drawing's ragged edges."""
    return 1.5 / (2.0 * math.tan(math.radians(angle_deg) / 2.0))


def _walk(start: tuple[int, int], free: set[tuple[int, int]]) -> list[tuple[int, int]]:
    """An ordered chain of pixels from ``start`` through ``free`` (taken out of it as it goes)."""
    chain = [start]
    free.discard(start)
    r, c = start
    while True:
        for dr, dc in _NEIGHBOURS:
            q = (r + dr, c + dc)
            if q in free:
                break
        else:
            return chain
        free.discard(q)
        chain.append(q)
        r, c = q


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.hypot(*v))
    return v / n if n > 0 else np.zeros(2)


def _chord_crossing(p: np.ndarray, q: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray | None:
    """Where the chord p-q crosses the chord u-v (points ``[2]``), or None when they are near parallel."""
    d1, d2 = q - p, v - u
    den = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(den) < 1e-9 * max(float(d1 @ d1), 1.0):
        return None
    t = ((u - p)[0] * d2[1] - (u - p)[1] * d2[0]) / den
    return p + t * d1


class SkeletonGraph:
    """The skeleton of a dark region as branches between nodes, chained into lines (see the module).

    Args:
        rows, cols: the skeleton's pixels (as ``np.nonzero`` of its mask gives them).
        width_px: the tape's width in pixels (twice the median distance of the skeleton to the edge).
        where: ``(col, row) -> text`` naming a place for messages.
    """

    def __init__(self, rows: np.ndarray, cols: np.ndarray, width_px: float, where: Where) -> None:
        self.width_px = float(width_px)
        self.where = where
        #: node id -> {"pos": (col, row), "of": (ids it was merged from)}
        self.nodes: dict[int, dict] = {}
        #: {"pts": [n, 2] (col, row), "ends": (node or 0, node or 0), "loop": bool}
        self.branches: list[dict] = []
        self.node_at: dict[tuple[int, int], int] = {}
        self.pixels = {(int(r), int(c)) for r, c in zip(rows, cols, strict=True)}
        self._find_nodes(rows, cols)
        self._find_branches()
        self._prune_spurs()
        self._merge_bridges()

    def _find_nodes(self, rows: np.ndarray, cols: np.ndarray) -> None:
        """Junction pixels, those within 1.5 tape widths of each other one node (a bridge too short to
        walk between two is no bridge); a node holds the skeleton within 0.75 widths of its junction
        pixels."""
        from scipy.spatial import cKDTree

        found = junctions(slim(self.pixels))  # read where staircase corners do not blur them
        if not found:
            return
        jpts = np.array(found, dtype=np.float64)
        radius = max(round(0.75 * self.width_px), 2)
        parent = list(range(len(jpts)))

        def root(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for i, j in cKDTree(jpts).query_pairs(2 * radius + 3):  # regions touching, or a pixel apart
            parent[root(i)] = root(j)
        ids: dict[int, int] = {}
        label = np.array([ids.setdefault(root(i), len(ids) + 1) for i in range(len(jpts))])
        for k in range(1, len(ids) + 1):
            rr, cc = jpts[label == k].T
            self.nodes[k] = {"pos": (float(cc.mean()), float(rr.mean())), "of": (k,)}
        dist, near = cKDTree(jpts).query(np.column_stack([rows, cols]), distance_upper_bound=radius + 0.5)
        inside = np.isfinite(dist)
        for r, c, j in zip(rows[inside], cols[inside], near[inside], strict=True):
            self.node_at[(int(r), int(c))] = int(label[j])

    def _find_branches(self) -> None:
        """Chains of the skeleton outside the nodes, walked from an end, or anywhere on a loop."""
        free = self.pixels - self.node_at.keys()
        ends = sorted(
            px for px in free if sum((px[0] + dr, px[1] + dc) in free for dr, dc in _NEIGHBOURS) <= 1
        )
        for px in ends:
            if px in free:
                self._branch(_walk(px, free))
        while free:  # loops, ends a count of neighbours missed (a staircase step), scraps beside a walk
            start = min(free)
            ahead = _walk(start, free)
            free.add(start)
            chain = _walk(start, free)[::-1] + ahead[1:]  # both ways from a start that may be mid-chain
            touches = self._touching_node(chain[0]) or self._touching_node(chain[-1])
            if len(chain) < 2.0 * self.width_px and not touches:
                continue  # a fragment
            closes = max(abs(chain[0][0] - chain[-1][0]), abs(chain[0][1] - chain[-1][1])) <= 1
            self._branch(chain, loop=closes and not touches)

    def _touching_node(self, px: tuple[int, int]) -> int:
        r, c = px
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                k = self.node_at.get((r + dr, c + dc))
                if k:
                    return k
        return 0

    def _branch(self, chain: list[tuple[int, int]], loop: bool = False) -> None:
        pts = np.array([(c, r) for r, c in chain], dtype=np.float64)
        if loop:
            self.branches.append({"pts": pts, "ends": (0, 0), "sub": (0, 0), "loop": True})
            return
        ends = (self._touching_node(chain[0]), self._touching_node(chain[-1]))
        if ends == (0, 0) and len(chain) < 0.5 * self.width_px:
            return  # a speck of skeleton
        # "sub": the nodes first found at its ends (a bridge's merging keeps them)
        self.branches.append({"pts": pts, "ends": ends, "sub": ends, "loop": False})

    def _prune_spurs(self) -> None:
        """Drop short branches from a node to a free end (the skeleton's whiskers at a tape's corners) and
        scraps looping inside one node."""
        keep = []
        for b in self.branches:
            a, z = b["ends"]
            short = len(b["pts"]) < 1.5 * self.width_px
            spur = short and (a == 0) != (z == 0)
            knot = short and a == z != 0
            if not (spur or knot):
                keep.append(b)
        self.branches = keep

    def slots(self) -> dict[int, list[tuple[int, int]]]:
        """Per node, its branch ends: ``(branch index, 0 = the branch's start, 1 = its end)``."""
        at: dict[int, list[tuple[int, int]]] = {k: [] for k in self.nodes}
        for i, b in enumerate(self.branches):
            if not b["loop"]:
                for side, node in enumerate(b["ends"]):
                    if node:
                        at[node].append((i, side))
        return at

    def _merge_bridges(self) -> None:
        """Two 3-way nodes joined by a branch shorter than :data:`BRIDGE_MAX_WIDTHS` become one node of
        four (the bridge dropped), shortest bridge first."""
        limit = BRIDGE_MAX_WIDTHS * self.width_px
        while True:
            at = self.slots()
            bridges = [
                (len(b["pts"]), i)
                for i, b in enumerate(self.branches)
                if not b["loop"]
                and 0 != b["ends"][0] != b["ends"][1] != 0
                and len(at[b["ends"][0]]) == 3
                and len(at[b["ends"][1]]) == 3
                and len(b["pts"]) < limit
            ]
            if not bridges:
                return
            _, i = min(bridges)
            a, z = self.branches[i]["ends"]
            mid = self.branches[i]["pts"][len(self.branches[i]["pts"]) // 2]
            del self.branches[i]
            k = max(self.nodes) + 1
            self.nodes[k] = {"pos": (float(mid[0]), float(mid[1])), "of": (a, z)}
            for b in self.branches:
                b["ends"] = tuple(k if e in (a, z) else e for e in b["ends"])
            for n in (a, z):
                self.nodes.pop(n)

    def arm(self, i: int, side: int) -> np.ndarray:
        """Branch ``i``'s points from its end ``side`` (0: its start) outwards."""
        pts = self.branches[i]["pts"]
        return pts if side == 0 else pts[::-1]

    def _far_point(self, i: int, side: int, centre: np.ndarray) -> np.ndarray:
        """The arm's first point :data:`DIRECTION_WIDTHS` tape widths from ``centre`` (else its last)."""
        pts = self.arm(i, side)
        far = np.flatnonzero(np.hypot(*(pts - centre).T) >= DIRECTION_WIDTHS * self.width_px)
        return pts[far[0]] if far.size else pts[-1]

    def _pair_crossing(self, node: int, slots: list[tuple[int, int]]) -> tuple[tuple[int, int], ...]:
        """The crossing's two most nearly opposite pairs of its four slots (indices into ``slots``); the
        node moved to where their chords cross and given the radius (``trim``) within which the crossing
        bends its branches."""
        centre = np.asarray(self.nodes[node]["pos"], dtype=np.float64)
        far = [self._far_point(i, side, centre) for i, side in slots]
        dirs = [_unit(f - centre) for f in far]
        pairings = (((0, 1), (2, 3)), ((0, 2), (1, 3)), ((0, 3), (1, 2)))
        best = min(pairings, key=lambda pp: sum(float(dirs[a] @ dirs[b]) for a, b in pp))
        merged = self.nodes[node]["of"]
        if len(merged) == 2:  # two 3-way junctions: a crossing only if each line runs from one to the other
            sub = [self.branches[i]["sub"][side] for i, side in slots]
            if any(sub[a] == sub[b] or not self._runs_on(slots, far, a, b, centre) for a, b in best):
                c, r = self.nodes[node]["pos"]
                raise ConfigError(
                    f"a junction of 3 branches {self.where(c, r)}: only a crossing of two lines (four "
                    "branches) can be traced through"
                )
        (a0, b0), (a1, b1) = best
        hit = _chord_crossing(far[a0], far[b0], far[a1], far[b1])
        if hit is not None and np.hypot(*(hit - centre)) < DIRECTION_WIDTHS * self.width_px:
            centre = hit
        cos_angle = abs(float(_unit(far[b0] - far[a0]) @ _unit(far[b1] - far[a1])))
        half = 0.5 * math.acos(min(cos_angle, 1.0))
        trim = 0.5 * self.width_px / max(math.sin(half), 1e-6) + 0.5 * self.width_px
        self.nodes[node]["pos"] = (float(centre[0]), float(centre[1]))
        self.nodes[node]["trim"] = min(trim, (DIRECTION_WIDTHS - 0.2) * self.width_px)
        return best

    def _runs_on(self, slots, far, a: int, b: int, centre: np.ndarray) -> bool:
        """Whether arms ``a`` and ``b`` (of ``slots``) run on along the chord of their far points, twice as
        far out again, within half a tape width (a crossing's two lines do; an H's bar between two
        T-junctions does not); arms too short to say are taken as running on."""
        d = _unit(far[b] - far[a])
        for k in (a, b):
            pts = self.arm(*slots[k])
            out = np.flatnonzero(np.hypot(*(pts - centre).T) >= 2 * DIRECTION_WIDTHS * self.width_px)
            off = pts[out[0]] - far[a] if out.size else None
            if off is not None and abs(float(d[0] * off[1] - d[1] * off[0])) > 0.5 * self.width_px:
                return False
        return True

    def partners(self) -> dict[tuple[int, int], tuple[int, int]]:
        """Which branch end each branch end runs on into, through its node (see the module)."""
        partner: dict[tuple[int, int], tuple[int, int]] = {}
        for node, slots in self.slots().items():
            if len(slots) <= 1:
                continue  # a line's end (its whiskers pruned)
            if len(slots) == 2:
                partner[slots[0]], partner[slots[1]] = slots[1], slots[0]
                continue
            if len(slots) != 4:
                c, r = self.nodes[node]["pos"]
                raise ConfigError(
                    f"a junction of {len(slots)} branches {self.where(c, r)}: only a crossing of two lines "
                    "(four branches) can be traced through"
                )
            for a, b in self._pair_crossing(node, slots):
                partner[slots[a]], partner[slots[b]] = slots[b], slots[a]
        return partner

    def _trim_at_crossings(self) -> None:
        """Cut each branch's points within its crossings' ``trim`` radius: the line runs straight through
        the crossing's centre there."""
        for b in self.branches:
            if b["loop"]:
                continue
            pts, keep = b["pts"], np.ones(len(b["pts"]), dtype=bool)
            for node in b["ends"]:
                trim = self.nodes.get(node, {}).get("trim") if node else None
                if trim is not None:
                    keep &= np.hypot(*(pts - np.asarray(self.nodes[node]["pos"])).T) > trim
            if keep.sum() >= 2:
                b["pts"] = pts[keep]
            else:
                b["pts"] = pts[[len(pts) // 2]]

    def chains(self) -> list[tuple[np.ndarray, bool]]:
        """The lines as ``(points [n, 2] in (col, row), closed)``: open lines from their free ends, then
        the closed loops."""
        partner = self.partners()
        self._trim_at_crossings()
        used = [False] * len(self.branches)

        def run(i: int, side: int) -> tuple[np.ndarray, bool]:
            """Follow from branch ``i`` entered at ``side`` to a free end or back to the start."""
            parts, first = [], (i, side)
            while True:
                used[i] = True
                b = self.branches[i]
                parts.append(self.arm(i, side))
                nxt = partner.get((i, 1 - side))
                if nxt is None:
                    return np.concatenate(parts), False
                parts.append(np.array([self.nodes[b["ends"][1 - side]]["pos"]]))
                if nxt == first:
                    return np.concatenate(parts), True
                i, side = nxt
                if used[i]:
                    return np.concatenate(parts), False

        out: list[tuple[np.ndarray, bool]] = []
        for i, b in enumerate(self.branches):  # open lines: from each free end (or unpaired node end)
            for side in (0, 1):
                if not (used[i] or b["loop"]) and partner.get((i, side)) is None:
                    out.append(run(i, side))
        for i, b in enumerate(self.branches):  # what is left are closed loops
            if not used[i]:
                used[i] = True
                out.append((b["pts"], True) if b["loop"] else run(i, 0))
        return out
