"""From records to measurements: TTI unwrapping, one ``[n_subframes, 4, n_subcarriers]`` array per file,
and the repair of missing or corrupted subcarriers (:func:`assemble_csi`)."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from opencsi.formats.srsfiles.layout import CE_RECORD_BYTES, N_PORTS, TTI_MODULO
from opencsi.formats.srsfiles.reader import _LIST_SPANS, CeRecords

log = logging.getLogger(__name__)

# ------------------------------------------------------------------------- records -> measurements
#: a measurement missing (or holding NaN/inf in) more than this fraction of a port's subcarriers is
#: dropped instead of repaired; the paper repairs "<1 % of their subcarriers" (docs/reference.md §1.3)
MAX_REPAIR_FRACTION = 0.05


@dataclasses.dataclass
class AssembleReport:
    """What :func:`assemble_csi` made of a file's records.

    Attributes:
        n_subcarriers: subcarriers per measurement (inferred or given).
        n_measurements: measurements (subframes) kept.
        n_repaired: kept measurements with at least one repaired subcarrier.
        n_repaired_values: repaired (port, subcarrier) values in all.
        n_dropped_incomplete: subframes dropped because too many subcarriers were missing or corrupted.
        dropped_tti: int64 ``[k]`` unwrapped TTI of each dropped subframe.
        n_duplicates: records whose (TTI, SC_ID) was already seen (the first is kept).
        n_out_of_range: records whose SC_ID is beyond ``n_subcarriers``.
        n_tti_wraps: times the TTI wrapped from 10239 to 0.
        n_suspect: records re-estimated because they sit just before an unexpected TTI change (where the
            interleaved buffers of two writer threads can splice two records into one).
    """

    n_subcarriers: int = 0
    n_measurements: int = 0
    n_repaired: int = 0
    n_repaired_values: int = 0
    n_dropped_incomplete: int = 0
    dropped_tti: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.int64))
    n_duplicates: int = 0
    n_out_of_range: int = 0
    n_tti_wraps: int = 0
    n_suspect: int = 0

    def summary(self) -> dict:
        """JSON-ready summary."""
        d = {k: int(v) for k, v in dataclasses.asdict(self).items() if k != "dropped_tti"}
        d["first_dropped_tti"] = [int(t) for t in self.dropped_tti[:_LIST_SPANS]]
        return d


@dataclasses.dataclass
class Measurements:
    """CSI measurements (one per subframe) of one ``ce.txt``, in time order.

    Attributes:
        tti: int32 ``[n]`` TTI as recorded (0..10239).
        tti_unwrapped: int64 ``[n]`` TTI counted on across wraps (first record's wrap count = 0).
        amplitude: float32 ``[n, 4, n_sc]`` linear amplitude, exactly as recorded where not repaired.
        phase: float32 ``[n, 4, n_sc]`` phase, rad.
        repaired: bool ``[n, 4, n_sc]`` True where the value was missing or NaN/inf and was interpolated.
        report: what was kept, repaired and dropped.
    """

    tti: np.ndarray
    tti_unwrapped: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    repaired: np.ndarray
    report: AssembleReport

    def __len__(self) -> int:
        return int(self.tti.shape[0])

    def csi(self) -> np.ndarray:
        """complex64 ``[n, 4, n_sc]`` = amplitude * exp(j phase)."""
        return (self.amplitude * np.exp(1j * self.phase)).astype(np.complex64)


def unwrap_tti(tti: np.ndarray) -> tuple[np.ndarray, int]:
    """Count TTIs on across the 10240 wrap, in file order. Returns (int64 [n], wraps since the start).

    A step back by more than half the period is a wrap; a step forward by more than half is a late
    record from before the last wrap, so stragglers across a wrap land on the right side.
    """
    t = np.asarray(tti, dtype=np.int64)
    if t.shape[0] == 0:
        return t, 0
    d = np.diff(t)
    step = (d < -TTI_MODULO // 2).astype(np.int64) - (d > TTI_MODULO // 2).astype(np.int64)
    k = np.concatenate(([0], np.cumsum(step)))
    return t + TTI_MODULO * k, int(k.max())


def _infer_n_subcarriers(sc: np.ndarray) -> int:
    """The recording's subcarrier count: one past the highest SC_ID seen at least half as often as the
    median SC_ID (a few made-up records at a tear must not widen every measurement)."""
    if sc.shape[0] == 0:
        return 0
    counts = np.bincount(sc)
    med = np.median(counts[counts > 0])
    return int(np.flatnonzero(counts >= 0.5 * med)[-1] + 1)


def interpolate_bad(values: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Linear interpolation along the last axis over ``bad`` points (nearest value beyond the ends).

    Args:
        values: ``[..., n]`` real or complex.
        bad: bool ``[..., n]``; rows with every point bad are returned unchanged.
    Returns:
        a copy of ``values`` with the bad points replaced.
    """
    v = np.array(values, copy=True)
    if not bad.any():
        return v
    shp = v.shape
    n = shp[-1]
    v2 = v.reshape(-1, n)
    b2 = bad.reshape(-1, n)
    rows = np.flatnonzero(b2.any(axis=1) & ~b2.all(axis=1))
    if rows.shape[0] == 0:
        return v
    x = v2[rows]
    b = b2[rows]
    ar = np.arange(n)
    prev = np.maximum.accumulate(np.where(b, -1, ar), axis=1)
    nxt = np.minimum.accumulate(np.where(b, n, ar)[:, ::-1], axis=1)[:, ::-1]
    prev_ok, nxt_ok = prev >= 0, nxt < n
    p = np.where(prev_ok, prev, nxt)
    q = np.where(nxt_ok, nxt, prev)
    span = (q - p).astype(np.float64)
    wq = np.where(span > 0, (ar - p) / np.where(span > 0, span, 1), 0.0)
    r = np.arange(rows.shape[0])[:, None]
    filled = x[r, p] * (1 - wq) + x[r, q] * wq
    x[b] = filled[b].astype(x.dtype)
    v2[rows] = x
    return v2.reshape(shp)


def assemble_csi(
    records: CeRecords,
    n_subcarriers: int | None = None,
    *,
    max_repair_fraction: float = MAX_REPAIR_FRACTION,
) -> Measurements:
    """Group a file's records into measurements ``[n, 4, n_sc]`` and repair what a tear or NaN broke.

    Records are grouped by unwrapped TTI; within a measurement each SC_ID takes its place (the first
    record wins over duplicates). Missing subcarriers and NaN/inf values are interpolated along the
    subcarrier axis (amplitude and the complex value's phase) and flagged in ``repaired``; a measurement
    with more than ``max_repair_fraction`` of a port's subcarriers to repair is dropped and reported.

    Args:
        records: from :func:`parse_ce`.
        n_subcarriers: 400 or 1200 for real recordings; ``None`` infers it from the SC_IDs.
        max_repair_fraction: in [0, 1].
    """
    if not 0.0 <= max_repair_fraction <= 1.0:
        raise ValueError(f"max_repair_fraction must be in [0, 1], got {max_repair_fraction}")
    sc = records.sc
    n_sc = _infer_n_subcarriers(sc) if n_subcarriers is None else int(n_subcarriers)
    rep = AssembleReport(n_subcarriers=n_sc)
    ut, rep.n_tti_wraps = unwrap_tti(records.tti)
    inr = sc < n_sc
    rep.n_out_of_range = int(inr.shape[0] - np.count_nonzero(inr))
    amp, ph, flagged = (
        records.amplitude,
        records.phase,
        records.flagged | _suspect_records(records, n_sc, rep),
    )
    if rep.n_out_of_range:
        ut, sc, amp, ph, flagged = ut[inr], sc[inr], amp[inr], ph[inr], flagged[inr]
    if ut.shape[0] == 0 or n_sc == 0:
        return _no_measurements(n_sc, rep)
    inv, sf_tti = _subframe_index(ut)
    inv, sc, amp, ph, flagged = _first_of_duplicates(inv, sc, amp, ph, flagged, n_sc, rep)
    n_sf = sf_tti.shape[0]
    A, P, bad = _grid(inv, sc, amp, ph, flagged, n_sf, n_sc)
    frac = bad.sum(axis=2).max(axis=1) / n_sc  # [n_sf] worst port
    keep = frac <= max_repair_fraction
    rep.n_dropped_incomplete = int(n_sf - np.count_nonzero(keep))
    rep.dropped_tti = sf_tti[~keep]
    if rep.n_dropped_incomplete:
        A, P, bad, sf_tti = A[keep], P[keep], bad[keep], sf_tti[keep]
    rep.n_measurements = int(A.shape[0])
    rep.n_repaired = _repair(A, P, bad)
    rep.n_repaired_values = int(np.count_nonzero(bad))
    return Measurements(
        tti=(sf_tti % TTI_MODULO).astype(np.int32),
        tti_unwrapped=sf_tti.astype(np.int64),
        amplitude=A,
        phase=P,
        repaired=bad,
        report=rep,
    )


def _no_measurements(n_sc: int, rep: AssembleReport) -> Measurements:
    """The measurements of a file with no record to place: zero of each, ``n_sc`` subcarriers wide."""
    empty = np.zeros((0, N_PORTS, n_sc), np.float32)
    return Measurements(
        np.zeros(0, np.int32),
        np.zeros(0, np.int64),
        empty,
        empty.copy(),
        np.zeros((0, N_PORTS, n_sc), bool),
        rep,
    )


def _suspect_records(records: CeRecords, n_sc: int, rep: AssembleReport) -> np.ndarray:
    """``[n_records, 1]`` bool: records that may be torn halves of two (counted in ``rep.n_suspect``)."""
    # a record directly followed (no gap) by a record of another TTI, other than the normal step from
    # the last subcarrier to subcarrier 0, may be half of one record and half of another: two writer
    # threads' buffers interleaved and their cuts lined up. It is re-estimated from its neighbours.
    sc = records.sc
    suspect = np.zeros(sc.shape[0], dtype=bool)
    if sc.shape[0] > 1:
        contiguous = np.diff(records.offset) == CE_RECORD_BYTES
        switch = records.tti[1:] != records.tti[:-1]
        normal = (sc[:-1] == n_sc - 1) & (sc[1:] == 0)
        suspect[:-1] = contiguous & switch & ~normal
        rep.n_suspect = int(np.count_nonzero(suspect))
    return suspect[:, None]


def _subframe_index(ut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each record's dense subframe index and each subframe's unwrapped TTI."""
    # dense subframe index: TTIs span a small range, so a lookup table beats sorting
    t0 = int(ut.min())
    span = int(ut.max()) - t0 + 1
    present = np.zeros(span, dtype=bool)
    present[ut - t0] = True
    sf_of = np.cumsum(present) - 1
    return sf_of[ut - t0], np.flatnonzero(present) + t0


def _first_of_duplicates(
    inv: np.ndarray,
    sc: np.ndarray,
    amp: np.ndarray,
    ph: np.ndarray,
    flagged: np.ndarray,
    n_sc: int,
    rep: AssembleReport,
) -> tuple[np.ndarray, ...]:
    """The records with the first of every duplicated (subframe, SC_ID) kept (counted in ``rep``)."""
    flat = inv * n_sc + sc
    if flat.shape[0] > 1 and not np.all(np.diff(flat) > 0):
        _, first = np.unique(flat, return_index=True)
        rep.n_duplicates = int(flat.shape[0] - first.shape[0])
        if rep.n_duplicates:
            first.sort()
            return inv[first], sc[first], amp[first], ph[first], flagged[first]
    return inv, sc, amp, ph, flagged


def _grid(
    inv: np.ndarray,
    sc: np.ndarray,
    amp: np.ndarray,
    ph: np.ndarray,
    flagged: np.ndarray,
    n_sf: int,
    n_sc: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitude, phase (NaN where absent) and to-repair mask, each ``[n_sf, 4, n_sc]``, from the records."""
    A = np.full((n_sf, N_PORTS, n_sc), np.nan, dtype=np.float32)
    P = np.full((n_sf, N_PORTS, n_sc), np.nan, dtype=np.float32)
    A[inv, :, sc] = amp
    P[inv, :, sc] = ph
    bad = np.ones((n_sf, N_PORTS, n_sc), dtype=bool)
    bad[inv, :, sc] = flagged
    return A, P, bad


def _repair(A: np.ndarray, P: np.ndarray, bad: np.ndarray) -> int:
    """Interpolate the ``bad`` values of amplitude ``A`` and phase ``P`` in place; the measurements fixed."""
    need = np.flatnonzero(bad.any(axis=(1, 2)))
    if need.shape[0]:
        b = bad[need]
        a_fix = interpolate_bad(np.where(b, 0, A[need]), b)
        # phase through the complex value, so that interpolation across a +-pi wrap is right
        c = np.exp(1j * np.where(b, 0, P[need]).astype(np.float64))
        p_fix = np.angle(interpolate_bad(c, b)).astype(np.float32)
        A[need] = np.where(b, a_fix, A[need])
        P[need] = np.where(b, p_fix, P[need])
    return int(need.shape[0])
