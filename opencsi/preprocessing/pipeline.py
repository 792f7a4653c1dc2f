"""Running the steps over a batch (:func:`run_batch`, the fused path when it applies), the features
array (:func:`to_features`) and the per-step :class:`DropReport`."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from opencsi.preprocessing.batch import N_PORTS, OUT_POINTS, Batch
from opencsi.preprocessing.fused import FUSED_STEPS, fused
from opencsi.preprocessing.steps import PAPER, STEP_NAMES, STEPS, PipelineConfig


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
        fast: with the paper's steps 4-8 all on, run them fused
            (:func:`~opencsi.preprocessing.fused.fused`, same numbers to float32 rounding, several times
            faster); ``False`` runs each step function in turn.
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
            and rest == FUSED_STEPS
            and b.n_points > OUT_POINTS
            and b.n_points >= cfg.ma_window + 1
            and len(b)
        ):
            b = fused(b, cfg)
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
