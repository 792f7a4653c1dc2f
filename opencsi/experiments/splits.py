"""Train / validation / test splits by location (never by snapshot), each with a content hash.

The paper's splits (docs/reference.md §1.4) and the spatially honest ones (§5):

- ``random_tp``: 90 % of locations train, the other 10 % split equally into validation and test;
  a disposition is a seed of the permutation (paper: 3 dispositions). ``min_test`` / ``min_val`` raise the
  test and validation counts on small maps (taken from training): 5 % of a 122-stop map is 6 locations,
  too few for a bootstrap interval to separate a network from the centroid.
- ``hole``: one 50 x 50 cm square centred on a line (on the paper's grid: the 51 stops of one line
  within +-25 cm); test = the locations in the square, validation = as many random other locations,
  train = the rest. Three holes at fixed places (:data:`HOLE_PLACES`).
- ``spacing``: reference points (RPs) every ``spacing_m`` along each line, the stops in between are test
  points (TPs), split equally into validation and test; dispositions shift the RP grid by
  ``d * max(1, s // 3)`` grid steps (s = spacing in steps), ``min(3, s)`` of them (paper: 3, 2 for 2 cm).
- ``line_out``: test = every location of one line; validation = a neighbouring line (so early stopping
  sees the same kind of extrapolation the test asks for); train = the other lines.
- ``buffer``: test = ``n_blocks`` segments of ``block_m`` on distinct lines (placed by the disposition);
  every location within ``buffer_m`` of a test location is removed; validation = random remaining
  locations (as many as test), train = the rest. The test set is the same for every buffer distance of a
  disposition, so errors against the buffer are paired.

A :class:`Split` holds location *ids*; :meth:`Split.rows` maps them to snapshot rows of a feature set.

Splits are the sixth kind of part: a :class:`SplitProtocol` turns a map's locations into its splits, and
the five above are the built-in protocols (:class:`RandomTP`, :class:`Holes`, :class:`Spacing`,
:class:`LineOut`, :class:`Buffer`); a user's protocol plugs in the same way (docs/extending.md).
"""

from __future__ import annotations

import logging
import math
from typing import Any, ClassVar

import numpy as np

from opencsi.parts.locations import Locations
from opencsi.parts.split import SPLIT_DEFAULT_LR, Split, SplitProtocol

log = logging.getLogger(__name__)

#: (line as a fraction of the line count, x centre as a fraction of the line length) of the three holes
HOLE_PLACES: tuple[tuple[float, float], ...] = ((0.15, 0.25), (0.5, 0.5), (0.85, 0.75))
HOLE_SIZE_M = 0.5


def _ids(locs: Locations, mask: np.ndarray) -> np.ndarray:
    return locs.ids[np.asarray(mask)]


def random_tp(
    locs: Locations,
    disposition: int,
    train_fraction: float = 0.9,
    sha: str = "",
    min_test: int = 0,
    min_val: int = 0,
) -> Split:
    """The paper's random-TP split (see the module docstring); at least ``min_test`` test and ``min_val``
    validation locations (taken from the training share) when the 10 % holds fewer."""
    rng = np.random.default_rng([disposition, 1001])
    perm = rng.permutation(len(locs))
    rest = len(locs) - int(round(train_fraction * len(locs)))
    n_val = max(rest // 2, min_val)
    n_test = max(rest - rest // 2, min_test)
    n_train = len(locs) - n_val - n_test
    if n_train < 1:
        raise ValueError(
            f"random-tp: {len(locs)} locations cannot hold {n_test} test and {n_val} validation locations "
            "and still train"
        )
    params: dict[str, Any] = {"train_fraction": train_fraction}
    if min_test or min_val:
        params.update({"min_test": min_test, "min_val": min_val})
    return Split(
        "random-tp",
        f"random-tp-d{disposition}",
        "all",
        disposition,
        params,
        locs.ids[perm[:n_train]],
        locs.ids[perm[n_train : n_train + n_val]],
        locs.ids[perm[n_train + n_val :]],
        sha,
    )


def random_tp_min_locations(min_test: int, min_val: int, min_train_share: float) -> int:
    """Smallest map that holds ``min_test`` + ``min_val`` locations and still trains on
    ``min_train_share`` of its locations."""
    return int(np.ceil((min_test + min_val) / (1.0 - min_train_share) - 1e-9))


def hole(locs: Locations, index: int, size_m: float = HOLE_SIZE_M, sha: str = "") -> Split:
    """Hole ``index`` (0..2) of :data:`HOLE_PLACES` (see the module docstring)."""
    line_frac, x_frac = HOLE_PLACES[index]
    n_lines = int(locs.line.max()) + 1
    line = int(round(line_frac * (n_lines - 1)))
    on = locs.line == line
    x_on = locs.position_m[on, 0]
    target = x_on.min() + x_frac * (x_on.max() - x_on.min())
    cx = float(x_on[np.argmin(np.abs(x_on - target))])  # centred on a stop: 51 stops on a 1 cm grid
    cy = float(np.median(locs.position_m[on, 1]))
    half = size_m / 2 + 1e-9
    inside = (np.abs(locs.position_m[:, 0] - cx) <= half) & (np.abs(locs.position_m[:, 1] - cy) < half)
    others = np.flatnonzero(~inside)
    rng = np.random.default_rng([index, 1002])
    val = rng.choice(others, size=min(int(inside.sum()), len(others) // 10 or 1), replace=False)
    train = np.setdiff1d(others, val)
    return Split(
        "holes",
        f"hole-{index}",
        f"hole-{index}",
        0,
        {"center_m": [cx, cy], "size_m": size_m, "line": line},
        locs.ids[train],
        locs.ids[val],
        _ids(locs, inside),
        sha,
    )


def grid_step_m(locs: Locations) -> float:
    """The survey's step along the lines: the median gap between neighbouring stops of a line, metres."""
    gaps = []
    for ln in np.unique(locs.line):
        x = np.sort(locs.position_m[locs.line == ln, 0])
        if x.size > 1:
            gaps.append(np.diff(x))
    if not gaps:
        raise ValueError("cannot tell the grid step: no line has two locations")
    return float(np.median(np.concatenate(gaps)))


def spacing_dispositions(spacing_m: float, step_m: float) -> int:
    """How many dispositions the spacing has: ``min(3, s)`` for s = spacing in grid steps."""
    return min(3, max(1, int(round(spacing_m / step_m))))


def spacing(
    locs: Locations, spacing_m: float, disposition: int, step_m: float | None = None, sha: str = ""
) -> Split:
    """RPs every ``spacing_m`` along each line, TPs in between (see the module docstring)."""
    step = grid_step_m(locs) if step_m is None else step_m
    s = int(round(spacing_m / step))
    if s < 2:
        raise ValueError(f"spacing {spacing_m} m is under two grid steps of {step} m: no TP in between")
    offset = disposition * max(1, s // 3)
    rp = np.zeros(len(locs), dtype=bool)
    for ln in np.unique(locs.line):
        on = np.flatnonzero(locs.line == ln)
        x = locs.position_m[on, 0]
        k = np.round((x - x.min()) / step).astype(np.int64)
        rp[on] = (k - offset) % s == 0
    tp = np.flatnonzero(~rp)
    rng = np.random.default_rng([int(round(spacing_m * 1e4)), disposition, 1003])
    tp = rng.permutation(tp)
    n_val = len(tp) // 2
    return Split(
        "spacing",
        f"spacing-{spacing_m:g}m-d{disposition}",
        f"{spacing_m:g}",
        disposition,
        {"spacing_m": spacing_m, "step_m": step, "offset_steps": offset},
        _ids(locs, rp),
        locs.ids[tp[:n_val]],
        locs.ids[tp[n_val:]],
        sha,
    )


def line_out(locs: Locations, line: int, sha: str = "") -> Split:
    """Leave line ``line`` out for test, its neighbour for validation (see the module docstring)."""
    n_lines = int(locs.line.max()) + 1
    if n_lines < 3:
        raise ValueError(f"leave-one-line-out needs at least 3 lines, the map has {n_lines}")
    val_line = line + 1 if line + 1 < n_lines else line - 1
    test = locs.line == line
    val = locs.line == val_line
    return Split(
        "line-out",
        f"line-out-{line}",
        f"line-{line}",
        0,
        {"line": line, "val_line": val_line},
        _ids(locs, ~test & ~val),
        _ids(locs, val),
        _ids(locs, test),
        sha,
    )


def buffer_test_set(locs: Locations, disposition: int, n_blocks: int = 3, block_m: float = 0.2) -> np.ndarray:
    """Indices (into ``locs``) of the buffer experiment's test set for a disposition."""
    rng = np.random.default_rng([disposition, 1004])
    lines = np.unique(locs.line)
    chosen = rng.choice(lines, size=min(n_blocks, len(lines)), replace=False)
    test = []
    for ln in chosen:
        on = np.flatnonzero(locs.line == ln)
        x = locs.position_m[on, 0]
        x0 = rng.uniform(x.min(), max(x.min(), x.max() - block_m))
        test.append(on[(x >= x0) & (x <= x0 + block_m + 1e-9)])
    return np.concatenate(test)


def buffer(
    locs: Locations, buffer_m: float, disposition: int, n_blocks: int = 3, block_m: float = 0.2, sha: str = ""
) -> Split:
    """Test blocks with every location within ``buffer_m`` of them removed (see the module docstring)."""
    from scipy.spatial import cKDTree

    test = buffer_test_set(locs, disposition, n_blocks, block_m)
    tree = cKDTree(locs.position_m[test])
    d, _ = tree.query(locs.position_m, k=1)
    is_test = np.zeros(len(locs), dtype=bool)
    is_test[test] = True
    keep = np.flatnonzero(~is_test & (d > buffer_m + 1e-9))
    rng = np.random.default_rng([disposition, int(round(buffer_m * 1e4)), 1005])
    n_val = min(len(test), len(keep) // 10 or 1)
    val = rng.choice(keep, size=n_val, replace=False) if len(keep) > 1 else keep[:0]
    train = np.setdiff1d(keep, val)
    return Split(
        "buffer",
        f"buffer-{buffer_m:g}m-d{disposition}",
        f"{buffer_m:g}",
        disposition,
        {
            "buffer_m": buffer_m,
            "n_blocks": n_blocks,
            "block_m": block_m,
            "removed": int(len(locs) - len(test) - len(keep)),
        },
        locs.ids[train],
        locs.ids[val],
        locs.ids[test],
        sha,
    )


# ------------------------------------------------------------------------------------------ the seam

#: the paper's learning rates per split (docs/reference.md §1.4); line-out and buffer take random TP's
RANDOM_TP_LR = SPLIT_DEFAULT_LR
HOLE_LRS = (1e-3, 1e-5, 1e-2)
SPACING_LRS = {0.02: 1e-2, 0.05: 1e-2, 0.10: 1e-4, 0.50: 1e-4, 1.00: 1e-4, 2.00: 1e-4}
#: random TP at smoke / medium scale trains on at least this share of the map after its test and
#: validation locations (:func:`random_tp_min_locations`)
MIN_TRAIN_SHARE = 0.6


def _distance_cm(name: str, arg: str | None, *, positive: bool) -> float | None:
    if arg is None:
        return None
    try:
        cm = float(arg)
    except ValueError:
        raise ValueError(f"{name} needs a distance in cm, e.g. {name}:50 (got {arg!r})") from None
    if not math.isfinite(cm) or cm < 0 or (positive and cm == 0):
        raise ValueError(f"{name}:{arg}: the distance must be {'positive' if positive else '>= 0'}")
    return cm


class RandomTP(SplitProtocol):
    """The paper's random test points: 5 % test, 5 % validation (the scale's minimum counts), the scale's
    dispositions."""

    name = "random-tp"

    def splits(self, locs: Locations, scale: Any, sha: str = "") -> list[Split]:
        if scale.min_test_locations or scale.min_val_locations:
            need = random_tp_min_locations(scale.min_test_locations, scale.min_val_locations, MIN_TRAIN_SHARE)
            if len(locs) < need:
                from opencsi.errors import OpenCSIError

                raise OpenCSIError(
                    f"map too small for random-tp at --scale {scale.name}: it has {len(locs)} locations, "
                    f"the scale needs {need} ({scale.min_test_locations} test + {scale.min_val_locations} "
                    f"validation, and {MIN_TRAIN_SHARE:.0%} of the map left to train on): "
                    f"{need - len(locs)} short. Survey more stops (longer lines, more lines or a finer "
                    "step), or run --scale paper (5 % test)"
                )
        return [
            random_tp(locs, d, sha=sha, min_test=scale.min_test_locations, min_val=scale.min_val_locations)
            for d in range(scale.dispositions)
        ]


class Holes(SplitProtocol):
    """The paper's three 50 x 50 cm holes (:data:`HOLE_PLACES`), each with the paper's lr."""

    name = "holes"

    def splits(self, locs: Locations, scale: Any, sha: str = "") -> list[Split]:
        return [hole(locs, i, sha=sha) for i in range(len(HOLE_PLACES))]

    def lr(self, split: Split) -> float:
        return HOLE_LRS[int(split.group.rpartition("-")[2])]


class _ByDistance(SplitProtocol):
    """A protocol whose ``NAME:CM`` runs one distance (``distances_m``); no value: the scale's."""

    takes_arg = "a distance in cm"
    #: whether 0 cm is refused
    positive: ClassVar[bool] = True

    def __init__(self, arg: str | None = None) -> None:
        cm = _distance_cm(self.name, arg, positive=self.positive)
        self.arg = None if cm is None else f"{cm:g}"
        self.distances_m = None if cm is None else (cm / 100.0,)


class Spacing(_ByDistance):
    """Reference points every ``CM`` centimetres (``spacing:CM``; no value: the scale's spacings), the
    scale's dispositions and the paper's lr per spacing; a spacing the map cannot hold is skipped."""

    name = "spacing"

    def splits(self, locs: Locations, scale: Any, sha: str = "") -> list[Split]:
        step = grid_step_m(locs)
        line_len = min(np.ptp(locs.position_m[locs.line == ln, 0]) for ln in np.unique(locs.line))
        out: list[Split] = []
        for sp in self.distances_m or scale.spacings_m:
            if sp > line_len + 1e-9 or sp < 2 * step - 1e-9:
                log.warning(
                    "spacing %.2f m skipped: needs a grid step <= %.3f m and lines >= %.2f m "
                    "(map: step %.3f m, shortest line %.2f m)",
                    sp,
                    sp / 2,
                    sp,
                    step,
                    line_len,
                )
                continue
            n_disp = min(scale.spacing_dispositions, spacing_dispositions(sp, step))
            out += [spacing(locs, sp, d, step, sha=sha) for d in range(n_disp)]
        return out

    def lr(self, split: Split) -> float:
        return SPACING_LRS.get(round(float(split.params["spacing_m"]), 2), 1e-4)

    def seeds(self, scale: Any) -> int:
        return int(scale.spacing_seeds or scale.seeds)


class LineOut(SplitProtocol):
    """One whole line held out (the scale's count of lines, spread over the map); a map of fewer than
    three lines is skipped."""

    name = "line-out"

    def splits(self, locs: Locations, scale: Any, sha: str = "") -> list[Split]:
        n_lines = int(locs.line.max()) + 1
        if n_lines < 3:
            log.warning("line-out skipped: it needs at least 3 lines, the map has %d", n_lines)
            return []
        lines = list(range(n_lines))
        if scale.n_lines_out is not None and scale.n_lines_out < n_lines:
            lines = sorted({int(round(v)) for v in np.linspace(1, n_lines - 2, scale.n_lines_out)})
        return [line_out(locs, ln, sha=sha) for ln in lines]


class Buffer(_ByDistance):
    """Training locations within ``CM`` centimetres of a test location removed (``buffer:CM``; no value:
    the scale's buffers), the scale's dispositions; a buffer that leaves under 20 % of the map to train on
    is skipped."""

    name = "buffer"
    positive = False

    def splits(self, locs: Locations, scale: Any, sha: str = "") -> list[Split]:
        out: list[Split] = []
        for d in range(scale.dispositions):
            for b in self.distances_m or scale.buffers_m:
                sp = buffer(locs, b, d, sha=sha)
                if len(sp.train) < 0.2 * len(locs):
                    log.warning(
                        "buffer %.2f m skipped: it leaves %d of %d locations to train on",
                        b,
                        len(sp.train),
                        len(locs),
                    )
                    continue
                out.append(sp)
        return out
