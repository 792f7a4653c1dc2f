"""Steps 4-8 of the paper's pipeline fused into a few matrix products (:func:`fused`): the same numbers as
the step functions, to float32 rounding, in far fewer passes over the data."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from opencsi.preprocessing.batch import N_PORTS, TWO_PI, Batch

if TYPE_CHECKING:
    from opencsi.preprocessing.steps import PipelineConfig

#: the steps :func:`fused` replaces, when all of them run in this order
FUSED_STEPS = ("unwrap", "linear_fit", "drop_jumps", "moving_average", "subsample")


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


def fused(b: Batch, cfg: PipelineConfig) -> Batch:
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
    for name in FUSED_STEPS:
        b.dropped.setdefault(name, 0)
    return b.keep(~jump, "drop_jumps")
