"""The one statistics layer under every ranking, verdict and pass count: resampling units, paired block
bootstrap intervals, Wilcoxon signed-rank tests, Holm's step-down correction and partial-order ranks.

Pure numpy and scipy; it imports nothing of the project but :mod:`opencsi.errors`, so the experiments,
the benchmark, ``benchmark compare`` and the follower workbench all rest on the same code.

**Units of independence.** Errors are measured per test location, but neighbouring locations are not
independent draws: a prediction that lands on the wrong line is wrong for the whole line. Every statistic
resamples whole *units* (a cluster, or block, bootstrap: Künsch 1989, Ann. Statist. 17; spatial blocks as
in Roberts et al. 2017, Ecography 40), chosen by the split kind (:func:`units_for`):

==============  ===========================================================================================
``line-out``    the held-out line (one split holds out one line: one unit)
``holes``       the hole (one split, one unit)
``random-tp``   a :data:`TILE_M` x :data:`TILE_M` spatial tile (anchored at the map's origin) of one split
``spacing``     the same tiles
``buffer``      a test block: the test locations of one line of one split (the blocks lie on distinct lines)
``tile``        the tiles, for a split kind this table does not know (a plug-in split protocol)
==============  ===========================================================================================

Units are nested in *strata* (a disposition, or a noise seed): the bootstrap resamples units within each
stratum (a stratified cluster bootstrap), so the strata keep their weight. A design with fewer than
:data:`MIN_UNITS` units ranks nothing: it says "too few independent units to rank".

**Intervals.** Percentile bootstrap (:func:`scipy.stats.bootstrap`, each stratum one sample of unit
indices) of the median over the pooled locations of the resampled units. For a pair of methods both are
resampled together (the same units), so the interval is of the paired difference ``median(A) -
median(B)``.

**Tests.** Wilcoxon's signed-rank test (:func:`scipy.stats.wilcoxon`, exact for small samples) on the
per-unit mean differences: one number per independent unit. With ``n`` units the smallest two-sided p the
exact test can give is ``2 / 2**n``; :data:`MIN_UNITS` = 6 is the fewest units for which it can reach
0.05 at all. Over the pairs of a cell, p-values are corrected by Holm's step-down procedure (Holm 1979,
Scand. J. Statist. 6), which controls the family-wise error rate without assuming independence.

**Ranks.** A pair is *resolved* when its Holm-adjusted p is below :data:`ALPHA` and the paired interval
lies on the same side of zero. A method's rank is one plus the number of methods that beat it in a
resolved pair: a partial order, in which methods that no other method separates share a rank.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from opencsi.errors import OpenCSIError

#: side of the square spatial tiles that are the units of random-TP and spacing splits, metres (the size
#: of the paper's holes, docs/reference.md §1.4: a region a network must extrapolate over)
TILE_M = 0.5
#: fewest units a cell needs to rank: with n units the exact two-sided Wilcoxon signed-rank p is at
#: least 2 / 2**n, which is 0.031 for n = 6 and 0.0625 for n = 5 (no resolution at 5 % is possible below 6)
MIN_UNITS = 6
#: family-wise error rate of the Holm-corrected pairs of a cell
ALPHA = 0.05
#: bootstrap resamples per interval
N_BOOT = 2000
#: two-sided level of every interval
LEVEL = 0.95

_TILE = (
    f"{100 * TILE_M:g} cm x {100 * TILE_M:g} cm tile",
    f"{100 * TILE_M:g} cm x {100 * TILE_M:g} cm tiles",
)
UNIT_NAMES = {
    "line-out": ("held-out line", "held-out lines"),
    "holes": ("hole", "holes"),
    "random-tp": _TILE,
    "spacing": _TILE,
    "tile": _TILE,
    "buffer": ("test block", "test blocks"),
    "location": ("test location", "test locations"),
    "seed": ("noise seed", "noise seeds"),
}


class StatsError(OpenCSIError, ValueError):
    """Arrays that do not fit together (lengths, an unknown split kind)."""


def unit_name(kind: str, n: int = 2) -> str:
    """What a unit of ``kind`` is called (``"held-out line"``; the plural unless ``n == 1``)."""
    one, many = UNIT_NAMES.get(kind, ("unit", "units"))
    return one if n == 1 else many


def units_for(kind: str, positions_m: np.ndarray, split: Sequence[str]) -> np.ndarray:
    """The resampling unit of each test location (see the module docstring).

    Args:
        kind: the split kind: ``line-out``, ``holes``, ``random-tp``, ``spacing``, ``buffer`` (or
            ``location``: every location its own unit, the independent-locations assumption).
        positions_m: float ``[L, 2]`` true test positions, metres.
        split: ``[L]`` the name of the split each location was tested in.
    Returns:
        ``[L]`` str unit labels (equal labels: one unit).
    """
    pos = np.asarray(positions_m, dtype=np.float64).reshape(-1, 2)
    sp = np.asarray(split, dtype=str)
    if len(sp) != len(pos):
        raise StatsError(f"units_for: {len(pos)} positions but {len(sp)} split names")
    if kind in ("line-out", "holes"):
        return sp.copy()
    if kind in ("random-tp", "spacing", "tile"):
        tile = np.floor(pos / TILE_M + 1e-9).astype(np.int64)
        return np.array([f"{s}/tile{tx},{ty}" for s, (tx, ty) in zip(sp, tile, strict=True)], dtype=str)
    if kind == "buffer":
        return np.array([f"{s}/line@{y:.3f}" for s, y in zip(sp, pos[:, 1], strict=True)], dtype=str)
    if kind == "location":
        return np.array([f"{s}/{i}" for i, s in enumerate(sp)], dtype=str)
    raise StatsError(f"units_for: unknown split kind {kind!r}; known: {', '.join(UNIT_NAMES)}")


@dataclass(frozen=True)
class Design:
    """Which unit and stratum each of ``L`` aligned observations belongs to.

    Attributes:
        unit: int ``[L]`` index of the observation's unit (0..n_units-1; a unit lies in one stratum).
        stratum_of_unit: int ``[n_units]`` the stratum of each unit.
        kind: what a unit is (a key of :data:`UNIT_NAMES`).
    """

    unit: np.ndarray
    stratum_of_unit: np.ndarray
    kind: str = "location"

    @property
    def n_units(self) -> int:
        return int(len(self.stratum_of_unit))

    @property
    def n_strata(self) -> int:
        return int(len(np.unique(self.stratum_of_unit)))

    @property
    def enough(self) -> bool:
        """At least :data:`MIN_UNITS` units: the cell may rank."""
        return self.n_units >= MIN_UNITS

    def describe(self) -> str:
        """``"6 50 cm x 50 cm tiles in 1 stratum"``."""
        s = self.n_strata
        return f"{self.n_units} {unit_name(self.kind, self.n_units)} in {s} stratum" + ("" if s == 1 else "s")

    def too_few(self) -> str | None:
        """The message of a design that cannot rank, or None."""
        if self.enough:
            return None
        return (
            f"too few independent units to rank: {self.describe()}, at least {MIN_UNITS} needed "
            f"(with fewer, no paired test can reach p < {ALPHA})"
        )

    def subset(self, keep: np.ndarray) -> Design:
        """The design of the observations ``keep`` (a boolean mask or indices), units renumbered."""
        u = self.unit[keep]
        used, inv = np.unique(u, return_inverse=True)
        return Design(inv.astype(np.int64), self.stratum_of_unit[used], self.kind)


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
    return Design(inv.ravel().astype(np.int64), s_code[first].astype(np.int64), kind)


# ------------------------------------------------------------------------------------------ bootstrap


def _weighted_median(err_sorted: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Median of ``err_sorted`` (ascending, ``[L]``) repeated ``w[b, l]`` times, for each row ``b``: the
    median of the pooled locations of one bootstrap resample (the mean of the two middle values)."""
    cum = np.cumsum(w, axis=1)
    n = cum[:, -1]
    lo = (cum > ((n - 1) // 2)[:, None]).argmax(axis=1)
    hi = (cum > (n // 2)[:, None]).argmax(axis=1)
    return 0.5 * (err_sorted[lo] + err_sorted[hi])


def _bootstrap(
    statistic,
    d: Design,
    seed: int | np.random.Generator,
    n_boot: int,
    level: float,
) -> tuple[float, float]:
    """Percentile interval of ``statistic(counts)`` (``counts``: ``[B, n_units]`` how often each unit was
    drawn) under the stratified cluster bootstrap, by :func:`scipy.stats.bootstrap` with one sample of unit
    indices per stratum of two or more units (a stratum of one unit is drawn once in every resample, as a
    stratified bootstrap would)."""
    # SciPy (heavy): loaded by the first interval or test, not by import opencsi
    from scipy.stats import bootstrap

    nu = d.n_units
    if nu == 0:
        return (float("nan"), float("nan"))
    strata = [np.flatnonzero(d.stratum_of_unit == s) for s in np.unique(d.stratum_of_unit)]
    fixed = np.zeros(nu, dtype=np.int64)
    samples = []
    for members in strata:
        if len(members) == 1:
            fixed[members] = 1
        else:
            samples.append(members)
    if not samples:  # every unit alone in its stratum: nothing varies
        v = float(statistic(fixed[None])[0])
        return (v, v)

    def stat(*idx: np.ndarray, axis: int = -1) -> np.ndarray:
        lead = idx[0].shape[:-1]
        flat = [np.asarray(i).reshape(-1, i.shape[-1]) for i in idx]
        b = flat[0].shape[0]
        counts = np.tile(fixed, (b, 1))
        offset = (nu * np.arange(b))[:, None]
        for i in flat:
            counts += np.bincount((i + offset).ravel(), minlength=b * nu).reshape(b, nu)
        return statistic(counts).reshape(lead)

    res = bootstrap(
        tuple(samples),
        stat,
        n_resamples=n_boot,
        vectorized=True,
        paired=False,
        method="percentile",
        confidence_level=level,
        random_state=seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed),
        batch=200,
    )
    lo, hi = res.confidence_interval
    return (float(lo), float(hi))


def _aligned(*arrays: np.ndarray, d: Design) -> list[np.ndarray]:
    out = [np.asarray(a, dtype=np.float64).ravel() for a in arrays]
    for a in out:
        if len(a) != len(d.unit):
            raise StatsError(f"{len(a)} errors but the design has {len(d.unit)} observations")
    return out


def median_ci(
    errors_m: np.ndarray,
    d: Design,
    seed: int | np.random.Generator = 0,
    n_boot: int = N_BOOT,
    level: float = LEVEL,
) -> tuple[float, float]:
    """Interval of the median of ``errors_m`` over the design's units (see the module docstring)."""
    (e,) = _aligned(errors_m, d=d)
    if e.size == 0:
        return (float("nan"), float("nan"))
    order = np.argsort(e, kind="stable")
    es, us = e[order], d.unit[order]
    return _bootstrap(lambda c: _weighted_median(es, np.take(c, us, axis=1)), d, seed, n_boot, level)


def unit_means(values: np.ndarray, d: Design) -> np.ndarray:
    """``[n_units]`` the mean of ``values`` over each unit's observations."""
    (v,) = _aligned(values, d=d)
    n = np.bincount(d.unit, minlength=d.n_units)
    return np.bincount(d.unit, weights=v, minlength=d.n_units) / np.maximum(n, 1)


def wilcoxon_p(diffs: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of per-unit differences (1.0 when all are zero, NaN when empty)."""
    # SciPy (heavy): loaded by the first interval or test, not by import opencsi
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
    level: float = LEVEL,
) -> dict[str, Any]:
    """A against B on the same observations (aligned arrays): ``diff_median_m`` = median(A) - median(B)
    with its paired block bootstrap interval ``ci_low_m`` / ``ci_high_m``, ``wilcoxon_p`` on the per-unit
    mean differences, ``median_unit_diff_m``, ``frac_units_a_better``, ``n_units``, ``n`` (observations).
    Negative: A is better."""
    a, b = _aligned(err_a_m, err_b_m, d=d)
    nan = float("nan")
    if a.size == 0:
        return {
            "diff_median_m": nan,
            "ci_low_m": nan,
            "ci_high_m": nan,
            "wilcoxon_p": nan,
            "median_unit_diff_m": nan,
            "frac_units_a_better": nan,
            "n_units": 0,
            "n": 0,
        }
    oa, ob = np.argsort(a, kind="stable"), np.argsort(b, kind="stable")
    sa, sb, ua, ub = a[oa], b[ob], d.unit[oa], d.unit[ob]
    lo, hi = _bootstrap(
        lambda c: _weighted_median(sa, np.take(c, ua, axis=1)) - _weighted_median(sb, np.take(c, ub, axis=1)),
        d,
        seed,
        n_boot,
        level,
    )
    du = unit_means(a - b, d)
    return {
        "diff_median_m": float(np.median(a) - np.median(b)),
        "ci_low_m": lo,
        "ci_high_m": hi,
        "wilcoxon_p": wilcoxon_p(du),
        "median_unit_diff_m": float(np.median(du)),
        "frac_units_a_better": float(np.mean(du < 0)),
        "n_units": d.n_units,
        "n": int(a.size),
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


# ------------------------------------------------------------------------------------------ a cell


def compare_all(
    errors: Mapping[str, np.ndarray],
    d: Design,
    seed: int = 0,
    n_boot: int = N_BOOT,
    alpha: float = ALPHA,
) -> dict[str, Any]:
    """Every pair of the methods in ``errors`` (aligned arrays on the design's observations), paired and
    Holm-corrected together, and the partial-order ranks.

    Returns ``{"pairs": [{"a", "b", ...:func:`paired`..., "p_holm", "resolved", "better"}], "ranks":
    {method: rank or None}, "rankable": bool, "too_few": message or None}``. With fewer than
    :data:`MIN_UNITS` units nothing is resolved and every rank is None.
    """
    names = list(errors)
    rng = np.random.default_rng(seed)
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            c = paired(errors[a], errors[b], d, rng, n_boot)
            pairs.append({"a": a, "b": b, **c})
    adj = holm([p["wilcoxon_p"] for p in pairs])
    too_few = d.too_few()
    for p, q in zip(pairs, adj, strict=True):
        p["p_holm"] = float(q)
        side = np.sign(p["diff_median_m"])
        agree = side != 0 and side == np.sign(p["median_unit_diff_m"])
        excl = p["ci_high_m"] < 0 or p["ci_low_m"] > 0
        p["resolved"] = bool(too_few is None and q < alpha and excl and agree)
        p["better"] = (p["a"] if side < 0 else p["b"]) if p["resolved"] else None
    return {
        "pairs": pairs,
        "ranks": partial_ranks(names, pairs) if too_few is None else dict.fromkeys(names),
        "rankable": too_few is None,
        "too_few": too_few,
    }


def partial_ranks(names: Sequence[str], pairs: Sequence[Mapping[str, Any]]) -> dict[str, int]:
    """``1 +`` the number of methods that beat each one in a resolved pair (``pair["better"]``)."""
    beaten = dict.fromkeys(names, 0)
    for p in pairs:
        if p.get("resolved") and p.get("better"):
            loser = p["b"] if p["better"] == p["a"] else p["a"]
            beaten[loser] += 1
    return {m: 1 + beaten[m] for m in names}


def pass_count(passed: Sequence[bool], required_share: float = 1.0) -> dict[str, Any]:
    """A pass over noise seeds (the units of a follower's floor): ``{"passed": n, "runs": N, "pass": bool}``
    where ``pass`` holds when at least ``required_share`` of the seeds passed (1.0: every seed)."""
    x = np.asarray(passed, dtype=bool)
    n = int(x.sum())
    return {"passed": n, "runs": int(x.size), "pass": bool(x.size and n >= required_share * x.size - 1e-9)}
