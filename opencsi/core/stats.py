"""The one statistics layer under every ranking, verdict and pass count.

It takes one cell's per-location errors and its design (methods x dispositions x seeds x locations, with
positions and lines: :class:`CellData`) and returns the whole judgement as one value (:func:`judge_cells`:
blocks, units, effective units, seeds, intervals, tests, verdicts, ranks, warnings). The board, the
experiment report, ``benchmark compare`` and the follower suite only lay that value out. Pure numpy and
scipy; it imports nothing of the project but :mod:`opencsi.errors`. docs/methods.md, "Statistics", says
why each rule is what it is, with the correlations measured on the default rooms.

**Units from the data.** Neighbouring test locations are not independent draws: a network that is wrong
at one spot is wrong nearby, and along a whole line. Every statistic resamples spatial *units* (a cluster
or block bootstrap: Künsch 1989, Ann. Statist. 17; spatial blocks as in Roberts et al. 2017, Ecography
40) whose size comes from the measured correlation of the paired differences (:func:`choose_block`): the
correlogram (Moran-type, per distance bin) of ``method - reference`` per location; the block is the
first distance at which the correlation falls below :data:`RHO_MAX`, at least :data:`TILE_M`; where the
errors stay correlated along a line beyond that, the unit is the whole line. A split that holds out
regions (``line-out``, ``holes``) has the region as its unit and ``buffer`` the test block (one line of
one split), whatever the correlogram says. Every result carries the block, the number of units and the
*effective* number (:func:`effective_units`: ``n (1 - r1) / (1 + r1)`` with ``r1`` the correlation of
neighbouring units' means). A pair's block is the coarser of its two methods' blocks, so a pair's result
depends on its two methods alone. Sensitivity: every decision is re-taken with half and twice the block
(line halves and line pairs for lines); a decision that changes is *unstable* and ranks nothing.

**One quantity.** The statistic is the difference of the medians the board prints, ``median(A) -
median(B)`` over the pooled test locations of seed-averaged errors. Its test is a paired permutation test
on units (:func:`scipy.stats.permutation_test`, ``permutation_type="samples"``: A and B swap within a
unit; exact when the ``2**n`` sign patterns are at most :data:`N_PERM`), its interval a hierarchical
percentile bootstrap of the same difference (:func:`hierarchical_counts`: dispositions with replacement,
units within each, every method's seeds with replacement), so a gap smaller than the seed spread is not
resolved. The hierarchical draw is not in :func:`scipy.stats.bootstrap` (one level of resampling), hence
its own code here.

**Enough units, enough seeds.** With ``n`` units the smallest two-sided exact p is ``2 / 2**n``, so after
Holm over ``m`` tests nothing resolves below ``n = ceil(log2(2 m / alpha))`` (:func:`units_needed`); such
a cell says the n it has and needs and ranks nothing. A ranking needs :data:`MIN_SEEDS` training draws of
every seeded method; with fewer the cell says "undetermined: one training draw".

**Three outcomes.** Each method in each cell is *learned* (better than the reference, the centroid),
*worse than the centroid*, or *not shown*; the tests are Holm-corrected (Holm 1979, Scand. J. Statist. 6)
over every method and cell the outcome is claimed for. Methods that are not shown stay in the pairwise
comparisons, flagged. A pair is *resolved* when its Holm p over the cell's pairs is below :data:`ALPHA`,
its interval lies on one side of zero, it has the units and seeds, and the decision is stable; ranks are
the partial order of resolved pairs (one plus the number of methods that beat a method).

**Reproducible to the digit printed.** Each row draws from its own stream, seeded by its key
(:func:`stream`: the cell's key, the method or the pair, the block), so adding a method or choosing
another reference changes no other row's numbers, and half of one block draws as a halved board's base.
Interval endpoints carry their Monte-Carlo error (:data:`N_BATCHES` batches of the resamples) and are
printed to the digit it supports (:func:`resolution_cm`).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from opencsi.errors import OpenCSIError

#: smallest block side, and the tile of a design built without data: the size of the paper's holes,
#: docs/reference.md §1.4 (a region a network must extrapolate over), metres
TILE_M = 0.5
#: a block ends where the correlogram of the paired differences first falls below this (docs/methods.md,
#: "Statistics": the level at which neighbouring units' means are as good as independent, n_eff >= 0.8 n)
RHO_MAX = 0.1
#: width of the correlogram's distance bins, metres (five test locations of the 5 cm layout per bin edge)
LAG_STEP_M = 0.25
#: the correlogram's reach, metres (a block never grows beyond it; the default rooms are 3 m x 3.6 m)
LAG_MAX_M = 3.0
#: fewest location pairs a distance bin needs to count
MIN_LAG_PAIRS = 20
#: family-wise error rate of every Holm family
ALPHA = 0.05
#: hierarchical bootstrap resamples per interval (docs/methods.md, "Statistics": at 8000, 78 % of the default
#: rooms' random-TP intervals print alike, both endpoints, when rerun with other streams; 70 % at 2000)
N_BOOT = 8000
#: random sign patterns of a permutation test (exact below 2**n <= N_PERM)
N_PERM = 9999
#: batches of the resamples for the Monte-Carlo error of an interval's endpoints
N_BATCHES = 10
#: two-sided level of every interval
LEVEL = 0.95
#: fewest training draws of a seeded method a ranking needs
MIN_SEEDS = 3
#: the legacy floor of the exact test with one comparison (``units_needed(1)``)
MIN_UNITS = 6

UNIT_NAMES = {
    "line-out": ("held-out line", "held-out lines"),
    "holes": ("hole", "holes"),
    "buffer": ("test block", "test blocks"),
    "tile": ("spatial block", "spatial blocks"),
    "line": ("line", "lines"),
    "line-half": ("half line", "half lines"),
    "line-pair": ("pair of lines", "pairs of lines"),
    "location": ("test location", "test locations"),
    "seed": ("noise seed", "noise seeds"),
}
#: split kinds whose unit is fixed by the split (the held-out region, the buffer's test block)
FIXED_KINDS = ("line-out", "holes", "buffer")


class StatsError(OpenCSIError, ValueError):
    """Arrays that do not fit together (lengths, an unknown split kind)."""


def unit_name(kind: str, n: int = 2) -> str:
    """What a unit of ``kind`` is called (``"held-out line"``; the plural unless ``n == 1``)."""
    one, many = UNIT_NAMES.get(kind, ("unit", "units"))
    return one if n == 1 else many


def units_needed(m: int, alpha: float = ALPHA) -> int:
    """Fewest units for which an exact two-sided sign-flip (or Wilcoxon) test can pass Holm over ``m``
    tests at ``alpha``: the smallest p with ``n`` units is ``2 / 2**n``, so ``n >= ceil(log2(2 m /
    alpha))`` (6 for one test, 7 for 3 pairs, 8 for 6, 12 for 91)."""
    return int(math.ceil(math.log2(2 * max(m, 1) / alpha) - 1e-12))


def stream(*key: Any) -> np.random.Generator:
    """The random stream of one row: seeded by a hash of its key (any printable parts), so that one
    row's draws never depend on which other rows exist."""
    digest = hashlib.sha256("\x1f".join(map(str, key)).encode()).digest()
    return np.random.default_rng(np.frombuffer(digest[:16], dtype=np.uint32).tolist())


# ------------------------------------------------------------------------------------------ designs


@dataclass(frozen=True)
class Block:
    """How locations group into units: ``mode`` one of ``tile`` (squares of ``size_m``), ``line``,
    ``line-half``, ``line-pair``, ``region`` (the split itself) or ``location``."""

    mode: str
    size_m: float | None = None

    def describe(self) -> str:
        if self.mode == "tile":
            return f"{self.size_m:g} m blocks"
        names = {"line": "whole lines", "line-half": "half lines", "line-pair": "pairs of lines"}
        names.update(region="the split's regions", location="single locations")
        return names[self.mode]

    def coarseness(self) -> tuple[int, float]:
        order = {"location": 0, "line-half": 1, "tile": 1, "line": 2, "line-pair": 3, "region": 4}
        return (order[self.mode], self.size_m or 0.0)

    def variants(self) -> dict[str, Block]:
        """Half and twice this block (the sensitivity check); none for a block fixed by the split."""
        if self.mode == "tile":
            return {"half": Block("tile", self.size_m / 2), "twice": Block("tile", self.size_m * 2)}
        if self.mode == "line":
            return {"half": Block("line-half"), "twice": Block("line-pair")}
        return {}


@dataclass(frozen=True)
class Design:
    """Which unit and stratum each of ``L`` aligned observations belongs to.

    Attributes:
        unit: int ``[L]`` index of the observation's unit (0..n_units-1; a unit lies in one stratum).
        stratum_of_unit: int ``[n_units]`` the stratum (disposition) of each unit.
        kind: what a unit is (a key of :data:`UNIT_NAMES`).
        block: the block the units come from.
    """

    unit: np.ndarray
    stratum_of_unit: np.ndarray
    kind: str = "location"
    block: Block = field(default_factory=lambda: Block("location"))

    @property
    def n_units(self) -> int:
        return int(len(self.stratum_of_unit))

    @property
    def n_strata(self) -> int:
        return int(len(np.unique(self.stratum_of_unit)))

    @property
    def enough(self) -> bool:
        """At least :data:`MIN_UNITS` units (one comparison could pass)."""
        return self.n_units >= MIN_UNITS

    def describe(self) -> str:
        """``"24 spatial blocks in 1 stratum"``."""
        s = self.n_strata
        return f"{self.n_units} {unit_name(self.kind, self.n_units)} in {s} stratum" + ("" if s == 1 else "s")

    def too_few(self, m: int = 1) -> str | None:
        """The message of a design with too few units for ``m`` Holm-corrected tests, or None."""
        need = units_needed(m)
        if self.n_units >= need:
            return None
        return f"undetermined: {self.n_units} units, {need} needed for {m} test{'s' if m > 1 else ''}"


def design(units: Sequence[Any], strata: Sequence[Any] | None = None, kind: str = "location") -> Design:
    """A :class:`Design` from per-observation unit labels and (optionally) stratum labels. A unit's
    label is taken within its stratum: the same label in two strata is two units."""
    u = np.asarray(units).astype(str)
    s = np.zeros(len(u), dtype=str) if strata is None else np.asarray(strata).astype(str)
    if len(s) != len(u):
        raise StatsError(f"design: {len(u)} unit labels but {len(s)} stratum labels")
    pairs = np.char.add(np.char.add(s, "\x00"), u)
    _, first, inv = np.unique(pairs, return_index=True, return_inverse=True)
    _, s_code = np.unique(s, return_inverse=True)
    blk = Block("location") if kind == "location" else Block("region")
    return Design(inv.ravel().astype(np.int64), s_code[first].astype(np.int64), kind, blk)


def line_of(positions_m: np.ndarray) -> np.ndarray:
    """``[L]`` the line of each location: its y rounded to the millimetre (the layout's lines run along
    x, docs/reference.md §1.2), as a label."""
    pos = np.asarray(positions_m, dtype=np.float64).reshape(-1, 2)
    return np.array([f"{y:.3f}" for y in pos[:, 1]], dtype=str)


def _line_labels(mode: str, pos: np.ndarray, region: np.ndarray) -> np.ndarray:
    line = line_of(pos)
    if mode == "line":
        return line
    out = np.empty(len(pos), dtype=object)
    for r in np.unique(region):
        at = region == r
        if mode == "line-pair":
            ys = np.unique(pos[at, 1].round(3))
            idx = np.searchsorted(ys, pos[at, 1].round(3)) // 2
            out[at] = [f"pair{i}" for i in idx]
            continue
        for ln in np.unique(line[at]):
            on = at & (line == ln)
            mid = np.median(pos[on, 0])
            out[on] = [f"{ln}/{'b' if x > mid else 'a'}" for x in pos[on, 0]]
    return out.astype(str)


def units_for(
    kind: str, positions_m: np.ndarray, split: Sequence[str], block: Block | None = None
) -> np.ndarray:
    """The resampling unit label of each test location.

    Args:
        kind: the split kind (``line-out``, ``holes``: the split is the unit; ``buffer``: a line of a
            split; any other: ``block``; ``location``: every location its own unit).
        positions_m: float ``[L, 2]`` true test positions, metres.
        split: ``[L]`` the name of the split (region) each location was tested in.
        block: the block (default :data:`TILE_M` tiles).
    Returns:
        ``[L]`` str unit labels (equal labels: one unit).
    """
    pos = np.asarray(positions_m, dtype=np.float64).reshape(-1, 2)
    sp = np.asarray(split, dtype=str)
    if len(sp) != len(pos):
        raise StatsError(f"units_for: {len(pos)} positions but {len(sp)} split names")
    if kind in ("line-out", "holes"):
        return sp.copy()
    if kind == "location":
        return np.array([f"{s}/{i}" for i, s in enumerate(sp)], dtype=str)
    if kind == "buffer":
        return np.char.add(np.char.add(sp, "/line@"), line_of(pos))
    blk = block or Block("tile", TILE_M)
    if blk.mode == "location":
        return np.array([f"{s}/{i}" for i, s in enumerate(sp)], dtype=str)
    if blk.mode.startswith("line"):
        return np.char.add(np.char.add(sp, "/line@"), _line_labels(blk.mode, pos, sp))
    tile = np.floor(pos / blk.size_m + 1e-9).astype(np.int64)
    return np.array([f"{s}/tile{tx},{ty}" for s, (tx, ty) in zip(sp, tile, strict=True)], dtype=str)


def design_for(
    kind: str, positions_m: np.ndarray, region: Sequence[str], stratum: Sequence[Any], block: Block
) -> Design:
    """The :class:`Design` of ``block`` on these locations (strata: dispositions)."""
    fixed = kind in FIXED_KINDS
    labels = units_for(kind, positions_m, region, None if fixed else block)
    d = design(labels, stratum, kind=kind if fixed else block.mode)
    return Design(d.unit, d.stratum_of_unit, d.kind, Block("region") if fixed else block)


# ------------------------------------------------------------------------------------------ correlation


def _standardised(values: np.ndarray, group: np.ndarray) -> np.ndarray:
    """``values`` centred and scaled within each group (NaN where a group has no spread)."""
    z = np.full(len(values), np.nan)
    for g in np.unique(group):
        at = group == g
        v = values[at]
        sd = v.std()
        if len(v) > 1 and sd > 0:
            z[at] = (v - v.mean()) / sd
    return z


def _location_pairs(pos: np.ndarray, group: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair ``(i, j)``, ``i < j``, of locations in the same group, and their distance, metres."""
    ii, jj = [], []
    for g in np.unique(group):
        idx = np.flatnonzero(group == g)
        a, b = np.triu_indices(len(idx), k=1)
        ii.append(idx[a])
        jj.append(idx[b])
    i = np.concatenate(ii) if ii else np.zeros(0, dtype=np.int64)
    j = np.concatenate(jj) if jj else np.zeros(0, dtype=np.int64)
    return i, j, np.linalg.norm(pos[i] - pos[j], axis=1)


def correlogram(
    values: np.ndarray, positions_m: np.ndarray, group: Sequence[Any], step_m: float = LAG_STEP_M
) -> dict[str, Any]:
    """Moran-type correlogram of ``values`` (``[L]``, e.g. paired differences per location): per
    distance bin of width ``step_m`` up to :data:`LAG_MAX_M`, the mean product of the values standardised
    within their ``group`` (a split: locations of two splits are never paired), over the location pairs
    of the same group in the bin. Also the same correlation over pairs on the same line (``same_line``,
    by bin). Returns ``{"edges_m", "r", "n_pairs", "r_line", "n_line"}`` (lists; NaN where a bin has
    fewer than :data:`MIN_LAG_PAIRS` pairs)."""
    v = np.asarray(values, dtype=np.float64).ravel()
    pos = np.asarray(positions_m, dtype=np.float64).reshape(-1, 2)
    grp = np.asarray(group).astype(str)
    z = _standardised(v, grp)
    i, j, dist = _location_pairs(pos, grp)
    ok = np.isfinite(z[i]) & np.isfinite(z[j])
    i, j, dist = i[ok], j[ok], dist[ok]
    prod = z[i] * z[j]
    same = np.abs(pos[i, 1] - pos[j, 1]) < 5e-4
    edges = np.arange(0.0, LAG_MAX_M + 1e-9, step_m)
    b = np.digitize(dist, edges) - 1
    out: dict[str, Any] = {"edges_m": edges.tolist(), "r": [], "n_pairs": [], "r_line": [], "n_line": []}
    for k in range(len(edges) - 1):
        for key, sel in (("", b == k), ("_line", (b == k) & same)):
            n = int(sel.sum())
            out["n_pairs" if not key else "n_line"].append(n)
            out["r" + key].append(float(prod[sel].mean()) if n >= MIN_LAG_PAIRS else float("nan"))
    return out


def correlation_range_m(cg: Mapping[str, Any], rho: float = RHO_MAX) -> float:
    """The lower edge of the first distance bin whose correlation is below ``rho`` (bins with too few
    pairs skipped): the distance up to which the values stay correlated; :data:`LAG_MAX_M` if never."""
    for lo, r in zip(cg["edges_m"], cg["r"], strict=False):
        if np.isfinite(r) and r < rho:
            return float(lo)
    return LAG_MAX_M


def _along_line_beyond(cg: Mapping[str, Any], beyond_m: float, rho: float) -> bool:
    """Whether pairs on the same line farther apart than ``beyond_m`` still correlate at ``rho`` or more
    (the mean over the bins that have pairs)."""
    rs, ns = [], []
    for lo, r, n in zip(cg["edges_m"], cg["r_line"], cg["n_line"], strict=False):
        if lo >= beyond_m and np.isfinite(r):
            rs.append(r)
            ns.append(n)
    return bool(rs) and float(np.average(rs, weights=ns)) >= rho


def choose_block(
    values: np.ndarray, positions_m: np.ndarray, group: Sequence[Any], rho: float = RHO_MAX
) -> tuple[Block, dict[str, Any]]:
    """The block of these paired differences (see the module docstring): squares with the side of the
    correlation range (rounded up to :data:`LAG_STEP_M`, at least :data:`TILE_M`), or whole lines where
    errors on one line stay correlated beyond that. Returns the block and the correlogram it rests on
    (with ``range_m``)."""
    cg = correlogram(values, positions_m, group)
    if not np.ptp(np.asarray(values, dtype=np.float64)) > 1e-9:
        # values without spread (a constant difference) have no correlation to measure: any block will do
        cg["range_m"] = 0.0
        return Block("tile", TILE_M), cg
    rng_m = correlation_range_m(cg, rho)
    side = max(TILE_M, math.ceil(rng_m / LAG_STEP_M - 1e-9) * LAG_STEP_M)
    cg["range_m"] = rng_m
    if _along_line_beyond(cg, side, rho):
        return Block("line"), cg
    return Block("tile", float(side)), cg


def effective_units(values: np.ndarray, positions_m: np.ndarray, d: Design) -> tuple[float, float]:
    """``(n_eff, r1)``: the units' effective number ``n (1 - r1) / (1 + r1)``, with ``r1 >= 0`` the
    correlation (mean standardised product) of the means of neighbouring units of one stratum, units
    whose centres are within 1.5 times their typical nearest-neighbour spacing. ``n`` when no unit has a
    neighbour."""
    v = np.asarray(values, dtype=np.float64).ravel()
    pos = np.asarray(positions_m, dtype=np.float64).reshape(-1, 2)
    n = d.n_units
    cnt = np.maximum(np.bincount(d.unit, minlength=n), 1)
    mean = np.bincount(d.unit, weights=v, minlength=n) / cnt
    centre = np.stack([np.bincount(d.unit, weights=pos[:, k], minlength=n) / cnt for k in (0, 1)], 1)
    z = _standardised(mean, d.stratum_of_unit)
    i, j, dist = _location_pairs(centre, d.stratum_of_unit)
    ok = np.isfinite(z[i]) & np.isfinite(z[j])
    if not ok.any():
        return float(n), 0.0
    i, j, dist = i[ok], j[ok], dist[ok]
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, i, dist)
    np.minimum.at(nearest, j, dist)
    spacing = float(np.median(nearest[np.isfinite(nearest)]))
    near = dist <= 1.5 * spacing + 1e-9
    if not near.any():
        return float(n), 0.0
    r1 = float(np.clip(np.mean(z[i[near]] * z[j[near]]), 0.0, 0.99))
    return float(n * (1 - r1) / (1 + r1)), r1


# ------------------------------------------------------------------------------------------ resampling


def hierarchical_counts(d: Design, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """``[n_boot, n_units]`` how often each unit is drawn by a two-level bootstrap: the strata
    (dispositions) with replacement, then, in each stratum drawn, its units with replacement."""
    nu = d.n_units
    strata = [np.flatnonzero(d.stratum_of_unit == s) for s in np.unique(d.stratum_of_unit)]
    counts = np.zeros((n_boot, nu), dtype=np.int32)
    if nu == 0:
        return counts
    top = rng.integers(0, len(strata), size=(n_boot, len(strata)))
    offset = (nu * np.arange(n_boot))[:, None]
    for slot in range(len(strata)):
        for s, members in enumerate(strata):
            rows = np.flatnonzero(top[:, slot] == s)
            if not len(rows):
                continue
            draw = members[rng.integers(0, len(members), size=(len(rows), len(members)))]
            flat = (draw + offset[rows]).ravel()
            counts += np.bincount(flat, minlength=n_boot * nu).reshape(n_boot, nu).astype(np.int32)
    return counts


def seed_weights(n_seeds: int, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """``[n_boot, n_seeds]`` the weight of each seed in a resample: the seeds drawn with replacement,
    as shares (rows sum to one)."""
    if n_seeds <= 1:
        return np.ones((n_boot, max(n_seeds, 1)))
    return rng.multinomial(n_seeds, np.full(n_seeds, 1.0 / n_seeds), size=n_boot) / n_seeds


def weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """``[B]`` the median of each row's pooled sample: ``values`` (``[L]`` or ``[B, L]``) repeated
    ``weights[b, l]`` times (integers; the mean of the two middle values)."""
    w = np.asarray(weights)
    v = np.asarray(values, dtype=np.float64)
    if v.ndim == 1:
        order = np.argsort(v, kind="stable")
        vs, ws = np.broadcast_to(v[order], w.shape), w[:, order]
    else:
        order = np.argsort(v, axis=1, kind="stable")
        vs, ws = np.take_along_axis(v, order, 1), np.take_along_axis(w, order, 1)
    cum = np.cumsum(ws, axis=1, dtype=np.int32)
    n = cum[:, -1]
    lo = (cum > ((n - 1) // 2)[:, None]).argmax(axis=1)
    hi = (cum > (n // 2)[:, None]).argmax(axis=1)
    r = np.arange(len(n))
    return 0.5 * (vs[r, lo] + vs[r, hi])


def _seed_medians(
    errors: np.ndarray, counts: np.ndarray, rng: np.random.Generator, n_boot: int
) -> np.ndarray:
    """``[B]`` the median of each resample: the seeds drawn with replacement (:func:`seed_weights`), each
    location's errors averaged over them, the locations weighted by ``counts`` (``[B, L]``). The
    resamples that drew the same seeds share one sort (at most ``C(2S - 1, S)`` of them)."""
    e = np.atleast_2d(np.asarray(errors, dtype=np.float64))
    if e.shape[0] == 1:
        return weighted_median(e[0], counts)
    w = seed_weights(e.shape[0], rng, n_boot)
    combos, which = np.unique(w, axis=0, return_inverse=True)
    if len(combos) > 64:  # many seeds: one sort per resample
        return weighted_median(w @ e, counts)
    out = np.empty(n_boot)
    for k, c in enumerate(combos):
        rows = np.flatnonzero(which.ravel() == k)
        out[rows] = weighted_median(c @ e, counts[rows])
    return out


def interval(dist: np.ndarray, level: float = LEVEL) -> dict[str, float]:
    """Percentile interval of a bootstrap distribution, each endpoint's Monte-Carlo standard error (the
    spread of the endpoints of :data:`N_BATCHES` batches, over the square root of their number; the
    larger of the two) and ``res_cm``, the digit it is printed to (:func:`resolution_cm`)."""
    q = [(1 - level) / 2, (1 + level) / 2]
    lo, hi = np.quantile(dist, q)
    batches = np.array_split(np.asarray(dist), N_BATCHES)
    ends = np.array([np.quantile(b, q) for b in batches if len(b) > 1])
    mc = ends.std(axis=0, ddof=1) / math.sqrt(len(ends)) if len(ends) > 1 else np.array([np.nan, np.nan])
    se = float(np.max(mc))
    return {"low_m": float(lo), "high_m": float(hi), "mc_se_m": se, "res_cm": resolution_cm(se)}


def median_interval(
    errors_m: np.ndarray, d: Design, rng: np.random.Generator, n_boot: int = N_BOOT
) -> dict[str, float]:
    """Interval of the median of seed-averaged errors (``[S, L]`` or ``[L]``) under the hierarchical
    bootstrap (:func:`hierarchical_counts`, seeds with replacement)."""
    e = np.atleast_2d(np.asarray(errors_m, dtype=np.float64))
    if e.shape[1] == 0 or d.n_units == 0:
        return {
            "low_m": float("nan"),
            "high_m": float("nan"),
            "mc_se_m": float("nan"),
            "res_cm": float("nan"),
        }
    counts = hierarchical_counts(d, rng, n_boot)
    return interval(_seed_medians(e, counts[:, d.unit], rng, n_boot))


def median_ci(
    errors_m: np.ndarray, d: Design, seed: int | np.random.Generator = 0, n_boot: int = N_BOOT
) -> tuple[float, float]:
    """``(low, high)`` of :func:`median_interval` (a seed or a generator)."""
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    c = median_interval(errors_m, d, rng, n_boot)
    return (c["low_m"], c["high_m"])


def diff_interval(
    err_a: np.ndarray, err_b: np.ndarray, d: Design, rng: np.random.Generator, n_boot: int = N_BOOT
) -> dict[str, float]:
    """Interval of ``median(A) - median(B)`` (each ``[S, L]``, seed-averaged), the two resampled over the
    same units and each over its own seeds."""
    counts = hierarchical_counts(d, rng, n_boot)[:, d.unit]
    ma = _seed_medians(err_a, counts, rng, n_boot)
    mb = _seed_medians(err_b, counts, rng, n_boot)
    return interval(ma - mb)


def permutation_p(
    a: np.ndarray, b: np.ndarray, d: Design, rng: np.random.Generator, n_perm: int = N_PERM
) -> dict[str, Any]:
    """Two-sided paired permutation test of ``median(a) - median(b)`` (``[L]`` each, aligned) on units:
    under the null A and B are exchangeable within a unit, so each resample swaps them in a random set
    of units (:func:`scipy.stats.permutation_test`, ``permutation_type="samples"``; exact when ``2**n <=
    n_perm``). Returns ``{"p", "exact", "n_perm", "mc_se"}`` (``mc_se``: Monte-Carlo standard error of
    p, 0 when exact)."""
    from scipy.stats import permutation_test

    n, L = d.n_units, len(a)
    if n == 0 or L == 0:
        return {"p": float("nan"), "exact": True, "n_perm": 0, "mc_se": 0.0}
    if n == 1:  # one unit: the identity and its mirror, no evidence either way
        return {"p": 1.0, "exact": True, "n_perm": 2, "mc_se": 0.0}
    vals = np.concatenate([a, b])
    order = np.argsort(vals, kind="stable")
    sv = vals[order]
    unit = np.concatenate([d.unit, d.unit])[order]
    is_b = np.concatenate([np.zeros(L, bool), np.ones(L, bool)])[order]

    ranks = np.arange(1, 2 * L + 1, dtype=np.int32)

    def median_at(cum: np.ndarray) -> np.ndarray:
        lo = (cum <= (L - 1) // 2).sum(axis=-1)  # the first index where the running count passes it
        hi = (cum <= L // 2).sum(axis=-1)
        return 0.5 * (sv[lo] + sv[hi])

    def statistic(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
        flip = np.asarray(x) >= n
        cum_a = np.cumsum(is_b == flip[..., unit], axis=-1, dtype=np.int32)
        return median_at(cum_a) - median_at(ranks - cum_a)

    res = permutation_test(
        (np.arange(n), np.arange(n) + n),
        statistic,
        permutation_type="samples",
        vectorized=True,
        n_resamples=n_perm,
        alternative="two-sided",
        random_state=rng,
        batch=2500,
    )
    exact = 2**n <= n_perm
    p = float(min(1.0, res.pvalue))
    return {
        "p": p,
        "exact": exact,
        "n_perm": 2**n if exact else n_perm,
        "mc_se": 0.0 if exact else math.sqrt(p * (1 - p) / n_perm),
    }


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values (a NaN counts as 1): reject where the adjusted p < alpha."""
    p = np.nan_to_num(np.asarray(pvalues, dtype=np.float64), nan=1.0)
    m = p.size
    if m == 0:
        return p
    order = np.argsort(p, kind="stable")
    adj = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * p[order]))
    out = np.empty(m)
    out[order] = adj
    return out


def wilcoxon_p(diffs: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of per-unit differences (1.0 when all are zero, NaN when empty)."""
    from scipy.stats import wilcoxon

    x = np.asarray(diffs, dtype=np.float64)
    if x.size == 0:
        return float("nan")
    if not np.any(x != 0):
        return 1.0
    return float(wilcoxon(x).pvalue)


def paired(
    err_a_m: np.ndarray,
    err_b_m: np.ndarray,
    d: Design,
    seed: int | np.random.Generator = 0,
    n_boot: int = N_BOOT,
    n_perm: int = N_PERM,
) -> dict[str, Any]:
    """A against B on the same locations (``[L]`` or ``[S, L]`` per-seed errors, aligned): the
    difference of medians ``diff_median_m`` (negative: A better), its hierarchical interval ``ci_low_m``
    / ``ci_high_m`` (``ci_mc_se_m``), the permutation ``p`` of the same difference on units, ``n_units``,
    ``n`` (locations)."""
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    a2 = np.atleast_2d(np.asarray(err_a_m, dtype=np.float64))
    b2 = np.atleast_2d(np.asarray(err_b_m, dtype=np.float64))
    if a2.shape[1] != len(d.unit) or b2.shape[1] != len(d.unit):
        raise StatsError(f"{a2.shape[1]} and {b2.shape[1]} errors but the design has {len(d.unit)} locations")
    a, b = a2.mean(0), b2.mean(0)
    if a.size == 0:
        nan = float("nan")
        return {
            "diff_median_m": nan,
            "ci_low_m": nan,
            "ci_high_m": nan,
            "ci_mc_se_m": nan,
            "ci_res_cm": nan,
            "p": nan,
            "p_mc_se": 0.0,
            "exact": True,
            "n_units": 0,
            "n": 0,
        }
    t = permutation_p(a, b, d, rng, n_perm)
    ci = diff_interval(a2, b2, d, rng, n_boot)
    return {
        "diff_median_m": float(np.median(a) - np.median(b)),
        "ci_low_m": ci["low_m"],
        "ci_high_m": ci["high_m"],
        "ci_mc_se_m": ci["mc_se_m"],
        "ci_res_cm": ci["res_cm"],
        "p": t["p"],
        "p_mc_se": t["mc_se"],
        "exact": t["exact"],
        "n_units": d.n_units,
        "n": int(a.size),
    }


# ------------------------------------------------------------------------------------------ a cell

#: the variants of every decision: the block the data give, half and twice it
VARIANTS = ("base", "half", "twice")


@dataclass(frozen=True)
class CellData:
    """One cell's per-location errors and design.

    Attributes:
        key: the cell's name (``(map, split)``): the root of every random stream of its rows.
        kind: the split kind (``random-tp``, ``holes``, ``line-out``, ``spacing``, ``buffer``, a plug-in's).
        errors_m: ``method -> [S, L]`` each seed's error at the cell's ``L`` test locations, metres.
        positions_m: ``[L, 2]`` true test positions, metres.
        region: ``[L]`` the split (disposition, hole, held-out line) each location was tested in.
        disposition: ``[L]`` the disposition of each location (the strata of the bootstrap).
        seeded: ``method -> bool`` whether its result depends on the seed (a training draw).
        reference: the method every verdict is against (the centroid), or None.
        why_not: ``method -> reasons`` besides the test that keep it from "learned" (collapsed
            predictions, a validation loss above the centroid's).
        seeds: ``method -> seed values`` (labels of the rows of ``errors_m``).
    """

    key: tuple[str, ...]
    kind: str
    errors_m: Mapping[str, np.ndarray]
    positions_m: np.ndarray
    region: np.ndarray
    disposition: np.ndarray
    seeded: Mapping[str, bool] = field(default_factory=dict)
    reference: str | None = "centroid"
    why_not: Mapping[str, Sequence[str]] = field(default_factory=dict)
    seeds: Mapping[str, Sequence[int]] = field(default_factory=dict)

    @property
    def methods(self) -> list[str]:
        return list(self.errors_m)

    @property
    def family(self) -> list[str]:
        """The methods compared pair by pair (all but the reference)."""
        return [m for m in self.errors_m if m != self.reference]

    def mean_m(self, m: str) -> np.ndarray:
        return np.atleast_2d(self.errors_m[m]).mean(0)

    def n_seeds(self, m: str) -> int:
        return int(np.atleast_2d(self.errors_m[m]).shape[0])


def _scaled(block: Block, factor: float) -> Block:
    if factor == 1 or block.mode not in ("tile", "line"):
        return block
    if block.mode == "tile":
        return Block("tile", block.size_m * factor)
    return Block("line-half") if factor < 1 else Block("line-pair")


def _block_of(c: CellData, a: str, b: str | None, factor: float) -> tuple[Block, dict[str, Any]]:
    """The block of ``a - b`` (``a``'s own errors when ``b`` is None): from the correlogram of those
    per-location values, fixed by the split for region kinds, scaled by ``factor``."""
    values = c.mean_m(a) - (c.mean_m(b) if b is not None else 0.0)
    if c.kind == "location":
        return Block("location"), {"edges_m": [], "r": [], "n_pairs": [], "r_line": [], "range_m": None}
    blk, cg = choose_block(values, c.positions_m, c.region)
    if c.kind in FIXED_KINDS:
        blk = Block("region")
    return _scaled(blk, factor), cg


@dataclass
class _Cell:
    """Working state of one cell while it is judged: blocks by pair (``(a, b)``; ``(m, None)`` for a
    method's own errors), designs by block, the tests of the claims and of the pairs."""

    data: CellData
    factor: float = 1.0
    blocks: dict[tuple[str, str | None], tuple[Block, dict[str, Any]]] = field(default_factory=dict)
    designs: dict[tuple[str, str], Design] = field(default_factory=dict)
    claims: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    pairs: dict[tuple[str, str], dict[str, dict[str, Any]]] = field(default_factory=dict)

    def design(self, block: Block) -> Design:
        k = (block.mode, f"{block.size_m}")
        if k not in self.designs:
            c = self.data
            self.designs[k] = design_for(c.kind, c.positions_m, c.region, c.disposition, block)
        return self.designs[k]

    def block(self, a: str, b: str | None) -> tuple[Block, dict[str, Any]]:
        if (a, b) not in self.blocks:
            self.blocks[(a, b)] = _block_of(self.data, a, b, self.factor)
        return self.blocks[(a, b)]

    def pair_block(self, a: str, b: str | None, variant: str) -> Block:
        base = self.block(a, b)[0]
        return base if variant == "base" else base.variants().get(variant, base)


def _test_pair(w: _Cell, a: str, b: str, variant: str, n_boot: int, n_perm: int) -> dict[str, Any]:
    """The paired statistics of ``a - b`` at one block variant, from the pair's own stream, with the
    block, the correlation range it came from and the effective units."""
    blk = w.pair_block(a, b, variant)
    d = w.design(blk)
    c = w.data
    # the stream is keyed by the block, not the variant: half of one block is the base of a halved one
    res = paired(c.errors_m[a], c.errors_m[b], d, stream(*c.key, a, b, blk.mode, blk.size_m), n_boot, n_perm)
    n_eff, r1 = effective_units(c.mean_m(a) - c.mean_m(b), c.positions_m, d)
    return {
        **res,
        "block": blk.describe(),
        "block_m": blk.size_m,
        "unit": unit_name(d.kind, 1),
        "range_m": w.block(a, b)[1]["range_m"],
        "n_eff": n_eff,
        "unit_correlation": r1,
    }


def _perms(n_perm: int, m: int, alpha: float) -> int:
    """Random sign patterns for a family of ``m``: at least ``n_perm``, and enough that the smallest
    Monte-Carlo p, ``2 / (R + 1)``, is a quarter of Holm's first threshold ``alpha / m``."""
    return max(n_perm, int(math.ceil(8 * max(m, 1) / alpha)))


def _run_tests(w: _Cell, n_boot: int, n_perm: int, n_perm_claims: int) -> None:
    """Every claim (method vs the reference) and every pair of the family, at each block variant (a
    variant equal to the base block reuses its result)."""
    c = w.data
    jobs: list[tuple[str, str, dict, int]] = []
    if c.reference in c.errors_m:
        jobs += [(m, c.reference, w.claims.setdefault(m, {}), n_perm_claims) for m in c.family]
    fam = c.family
    for i, a in enumerate(fam):
        for b in fam[i + 1 :]:
            x, y = sorted((a, b))
            jobs.append((x, y, w.pairs.setdefault((x, y), {}), n_perm))
    for a, b, slot, r in jobs:
        base = w.pair_block(a, b, "base")
        for v in VARIANTS:
            blk = w.pair_block(a, b, v)
            slot[v] = slot["base"] if v != "base" and blk == base else _test_pair(w, a, b, v, n_boot, r)


def _holm_into(tests: list[dict[str, Any]]) -> None:
    """Holm-adjust a family of tests in place (``p_holm``), variant by variant."""
    for v in VARIANTS:
        fam = [t[v] for t in tests]
        for t, q in zip(fam, holm([t["p"] for t in fam]), strict=True):
            t.setdefault("p_holm_by", {})[v] = float(q)


def _side(t: Mapping[str, Any], v: str, alpha: float) -> int:
    """-1: the first is better, +1: worse, 0: not resolved (Holm p and interval must agree)."""
    q = t.get("p_holm_by", {}).get(v, 1.0)
    if not (q < alpha):
        return 0
    if t["ci_high_m"] < 0 and t["diff_median_m"] < 0:
        return -1
    if t["ci_low_m"] > 0 and t["diff_median_m"] > 0:
        return 1
    return 0


def _decide(slot: Mapping[str, dict[str, Any]], need: int, alpha: float) -> dict[str, Any]:
    """The decision of one test over the block variants: ``side`` at the base block, ``unstable`` when a
    variant with enough units decides otherwise, ``undetermined`` when the base has too few units."""
    base = slot["base"]
    sides = {v: _side(slot[v], v, alpha) for v in VARIANTS if slot[v]["n_units"] >= need}
    out = {"sides": {v: _side(slot[v], v, alpha) for v in VARIANTS}, "p_holm": base["p_holm_by"]["base"]}
    if base["n_units"] < need:
        return {
            **out,
            "side": 0,
            "state": "undetermined",
            "why": f"undetermined: {base['n_units']} units, {need} needed",
        }
    if len(set(sides.values())) > 1:
        return {
            **out,
            "side": 0,
            "state": "unstable",
            "why": "unstable: the decision changes with the "
            "block (" + ", ".join(f"{v} {s:+d}" for v, s in out["sides"].items()) + ")",
        }
    return {**out, "side": sides["base"], "state": "decided", "why": ""}


def _seed_summary(c: CellData, m: str) -> dict[str, Any]:
    e = np.atleast_2d(c.errors_m[m])
    med = [float(np.median(row)) for row in e]
    return {
        "n_seeds": len(med),
        "seeds": list(c.seeds.get(m, range(len(med)))),
        "seed_medians_m": med,
        "seed_spread_m": float(max(med) - min(med)) if med else float("nan"),
        "seeded": bool(c.seeded.get(m, True)),
    }


def _outcome(w: _Cell, m: str, need: int, alpha: float) -> dict[str, Any]:
    """learned / worse than the centroid / not shown, with the reasons."""
    c = w.data
    if m == c.reference:
        return {"outcome": "reference", "why": ["the reference: it predicts the training centroid"]}
    if m not in w.claims:
        return {"outcome": "not shown", "why": ["no reference in this cell"]}
    slot = w.claims[m]
    dec = _decide(slot, need, alpha)
    base = slot["base"]
    why = [dec.pop("why")] if dec["why"] else []
    dec.pop("why", None)
    gap = (
        f"(Δ {100 * base['diff_median_m']:+.1f} cm, interval [{100 * base['ci_low_m']:+.1f}, "
        f"{100 * base['ci_high_m']:+.1f}], Holm p {dec['p_holm']:.2g})"
    )
    extra = list(c.why_not.get(m, []))
    if dec["state"] == "decided" and dec["side"] == 0:
        why.append(f"not better than the centroid beyond doubt {gap}")
    if dec["side"] > 0:
        return {
            "outcome": "worse than the centroid",
            "why": [f"worse than the centroid {gap}", *extra],
            "vs_reference": base,
            **dec,
        }
    if dec["side"] < 0 and not extra:
        return {"outcome": "learned", "why": [], "vs_reference": base, **dec}
    return {"outcome": "not shown", "why": why + extra, "vs_reference": base, **dec}


def _method_row(w: _Cell, m: str, need: int, alpha: float, n_boot: int) -> dict[str, Any]:
    c = w.data
    e = c.mean_m(m)
    blk, cg = w.block(m, None)
    d = w.design(blk)
    ci = median_interval(c.errors_m[m], d, stream(*c.key, m, "median"), n_boot)
    n_eff, r1 = effective_units(e, c.positions_m, d)
    return {
        "median_m": float(np.median(e)),
        "median_ci_m": [ci["low_m"], ci["high_m"]],
        "median_ci_mc_se_m": ci["mc_se_m"],
        "median_ci_res_cm": ci["res_cm"],
        "mean_m": float(np.mean(e)),
        "p90_m": float(np.percentile(e, 90)),
        "n_locations": int(e.size),
        "block": blk.describe(),
        "block_mode": blk.mode,
        "block_m": blk.size_m,
        "unit": unit_name(d.kind, 1),
        "interval_unit": unit_name(d.kind, 1),
        "n_units": d.n_units,
        "n_eff": n_eff,
        "unit_correlation": r1,
        "range_m": cg["range_m"],
        **_seed_summary(c, m),
        **_outcome(w, m, need, alpha),
    }


def _seed_gate(c: CellData) -> str | None:
    """Why the cell cannot rank for want of training draws, or None."""
    short = {m: c.n_seeds(m) for m in c.family if c.seeded.get(m, True) and c.n_seeds(m) < MIN_SEEDS}
    if not short:
        return None
    k = min(short.values())
    what = "one training draw" if k == 1 else f"{k} training draws"
    return (
        f"undetermined: {what} ({', '.join(sorted(short))}; a ranking needs {MIN_SEEDS} seeds of every "
        "seeded method)"
    )


def _pair_rows(w: _Cell, need: int, alpha: float, gate: str | None) -> list[dict[str, Any]]:
    out = []
    for (a, b), slot in w.pairs.items():
        dec = _decide(slot, need, alpha)
        base = slot["base"]
        resolved = gate is None and dec["state"] == "decided" and dec["side"] != 0
        state = "undetermined" if gate is not None else dec["state"]
        out.append(
            {
                "a": a,
                "b": b,
                **{
                    k: base[k]
                    for k in ("diff_median_m", "ci_low_m", "ci_high_m", "ci_mc_se_m", "ci_res_cm", "p")
                },
                **{k: base[k] for k in ("p_mc_se", "exact", "n_units", "block", "block_m", "unit")},
                **{k: base[k] for k in ("n_eff", "range_m", "unit_correlation")},
                "p_holm": dec["p_holm"],
                "sides": dec["sides"],
                "state": state,
                "why": gate or dec["why"],
                "unstable": dec["state"] == "unstable",
                "resolved": resolved,
                "better": (a if dec["side"] < 0 else b) if resolved else None,
            }
        )
    return out


def partial_ranks(names: Sequence[str], pairs: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """``1 +`` the number of methods that beat each one in a resolved pair (``pair["better"]``)."""
    beaten = dict.fromkeys(names, 0)
    for p in pairs:
        if p.get("resolved") and p.get("better") and p["a"] in beaten and p["b"] in beaten:
            loser = p["b"] if p["better"] == p["a"] else p["a"]
            beaten[loser] += 1
    return {m: 1 + beaten[m] for m in names}


def winner(names: Sequence[str], pairs: Sequence[Mapping[str, Any]]) -> str | None:
    """The method that beats every other one of ``names`` in a resolved pair (None with fewer than two)."""
    if len(names) < 2:
        return None
    for m in names:
        mine = [p for p in pairs if m in (p["a"], p["b"]) and p["a"] in names and p["b"] in names]
        if mine and all(p["resolved"] and p["better"] == m for p in mine):
            return m
    return None


def ranks_among(judgement: Mapping[str, Any], names: Sequence[str]) -> dict[str, int | None]:
    """Partial-order ranks of the judgement's methods restricted to ``names`` (its resolved pairs among
    them); None for all where the cell cannot rank."""
    fam = [m for m in judgement.get("family", []) if m in names]
    out: dict[str, int | None] = dict.fromkeys(names)
    if judgement.get("rankable"):
        out.update(partial_ranks(fam, judgement.get("pairs", [])))
    return out


def oriented(judgement: Mapping[str, Any], a: str, b: str) -> dict[str, Any] | None:
    """The test of ``a - b`` in a judgement (a pair, or a claim against the reference), oriented so that
    negative means ``a`` is better; None when the judgement holds neither."""
    if b == judgement.get("reference") and a in judgement["methods"]:
        t = judgement["methods"][a].get("vs_reference")
        return None if t is None else {**t, "p_holm": judgement["methods"][a].get("p_holm")}
    if a == judgement.get("reference"):
        t = oriented(judgement, b, a)
        return None if t is None else _flip(t)
    for p in judgement.get("pairs", []):
        if (p["a"], p["b"]) == (a, b):
            return dict(p)
        if (p["a"], p["b"]) == (b, a):
            return _flip(p)
    return None


def _flip(t: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(t)
    out["diff_median_m"] = -t["diff_median_m"]
    out["ci_low_m"], out["ci_high_m"] = -t["ci_high_m"], -t["ci_low_m"]
    if "a" in t:
        out["a"], out["b"] = t["b"], t["a"]
    return out


def _cm(x: float) -> str:
    return f"{100 * x:+.1f}"


def _pair_warnings(rows: Mapping[str, Mapping[str, Any]], pairs: list[dict[str, Any]], ranks) -> list[str]:
    """Unstable pairs, unresolved pairs of methods that learned, and pairs closer than a side's seeds."""
    out = []
    n = len(pairs)
    for p in pairs:
        a, b = p["a"], p["b"]
        learned = [rows[x]["outcome"] == "learned" for x in (a, b)]
        gap = f"Δ median {a} − {b} {_cm(p['diff_median_m'])} cm [{_cm(p['ci_low_m'])}, {_cm(p['ci_high_m'])}]"
        if p["unstable"] or (
            p["state"] == "undetermined" and p["why"].startswith("undetermined: ") and "units" in p["why"]
        ):
            out.append(f"{a} and {b}: {p['why']}; {gap}")
        elif all(learned) and not p["resolved"] and p["state"] == "decided":
            share = ranks.get(a) == ranks.get(b)
            out.append(
                f"{a} and {b}: not resolved ({gap}, permutation p = {p['p']:.2g}, Holm p = {p['p_holm']:.2g} "
                f"over {n} pair{'s' if n > 1 else ''} on {p['n_units']} units)"
                + (f": they share rank {ranks.get(a)}" if share else ": ranked apart only through others")
            )
        spread = max(rows[a]["seed_spread_m"], rows[b]["seed_spread_m"])
        if any(learned) and spread > abs(p["diff_median_m"]) and spread > 0 and not p["resolved"]:
            who = a if rows[a]["seed_spread_m"] >= rows[b]["seed_spread_m"] else b
            out.append(
                f"{who}: its seeds disagree by {100 * spread:.1f} cm, more than {a} and {b} differ "
                f"({100 * abs(p['diff_median_m']):.1f} cm): their order is not settled"
            )
    return out


def _correlation_summary(w: _Cell) -> dict[str, Any]:
    """The cell's measured correlation: the range of each pair's differences (``"a − b"``, and each
    claim's ``"m − centroid"``), and the mean correlogram over pairs and over claims, per distance bin."""
    c = w.data
    keys = [*w.pairs, *((m, c.reference) for m in w.claims)]
    ranges = {f"{a} − {b}": w.block(a, b)[1]["range_m"] for a, b in keys}

    def mean_r(ks):
        rs = np.array([w.block(a, b)[1]["r"] for a, b in ks], dtype=np.float64)
        if not rs.size:
            return []
        ok = np.isfinite(rs)
        n = ok.sum(0)
        mean = np.where(ok, rs, 0.0).sum(0) / np.maximum(n, 1)
        return [float(x) if k else None for x, k in zip(mean, n, strict=True)]

    cg = next(iter(w.blocks.values()), (None, {"edges_m": []}))[1]
    return {
        "range_m": ranges,
        "correlogram": {
            "edges_m": cg.get("edges_m", []),
            "r_pairs": mean_r(list(w.pairs)),
            "r_claims": mean_r([(m, c.reference) for m in w.claims]),
        },
    }


def _cell_value(w: _Cell, rows, pairs, need: int, gate: str | None) -> dict[str, Any]:
    """The judgement of one cell (see :func:`judge_cells`)."""
    c = w.data
    fam = c.family
    short = [p for p in pairs if p["n_units"] < need]
    too_few = (
        f"undetermined: {max(p['n_units'] for p in short)} units, {need} needed for {len(pairs)} pairs"
        if pairs and len(short) == len(pairs)
        else None
    )
    rankable = gate is None and too_few is None and len(fam) > 0
    ranks = partial_ranks(fam, pairs) if rankable else dict.fromkeys(fam)
    for m in c.methods:
        rows[m]["rank"] = ranks.get(m)
    tested = [w.block(a, b)[0] for a, b in w.pairs] or [w.block(m, c.reference)[0] for m in w.claims]
    coarse = max(tested or [w.block(m, None)[0] for m in c.methods], key=Block.coarseness)
    d = w.design(coarse)
    warnings = [x for x in (gate, too_few) if x]
    n_eff = min((p["n_eff"] for p in pairs), default=float("nan"))
    if np.isfinite(n_eff) and n_eff < need and not too_few:
        warnings.append(f"effective units {n_eff:.1f} < {need} needed: neighbouring units still correlate")
    warnings += _pair_warnings(rows, pairs, ranks)
    return {
        "key": list(c.key),
        "kind": c.kind,
        "reference": c.reference,
        "methods": rows,
        "family": fam,
        "pairs": pairs,
        "ranks": ranks,
        "winner": winner(fam, pairs) if rankable else None,
        "rankable": rankable,
        "undetermined": gate or too_few,
        "warnings": warnings,
        "block": coarse.describe(),
        "block_m": coarse.size_m,
        "unit": unit_name(d.kind, 1),
        "interval_unit": unit_name(d.kind, 1),
        "n_units": d.n_units,
        "n_eff": n_eff,
        "n_needed": need,
        "n_locations": int(len(c.positions_m)),
        "design": d.describe(),
        "n_seeds": min((rows[m]["n_seeds"] for m in fam if rows[m]["seeded"]), default=1),
        **_correlation_summary(w),
    }


def judge_cells(
    cells: Sequence[CellData],
    *,
    alpha: float = ALPHA,
    n_boot: int | None = None,
    n_perm: int | None = None,
    block_factor: float = 1.0,
) -> list[dict[str, Any]]:
    """The whole judgement of each cell, the verdicts Holm-corrected over every method and cell given.

    Returns one dict per cell: ``methods`` (per method: median with interval and its Monte-Carlo error,
    mean, p90, block, units, effective units, seeds and their spread, ``outcome`` with ``why``, the test
    against the reference, ``rank``), ``pairs`` (every pair of the family: difference, interval,
    permutation p, Holm p, state, resolved, better), ``ranks``, ``winner``, ``rankable``,
    ``undetermined``, ``warnings``, the cell's (coarsest) ``block``, ``unit``, ``n_units``, ``n_eff``,
    ``n_needed``, ``n_seeds``, correlograms. ``block_factor`` scales every block (the sensitivity tests).
    """
    n_boot = N_BOOT if n_boot is None else n_boot
    n_perm = N_PERM if n_perm is None else n_perm
    work = []
    n_claims = sum(len(c.family) for c in cells if c.reference in c.errors_m)
    for c in cells:
        w = _Cell(c, block_factor)
        n_pairs = len(c.family) * (len(c.family) - 1) // 2
        _run_tests(w, n_boot, _perms(n_perm, n_pairs, alpha), _perms(n_perm, n_claims, alpha))
        _holm_into(list(w.pairs.values()))
        work.append(w)
    claims = [s for w in work for s in w.claims.values()]
    _holm_into(claims)
    need_claims = units_needed(len(claims), alpha)
    out = []
    for w in work:
        need = units_needed(len(w.pairs), alpha)
        rows = {m: _method_row(w, m, need_claims, alpha, n_boot) for m in w.data.methods}
        gate = _seed_gate(w.data)
        pairs = _pair_rows(w, need, alpha, gate)
        val = _cell_value(w, rows, pairs, need, gate)
        val["n_needed_verdict"] = need_claims
        out.append(val)
    return out


def judge_cell(cell: CellData, **kw: Any) -> dict[str, Any]:
    """:func:`judge_cells` of one cell (its verdicts Holm-corrected over its own methods)."""
    return judge_cells([cell], **kw)[0]


def resolution_cm(mc_se_m: float) -> float:
    """The last printed digit of an endpoint from its Monte-Carlo standard error alone, cm: 0.1, 1, 10 or
    100, the finest at which twice the error stays within half a digit (for results that do not carry
    :func:`interval`'s ``res_cm``)."""
    se_cm = 100 * (mc_se_m if np.isfinite(mc_se_m) else 0.0)
    for r in (0.1, 1.0, 10.0):
        if 2 * se_cm <= r / 2:
            return r
    return 100.0


def seed_spread(values: Sequence[float | None]) -> dict[str, Any]:
    """The spread of one number over seeds (a follower's RMS, a run's median): ``{"n", "min", "max",
    "range"}`` of the finite values (None where there are none)."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if not v.size:
        return {"n": 0, "min": None, "max": None, "range": None}
    return {"n": int(v.size), "min": float(v.min()), "max": float(v.max()), "range": float(np.ptp(v))}


def pass_count(passed: Sequence[bool], required_share: float = 1.0) -> dict[str, Any]:
    """A pass over noise seeds (the units of a follower's floor): ``{"passed": n, "runs": N, "pass": bool}``
    where ``pass`` holds when at least ``required_share`` of the seeds passed (1.0: every seed)."""
    x = np.asarray(passed, dtype=bool)
    n = int(x.sum())
    return {"passed": n, "runs": int(x.size), "pass": bool(x.size and n >= required_share * x.size - 1e-9)}


@dataclass(frozen=True)
class Change:
    """One row of a comparison of two runs of the same method on the same locations: ``before`` and
    ``after`` ``[S, L]`` per-seed errors (metres), the locations' positions, regions and dispositions."""

    key: tuple[str, ...]
    kind: str
    before_m: np.ndarray
    after_m: np.ndarray
    positions_m: np.ndarray
    region: np.ndarray
    disposition: np.ndarray
    seeded: bool = True


def judge_changes(
    changes: Sequence[Change], *, alpha: float = ALPHA, n_boot: int | None = None, n_perm: int | None = None
) -> list[dict[str, Any]]:
    """``after - before`` of each change with the same statistic, block rule, sensitivity check, seed
    and unit gates as a cell's pairs, Holm-corrected over all the changes (``benchmark compare``)."""
    n_boot = N_BOOT if n_boot is None else n_boot
    n_perm = N_PERM if n_perm is None else n_perm
    out, slots = [], []
    need = units_needed(len(changes), alpha)
    r = _perms(n_perm, len(changes), alpha)
    for ch in changes:
        cell = CellData(
            ch.key,
            ch.kind,
            {"after": ch.after_m, "before": ch.before_m},
            ch.positions_m,
            ch.region,
            ch.disposition,
            {"after": ch.seeded, "before": ch.seeded},
            "before",
        )
        w = _Cell(cell)
        blk = w.block("after", "before")[0]
        slot = {}
        for v in VARIANTS:
            b = w.pair_block("after", "before", v)
            slot[v] = (
                slot["base"] if v != "base" and b == blk else _test_pair(w, "after", "before", v, n_boot, r)
            )
        slots.append(slot)
        out.append((ch, w))
    _holm_into(slots)
    rows = []
    for (ch, w), slot in zip(out, slots, strict=True):
        dec = _decide(slot, need, alpha)
        short = (
            ch.seeded
            and min(np.atleast_2d(ch.before_m).shape[0], np.atleast_2d(ch.after_m).shape[0]) < MIN_SEEDS
        )
        state = "undetermined" if short else dec["state"]
        why = f"undetermined: fewer than {MIN_SEEDS} seeds" if short else dec["why"]
        resolved = state == "decided" and dec["side"] != 0
        rows.append(
            {
                **slot["base"],
                "p_holm": dec["p_holm"],
                "sides": dec["sides"],
                "state": state,
                "why": why,
                "resolved": resolved,
                "unstable": dec["state"] == "unstable",
                "range_m": w.block("after", "before")[1]["range_m"],
                "n_needed": need,
            }
        )
    return rows
