"""Distinct locations of a set of rows (snapshots), and the taped line each lies on.

A row of a store or a features file is one snapshot at one location; splits, metrics and reports work per
location. Pure numpy, no file access.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Locations:
    """Distinct locations: ``ids`` int64 ``[L]`` sorted, ``position_m`` float64 ``[L, 2]``, ``line`` int64
    ``[L]`` (the taped line each lies on, 0 = smallest y), and ``row_index`` int64 ``[N]`` mapping each
    snapshot row to its location's index in ``ids``."""

    ids: np.ndarray
    position_m: np.ndarray
    line: np.ndarray
    row_index: np.ndarray

    @classmethod
    def from_rows(cls, location_id: np.ndarray, position_m: np.ndarray) -> Locations:
        ids, first, inverse = np.unique(location_id, return_index=True, return_inverse=True)
        pos = np.asarray(position_m, dtype=np.float64)[first]
        return cls(
            ids=ids.astype(np.int64),
            position_m=pos,
            line=assign_lines(pos[:, 1]),
            row_index=inverse.astype(np.int64).ravel(),
        )

    def __len__(self) -> int:
        return int(self.ids.shape[0])


def assign_lines(y_m: np.ndarray, gap_m: float = 0.1) -> np.ndarray:
    """Line index of each location from its y: sorted y values split wherever two neighbours are more than
    ``gap_m`` apart (the paper's lines are 50 cm apart; odometry scatters a line's y by a few cm).

    Args:
        y_m: float ``[L]`` y of each location, metres.
        gap_m: smallest gap between lines, metres.
    Returns:
        int64 ``[L]`` line index, 0 for the smallest y.
    """
    y = np.asarray(y_m, dtype=np.float64)
    if y.size == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.argsort(y, kind="stable")
    breaks = np.concatenate([[0], (np.diff(y[order]) > gap_m).astype(np.int64)])
    line = np.empty_like(order)
    line[order] = np.cumsum(breaks)
    return line.astype(np.int64)
