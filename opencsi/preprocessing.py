"""The paper's preprocessing (REFERENCE.md §1, "Data processing"), vectorized over batches of measurements.

Steps, in order, each a function ``step(batch, cfg) -> batch`` over a :class:`Batch` of ``n`` measurements
(amplitude and phase ``[n, 4, S]``), each switchable and configurable in :class:`PipelineConfig`:

1. ``every_third``     keep every 3rd subcarrier (1200 -> 400; the rest are interpolated by the UE).
2. ``repair``          repair corrupted subcarriers (NaN/inf, negative amplitude) by interpolation along
                       the subcarriers; a measurement with more than ``repair_max_fraction`` of a port's
                       subcarriers corrupted is dropped.
3. ``drop_reduced``    drop measurements where only a few subcarriers are valid (the "80 of 1200" mode:
                       a subcarrier is valid when its port-0 amplitude is above ``valid_rel`` x the
                       measurement's largest); fewer than ``min_valid_fraction`` valid -> dropped.
4. ``unwrap``          unwrap the phase along the subcarriers.
5. ``linear_fit``      fit a line to port 0's phase and subtract it from all four ports.
6. ``drop_jumps``      drop measurements with a phase jump > ``max_jump_rad`` (2 rad) between adjacent
                       subcarriers on any port.
7. ``moving_average``  moving average over ``ma_window`` (11) subcarriers of amplitude and phase ('valid'
                       part only: 400 -> 390 points).
8. ``subsample``       keep every ``keep_every`` (10th) point -> 39 per port.

The output is ``features [N, 2, 39, 4]`` (channel 0 amplitude, 1 phase) with positions and ids, and a
:class:`DropReport` of what each step dropped. Data already at 39 points (the published release) skips the
steps that do not apply (every one except ``repair``) and says so in the report.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

N_PORTS = 4
OUT_POINTS = 39
TWO_PI = np.float32(2 * np.pi)

STEP_NAMES: tuple[str, ...] = (
    "every_third",
    "repair",
    "drop_reduced",
    "unwrap",
    "linear_fit",
    "drop_jumps",
    "moving_average",
    "subsample",
)


@dataclasses.dataclass(frozen=True)
class PipelineConfig:
    """Which steps run and their parameters (defaults: the paper's values, REFERENCE.md §1).

    Attributes:
        steps: names of the steps to run, a subset of :data:`STEP_NAMES` (always run in that order).
        third_offset: first subcarrier kept by ``every_third`` (0, 1 or 2).
        repair_max_fraction: most corrupted fraction of a port's subcarriers that is repaired (paper:
            "<1 % of their subcarriers"; 5 % leaves room for torn records the reader left flagged).
        valid_rel: a subcarrier is valid when its port-0 amplitude exceeds this fraction of the
            measurement's largest port-0 amplitude (0.1 = -20 dB).
        min_valid_fraction: measurements with fewer valid subcarriers than this fraction are dropped
            (the reduced mode has 80/1200 = 6.7 %).
        max_jump_rad: paper: 2 rad.
        ma_window: paper: 11.
        keep_every: paper: 10.
        align_ports: not in the paper. Unwrapping starts each port at its own first subcarrier's raw
            phase, so after the port-0 line is removed a port's offset from port 0 is known only modulo
            2 pi and jumps by 2 pi between snapshots; this shifts each port by the multiple of 2 pi that
            brings its mean phase nearest to 0. Off by default (the paper's pipeline).
    """

    steps: tuple[str, ...] = STEP_NAMES
    third_offset: int = 0
    repair_max_fraction: float = 0.05
    valid_rel: float = 0.1
    min_valid_fraction: float = 0.5
    max_jump_rad: float = 2.0
    ma_window: int = 11
    keep_every: int = 10
    align_ports: bool = False

    def __post_init__(self) -> None:
        unknown = [s for s in self.steps if s not in STEP_NAMES]
        if unknown:
            raise ValueError(f"unknown preprocessing step(s) {unknown}; known: {list(STEP_NAMES)}")
        if self.third_offset not in (0, 1, 2):
            raise ValueError(f"third_offset must be 0, 1 or 2, got {self.third_offset}")
        for name in ("repair_max_fraction", "valid_rel", "min_valid_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
        if self.max_jump_rad <= 0 or self.ma_window < 1 or self.keep_every < 1:
            raise ValueError("max_jump_rad must be > 0, ma_window and keep_every >= 1")

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["steps"] = list(self.steps)
        return d


#: the paper's configuration
PAPER = PipelineConfig()
#: measurements per batch inside a chunk read from disk: small enough for the passes to stay in cache
BATCH_ROWS = 512


@dataclasses.dataclass
class Batch:
    """Measurements moving through the pipeline.

    Attributes:
        amplitude: float32 ``[n, 4, S]`` linear.
        phase: float32 ``[n, 4, S]`` rad.
        rows: int64 ``[n]`` row of each measurement in the input batch (drops remove rows).
        k: float64 ``[S]`` position of each point on the input's subcarrier axis (for the line fit and
            the plots; every_third, moving_average and subsample move it).
        line: float64 ``[n, 2]`` (intercept, slope per unit of ``k``) of port 0's phase once fitted.
        dropped: step name -> number of measurements that step dropped from this batch.
        skipped: step name -> why it did not apply to this batch.
        owned: whether the arrays are the batch's own; a step that writes in place calls :meth:`own`
            first, so a caller's arrays are copied only when something would write into them.
    """

    amplitude: np.ndarray
    phase: np.ndarray
    rows: np.ndarray
    k: np.ndarray
    line: np.ndarray | None = None
    dropped: dict[str, int] = dataclasses.field(default_factory=dict)
    skipped: dict[str, str] = dataclasses.field(default_factory=dict)
    owned: bool = True

    def own(self) -> Batch:
        """Copy the arrays unless they are already the batch's own (before writing in place)."""
        if not self.owned:
            self.amplitude, self.phase, self.owned = self.amplitude.copy(), self.phase.copy(), True
        return self

    def __len__(self) -> int:
        return int(self.amplitude.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.amplitude.shape[2])

    def keep(self, mask: np.ndarray, step: str) -> Batch:
        """Keep the measurements where ``mask``; count the rest as dropped by ``step``."""
        n_drop = int(mask.shape[0] - np.count_nonzero(mask))
        self.dropped[step] = self.dropped.get(step, 0) + n_drop
        if n_drop:
            self.amplitude = self.amplitude[mask]
            self.phase = self.phase[mask]
            self.owned = True  # boolean indexing copies
            self.rows = self.rows[mask]
            if self.line is not None:
                self.line = self.line[mask]
        return self


# ---------------------------------------------------------------------------------------------- steps
def every_third(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 1: 1200 -> 400 subcarriers (every 3rd from ``third_offset``). Skipped unless S = 1200."""
    if b.n_points != 1200:
        b.skipped["every_third"] = f"{b.n_points} subcarriers, not 1200"
        return b
    sl = slice(cfg.third_offset, None, 3)
    b.amplitude = np.ascontiguousarray(b.amplitude[:, :, sl])
    b.phase = np.ascontiguousarray(b.phase[:, :, sl])
    b.k = b.k[sl]
    b.dropped.setdefault("every_third", 0)
    return b


def _interp_rows(v: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``v [m, S]`` over ``bad`` points (nearest value beyond the ends)."""
    from opencsi.formats.srsfiles import interpolate_bad

    return interpolate_bad(v, bad)


def repair(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 2: interpolate corrupted subcarriers (NaN/inf anywhere, or negative amplitude).

    Amplitude is interpolated linearly; phase through the complex value (so a +-pi wrap between the
    neighbours is bridged correctly). Measurements with more than ``repair_max_fraction`` of a port's
    subcarriers corrupted are dropped.
    """
    b.dropped.setdefault("repair", 0)
    if len(b) == 0:
        return b
    # quick test on the whole batch: the sums are finite and the least amplitude is >= 0 unless some
    # value is corrupted; only then look row by row
    with np.errstate(invalid="ignore", over="ignore"):
        if np.isfinite(b.amplitude.sum()) and np.isfinite(b.phase.sum()) and b.amplitude.min() >= 0:
            return b
        suspect = ~np.isfinite(b.amplitude.sum(axis=2) + b.phase.sum(axis=2)).all(axis=1)
        suspect |= ~(b.amplitude.min(axis=2) >= 0).all(axis=1)
    idx = np.flatnonzero(suspect)
    if idx.shape[0] == 0:
        return b
    a, p = b.amplitude[idx], b.phase[idx]
    bad = ~np.isfinite(a) | ~np.isfinite(p) | (a < 0)
    frac = bad.sum(axis=2).max(axis=1) / b.n_points
    ok = frac <= cfg.repair_max_fraction
    fix = idx[ok]
    if fix.shape[0]:
        bb = bad[ok]
        a_f = _interp_rows(np.where(bb, 0, a[ok]), bb)
        c = np.exp(1j * np.where(bb, 0, p[ok]).astype(np.float64))
        p_f = np.angle(_interp_rows(c, bb)).astype(np.float32)
        b.own()
        b.amplitude[fix] = np.where(bb, a_f, a[ok])
        b.phase[fix] = np.where(bb, p_f, p[ok])
    keep = np.ones(len(b), dtype=bool)
    keep[idx[~ok]] = False
    return b.keep(keep, "repair")


def drop_reduced(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 3: drop measurements whose port 0 has fewer than ``min_valid_fraction`` valid subcarriers."""
    if b.n_points <= OUT_POINTS:
        b.skipped["drop_reduced"] = f"already {b.n_points} points (preprocessed)"
        return b
    a0 = b.amplitude[:, 0, :]
    thr = a0.max(axis=1, keepdims=True) * np.float32(cfg.valid_rel)
    frac = np.count_nonzero(a0 > thr, axis=1) / b.n_points
    return b.keep(frac >= cfg.min_valid_fraction, "drop_reduced")


def unwrap(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 4: unwrap the phase along the subcarriers (adjacent steps brought into [-pi, pi])."""
    if b.n_points <= OUT_POINTS:
        b.skipped["unwrap"] = f"already {b.n_points} points (preprocessed)"
        return b
    b.dropped.setdefault("unwrap", 0)
    p = b.own().phase
    d = np.diff(p, axis=2)
    turns = np.rint(d * np.float32(1 / (2 * np.pi)))
    if turns.any():
        corr = np.cumsum(turns, axis=2)
        corr *= -TWO_PI
        p[:, :, 1:] += corr
    return b


def linear_fit(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 5: least-squares line through port 0's phase over ``k``, subtracted from all four ports."""
    if b.n_points <= OUT_POINTS:
        b.skipped["linear_fit"] = f"already {b.n_points} points (preprocessed)"
        return b
    b.dropped.setdefault("linear_fit", 0)
    k = b.k
    kc = (k - k.mean()).astype(np.float32)
    p0 = b.phase[:, 0, :]
    mean = p0.mean(axis=1, dtype=np.float64)
    slope = (p0 @ kc).astype(np.float64) / float(kc @ kc)
    intercept = mean - slope * float(k.mean())
    b.line = np.stack([intercept, slope], axis=1)
    line = (intercept[:, None] + slope[:, None] * k[None, :]).astype(np.float32)  # [n, S]
    b.own().phase -= line[:, None, :]
    if cfg.align_ports:
        m = b.phase.mean(axis=2, dtype=np.float64)
        b.phase -= (2 * np.pi * np.rint(m / (2 * np.pi))).astype(np.float32)[:, :, None]
    return b


def drop_jumps(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 6: drop measurements with |phase step| > ``max_jump_rad`` between adjacent subcarriers."""
    if b.n_points <= OUT_POINTS:
        b.skipped["drop_jumps"] = f"already {b.n_points} points (preprocessed)"
        return b
    d = np.abs(np.diff(b.phase, axis=2))
    jump = d.max(axis=(1, 2)) > cfg.max_jump_rad
    return b.keep(~jump, "drop_jumps")


def moving_average(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 7: mean over ``ma_window`` adjacent points ('valid' part: S -> S - window + 1)."""
    if b.n_points <= OUT_POINTS:
        b.skipped["moving_average"] = f"already {b.n_points} points (preprocessed)"
        return b
    w = cfg.ma_window
    if b.n_points < w:
        raise ValueError(f"moving_average needs at least {w} points, got {b.n_points}")
    b.dropped.setdefault("moving_average", 0)

    def ma(x: np.ndarray) -> np.ndarray:
        c = np.cumsum(x, axis=2, dtype=np.float64)
        out = c[:, :, w - 1 :].copy()
        out[:, :, 1:] -= c[:, :, :-w]
        return (out / w).astype(np.float32)

    b.amplitude, b.phase = ma(b.amplitude), ma(b.phase)
    b.k = np.convolve(b.k, np.ones(w) / w, mode="valid")
    return b


def subsample(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 8: keep every ``keep_every`` point (390 -> 39)."""
    if b.n_points <= OUT_POINTS:
        b.skipped["subsample"] = f"already {b.n_points} points (preprocessed)"
        return b
    b.dropped.setdefault("subsample", 0)
    sl = slice(None, None, cfg.keep_every)
    b.amplitude = np.ascontiguousarray(b.amplitude[:, :, sl])
    b.phase = np.ascontiguousarray(b.phase[:, :, sl])
    b.k = b.k[sl]
    return b


STEPS: dict[str, Callable[[Batch, PipelineConfig], Batch]] = {
    "every_third": every_third,
    "repair": repair,
    "drop_reduced": drop_reduced,
    "unwrap": unwrap,
    "linear_fit": linear_fit,
    "drop_jumps": drop_jumps,
    "moving_average": moving_average,
    "subsample": subsample,
}


_PAPER_FUSED = ("repair", "drop_reduced", "unwrap", "linear_fit", "drop_jumps", "moving_average", "subsample")


def _window_starts(S: int, w: int, st: int) -> np.ndarray:
    return np.arange(0, S - w + 1, st)


_MATRICES: dict[tuple[int, int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _fused_matrices(S: int, w: int, st: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """float32 matrices of the fused path for ``S`` points, window ``w``, every ``st``-th window kept.

    ``avg [S, W]``: the mean over each kept window. ``turns [S-1, W + 2]``: for the whole turns ``t[j]``
    between points j and j+1, the first W columns give each kept window's mean of ``C / 2 pi`` (a turn at
    j shifts the points after it: all w of a later window, ``start + w - 1 - j`` of the window it lies
    in), the last two the sums over k of ``C / 2 pi`` and of ``k C / 2 pi`` for the line fit.
    """
    key = (S, w, st)
    if key not in _MATRICES:
        starts = _window_starts(S, w, st)
        k = np.arange(S)
        inside = (k[:, None] >= starts[None, :]) & (k[:, None] < starts[None, :] + w)
        avg = inside.astype(np.float32) / np.float32(w)
        j = np.arange(S - 1)[:, None]
        after_in_window = np.clip(starts[None, :] + w - 1 - j, 0, w)
        kj = np.arange(S - 1, dtype=np.float64)
        turns = np.concatenate(
            [after_in_window / w, (S - 1 - kj)[:, None], ((S * (S - 1) - kj * (kj + 1)) / 2)[:, None]], axis=1
        ).astype(np.float32)
        _MATRICES[key] = (avg, turns, np.stack([np.ones(S), k], axis=1).astype(np.float32))
    return _MATRICES[key]


def _fused(b: Batch, cfg: PipelineConfig) -> Batch:
    """Steps 4-8 (unwrap, port-0 line fit, jump drop, moving average, subsample) fused.

    The same numbers as the step functions (to float32 rounding) with far fewer passes. With t[j] the
    whole turns removed between points j and j+1, the unwrapped phase is p + C, C[k] = -2 pi sum_{j<k} t[j].
    It is never built: the jump test uses the unwrapped steps, and everything else is linear in p and t,
    so the kept windows' means of the amplitude, of p and of C, and the line fit's sums of C, are matrix
    products with small fixed matrices (:func:`_fused_matrices`); the line is subtracted only at the
    window centres (averaging is linear).
    """
    a, p = b.amplitude, b.phase
    n, _, S = a.shape
    w, st = cfg.ma_window, cfg.keep_every
    starts = _window_starts(S, w, st)
    n_win = starts.shape[0]
    avg, turn_m, ones_k = _fused_matrices(S, w, st)
    d = np.diff(p, axis=2)  # [n, 4, S-1]
    t = d * np.float32(1 / (2 * np.pi))
    np.rint(t, out=t)  # whole turns between adjacent points (exact small integers)
    d -= t * TWO_PI  # unwrapped adjacent steps
    dmax, dmin = d.max(axis=2), d.min(axis=2)  # [n, 4], for the jump test once the slope is known
    del d
    ct = (t.reshape(n * N_PORTS, S - 1) @ turn_m).reshape(n, N_PORTS, n_win + 2)  # means and sums of C/2pi
    amp_out = (a.reshape(n * N_PORTS, S) @ avg).reshape(n, N_PORTS, n_win)
    ph_mean = (p.reshape(n * N_PORTS, S) @ avg).reshape(n, N_PORTS, n_win)
    ph_mean -= TWO_PI * ct[:, :, :n_win]
    kk = np.arange(S, dtype=np.float64)
    # port-0 least-squares line over the point index: sums over k of U0 and of k * U0 (U = p + C)
    sums = (p[:, 0, :] @ ones_k).astype(np.float64) - 2 * np.pi * ct[:, 0, n_win:].astype(np.float64)
    sk, skk = float(kk.sum()), float((kk**2).sum())
    slope = (S * sums[:, 1] - sk * sums[:, 0]) / (S * skk - sk * sk)
    intercept = (sums[:, 0] - slope * sk) / S
    # jumps: unwrapped steps minus the line's slope
    sl = slope.astype(np.float32)[:, None]
    jmax = cfg.max_jump_rad
    jump = ((dmax > sl + jmax) | (dmin < sl - jmax)).any(axis=1)
    centres = starts + (w - 1) / 2.0
    line_c = (intercept[:, None] + slope[:, None] * centres[None, :]).astype(np.float32)
    ph_mean -= line_c[:, None, :]
    if cfg.align_ports:  # each port's mean over k of U minus the line, to whole turns
        port_sums = p.sum(axis=2, dtype=np.float64) - 2 * np.pi * ct[:, :, n_win].astype(np.float64)
        m = (port_sums - (S * intercept + slope * sk)[:, None]) / S
        ph_mean -= (2 * np.pi * np.rint(m / (2 * np.pi))).astype(np.float32)[:, :, None]
    b.amplitude, b.phase = amp_out, ph_mean
    b.line = np.stack([intercept, slope], axis=1)
    b.k = b.k @ avg.astype(np.float64)
    b.owned = True
    for name in ("unwrap", "linear_fit", "moving_average", "subsample"):
        b.dropped.setdefault(name, 0)
    return b.keep(~jump, "drop_jumps")


def run_batch(
    amplitude: np.ndarray,
    phase: np.ndarray,
    cfg: PipelineConfig = PAPER,
    *,
    copy: bool = True,
    fast: bool = True,
) -> Batch:
    """Run the configured steps on one batch.

    Args:
        amplitude, phase: float32 ``[n, 4, S]``.
        copy: leave the inputs untouched (a step that writes in place copies them first, which the
            fused path on clean data never does); with False the steps may write into the inputs
            (repair, and the unfused unwrap and line subtraction).
        fast: with the paper's steps 4-8 all on, run them fused (:func:`_fused`, same numbers to float32
            rounding, several times faster); ``False`` runs each step function in turn.
    Returns:
        the :class:`Batch` after the last step; ``rows`` says which inputs survived.
    """
    a = np.asarray(amplitude, dtype=np.float32)
    p = np.asarray(phase, dtype=np.float32)
    if a.ndim != 3 or a.shape[1] != N_PORTS or p.shape != a.shape:
        raise ValueError(
            f"amplitude and phase must be [n, {N_PORTS}, S] of one shape, got {a.shape}, {p.shape}"
        )
    # copied only if a step is about to write into the caller's arrays (Batch.own)
    owned = not copy or (a is not amplitude and p is not phase)
    rows, k = np.arange(a.shape[0], dtype=np.int64), np.arange(a.shape[2], dtype=np.float64)
    b = Batch(a, p, rows, k, owned=owned)
    steps = [s for s in STEP_NAMES if s in cfg.steps]
    i = 0
    while i < len(steps):
        name = steps[i]
        rest = tuple(steps[i:])
        if (
            fast
            and name == "unwrap"
            and rest == _PAPER_FUSED[2:]
            and b.n_points > OUT_POINTS
            and b.n_points >= cfg.ma_window + 1
            and len(b)
        ):
            b = _fused(b, cfg)
            break
        b = STEPS[name](b, cfg)
        i += 1
    return b


def to_features(b: Batch) -> np.ndarray:
    """float32 ``[n, 2, P, 4]`` (channel 0 amplitude, 1 phase) from a batch's ``[n, 4, P]`` arrays."""
    out = np.empty((len(b), 2, b.n_points, N_PORTS), np.float32)
    out[:, 0] = b.amplitude.transpose(0, 2, 1)
    out[:, 1] = b.phase.transpose(0, 2, 1)
    return out


# ------------------------------------------------------------------------------------------- report
@dataclasses.dataclass
class DropReport:
    """Per step: measurements in, dropped, and why it was skipped (if it was)."""

    n_in: int = 0
    n_out: int = 0
    steps: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)

    def add(self, n_in: int, b: Batch, cfg: PipelineConfig) -> None:
        self.n_in += n_in
        self.n_out += len(b)
        alive = n_in
        for name in STEP_NAMES:
            st = self.steps.setdefault(
                name, {"enabled": name in cfg.steps, "in": 0, "dropped": 0, "skipped": None}
            )
            if name not in cfg.steps:
                continue
            st["in"] += alive
            if name in b.skipped:
                st["skipped"] = b.skipped[name]
                continue
            d = b.dropped.get(name, 0)
            st["dropped"] += d
            alive -= d

    def as_dict(self) -> dict[str, Any]:
        return {"n_in": self.n_in, "n_out": self.n_out, "steps": self.steps}

    def lines(self) -> list[str]:
        out = [f"{self.n_in} measurements in, {self.n_out} out"]
        for name, st in self.steps.items():
            if not st["enabled"]:
                out.append(f"  {name:15s} off")
            elif st["skipped"]:
                out.append(f"  {name:15s} skipped ({st['skipped']})")
            else:
                pct = 100.0 * st["dropped"] / st["in"] if st["in"] else 0.0
                out.append(f"  {name:15s} dropped {st['dropped']} of {st['in']} ({pct:.2f} %)")
        return out


# --------------------------------------------------------------------------------------- store -> file
def preprocess_store(
    store_path: str | os.PathLike,
    out: str | os.PathLike,
    cfg: PipelineConfig = PAPER,
    *,
    chunk_rows: int = 4096,
    hash_source: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> DropReport:
    """Run the pipeline over a store in chunks and write ``features.h5`` (crash-safe). Returns the report.

    Raises:
        FormatError: the store is unreadable, or the result does not have 39 points per port (the
            configuration and the store's subcarrier count do not fit).
    """
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits

    from opencsi._version import code_version
    from opencsi.errors import FormatError
    from opencsi.formats._io import sha256_file
    from opencsi.formats.features import FeaturesWriter
    from opencsi.formats.store import RadioMapStore

    store_path = Path(store_path)
    report = DropReport()
    with (
        RadioMapStore.open(store_path) as s,
        ThreadPoolExecutor(1, thread_name_prefix="sha256") as bg,
        threadpool_limits(1, user_api="blas"),  # the fused path's small products; the cores inflate chunks
    ):
        # the source's hash (seconds for a paper-size map) is computed while the pipeline runs
        source_sha = bg.submit(sha256_file, store_path) if hash_source else None
        prov: dict[str, Any] = {
            "tool": "opencsi preprocess",
            "code_version": code_version(),
            "source": str(store_path.resolve()),
            "source_sha256": None,
            "pipeline": cfg.as_dict(),
            "store_provenance": s.provenance,
            "seed": s.provenance.get("seed"),
            "config": s.provenance.get("config"),
        }
        with FeaturesWriter(out, provenance=prov, with_true_position=s.has_true_position) as w:
            done = 0
            for c in s.iter_chunks(chunk_rows):
                for a in range(0, len(c), BATCH_ROWS):  # cache-sized batches of the chunk read
                    sl = slice(a, a + BATCH_ROWS)
                    b = run_batch(c.amplitude[sl], c.phase[sl], cfg, copy=False)
                    report.add(min(BATCH_ROWS, len(c) - a), b, cfg)
                    if len(b) and b.n_points != OUT_POINTS:
                        raise FormatError(
                            f"{store_path}: the pipeline leaves {b.n_points} points per port, the features "
                            f"file needs {OUT_POINTS} (store has {s.n_subcarriers} subcarriers; the paper's "
                            "steps need 400, or 1200 with every_third)"
                        )
                    r = b.rows + a
                    w.append(
                        to_features(b),
                        c.position_m[r],
                        c.location_id[r],
                        c.snapshot_id[r],
                        None if c.true_position_m is None else c.true_position_m[r],
                    )
                done += len(c)
                if progress is not None:
                    progress(done, len(s))
            prov["drop_report"] = report.as_dict()
            prov["source_sha256"] = source_sha.result() if source_sha is not None else None
            w.set_provenance(prov)
    return report


def iter_pipeline(
    chunks: Iterator[tuple[np.ndarray, np.ndarray]], cfg: PipelineConfig = PAPER
) -> Iterator[Batch]:
    """Run the pipeline over an iterator of (amplitude, phase) batches."""
    for a, p in chunks:
        yield run_batch(a, p, cfg)
