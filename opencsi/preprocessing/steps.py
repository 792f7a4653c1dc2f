"""The pipeline's steps, each registered once, in pipeline order, with :func:`step`.

A step is a function ``step(batch, cfg) -> batch`` named after the step. The decorator records it in
:data:`STEPS` (the order of the decorators is the order of the pipeline) and applies the guard every step
shares: when ``skip_when(batch)`` gives a reason, the step does not run and the batch says why
(``batch.skipped``); else the step's drop count starts at 0 (``batch.dropped``). The steps after
``repair`` need raw measurements, so by default a batch already at 39 points (the published release)
skips them.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from opencsi.preprocessing.batch import OUT_POINTS, TWO_PI, Batch

Step = Callable[[Batch, "PipelineConfig"], Batch]
#: step name -> step, in pipeline order
STEPS: dict[str, Step] = {}


def _raw_only(b: Batch) -> str | None:
    return f"already {b.n_points} points (preprocessed)" if b.n_points <= OUT_POINTS else None


def _not_1200(b: Batch) -> str | None:
    return None if b.n_points == 1200 else f"{b.n_points} subcarriers, not 1200"


def step(skip_when: Callable[[Batch], str | None] | None = _raw_only) -> Callable[[Step], Step]:
    """Register the decorated function as the next step of the pipeline (see the module docstring)."""

    def register(fn: Step) -> Step:
        name = fn.__name__
        if name in STEPS:
            raise ValueError(f"preprocessing step {name!r} is registered twice")

        @functools.wraps(fn)
        def run(b: Batch, cfg: PipelineConfig) -> Batch:
            reason = skip_when(b) if skip_when is not None else None
            if reason is not None:
                b.skipped[name] = reason
                return b
            b.dropped.setdefault(name, 0)
            return fn(b, cfg)

        STEPS[name] = run
        return run

    return register


@step(skip_when=_not_1200)
def every_third(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 1: 1200 -> 400 subcarriers (every 3rd from ``third_offset``). Skipped unless S = 1200."""
    sl = slice(cfg.third_offset, None, 3)
    b.amplitude = np.ascontiguousarray(b.amplitude[:, :, sl])
    b.phase = np.ascontiguousarray(b.phase[:, :, sl])
    b.k = b.k[sl]
    return b


def _interp_rows(v: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``v [m, S]`` over ``bad`` points (nearest value beyond the ends)."""
    # the srsLTE readers load when a repair runs: the CLI parser imports this package
    from opencsi.formats.srsfiles import interpolate_bad

    return interpolate_bad(v, bad)


@step(skip_when=None)
def repair(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 2: interpolate corrupted subcarriers (NaN/inf anywhere, or negative amplitude).

    Amplitude is interpolated linearly; phase through the complex value (so a +-pi wrap between the
    neighbours is bridged correctly). Measurements with more than ``repair_max_fraction`` of a port's
    subcarriers corrupted are dropped.
    """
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


@step()
def drop_reduced(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 3: drop measurements whose port 0 has fewer than ``min_valid_fraction`` valid subcarriers."""
    a0 = b.amplitude[:, 0, :]
    thr = a0.max(axis=1, keepdims=True) * np.float32(cfg.valid_rel)
    frac = np.count_nonzero(a0 > thr, axis=1) / b.n_points
    return b.keep(frac >= cfg.min_valid_fraction, "drop_reduced")


@step()
def unwrap(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 4: unwrap the phase along the subcarriers (adjacent steps brought into [-pi, pi])."""
    p = b.own().phase
    d = np.diff(p, axis=2)
    turns = np.rint(d * np.float32(1 / (2 * np.pi)))
    if turns.any():
        corr = np.cumsum(turns, axis=2)
        corr *= -TWO_PI
        p[:, :, 1:] += corr
    return b


@step()
def linear_fit(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 5: least-squares line through port 0's phase over ``k``, subtracted from all four ports."""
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


@step()
def drop_jumps(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 6: drop measurements with |phase step| > ``max_jump_rad`` between adjacent subcarriers."""
    d = np.abs(np.diff(b.phase, axis=2))
    jump = d.max(axis=(1, 2)) > cfg.max_jump_rad
    return b.keep(~jump, "drop_jumps")


@step()
def moving_average(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 7: mean over ``ma_window`` adjacent points ('valid' part: S -> S - window + 1)."""
    w = cfg.ma_window
    if b.n_points < w:
        raise ValueError(f"moving_average needs at least {w} points, got {b.n_points}")

    def ma(x: np.ndarray) -> np.ndarray:
        c = np.cumsum(x, axis=2, dtype=np.float64)
        out = c[:, :, w - 1 :].copy()
        out[:, :, 1:] -= c[:, :, :-w]
        return (out / w).astype(np.float32)

    b.amplitude, b.phase = ma(b.amplitude), ma(b.phase)
    b.k = np.convolve(b.k, np.ones(w) / w, mode="valid")
    return b


@step()
def subsample(b: Batch, cfg: PipelineConfig) -> Batch:
    """Step 8: keep every ``keep_every`` point (390 -> 39)."""
    sl = slice(None, None, cfg.keep_every)
    b.amplitude = np.ascontiguousarray(b.amplitude[:, :, sl])
    b.phase = np.ascontiguousarray(b.phase[:, :, sl])
    b.k = b.k[sl]
    return b


#: the steps in pipeline order (every name a :class:`~opencsi.preprocessing.PipelineConfig` may list)
STEP_NAMES: tuple[str, ...] = tuple(STEPS)


@dataclasses.dataclass(frozen=True)
class PipelineConfig:
    """Which steps run and their parameters (defaults: the paper's values, docs/reference.md §1).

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
