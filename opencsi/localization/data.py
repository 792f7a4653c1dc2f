"""The localization models' input: the features file, per-location bookkeeping, z-scoring, a torch Dataset.

The features file is written by the preprocessing (:mod:`opencsi.formats.features`); its contract:
``/features`` float32 ``[N, 2, 39, 4]`` (channel 0 amplitude, linear; channel 1 phase, rad, sanitised),
``/position_m`` float64 ``[N, 2]``, ``/location_id`` int64 ``[N]``, ``/snapshot_id`` int64 ``[N]``, optional
``/true_position_m`` float64 ``[N, 2]``, root attribute ``provenance`` (JSON). :func:`load_features` and
:func:`save_features` go through that module.

torch and h5py are imported inside functions: importing this module stays light.
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

#: a features file's rows: one container for the reader and the localization (it has ``locations()``)
from opencsi.formats.features import Features as FeatureSet
from opencsi.formats.features import read_features, write_features

log = logging.getLogger(__name__)

FEATURE_SHAPE = (2, 39, 4)


def file_sha256(path: str | os.PathLike, chunk_bytes: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(chunk_bytes):
            h.update(chunk)
    return h.hexdigest()


#: how far apart two rows of one location may put it: 1 mm (the rows of a stop share its position)
POSITION_SPREAD_M = 1e-3


def _check_one_position_per_location(path: Path, location_id: np.ndarray, position_m: np.ndarray) -> None:
    """Raise :class:`~opencsi.errors.FormatError` when the rows of a location disagree on its position
    (a jump: a damaged or mislabelled file), naming the location and the two extremes."""
    from opencsi.errors import FormatError

    if location_id.size == 0:
        return
    order = np.argsort(location_id, kind="stable")
    loc, pos = location_id[order], position_m[order]
    starts = np.flatnonzero(np.r_[True, loc[1:] != loc[:-1]])
    spread = np.maximum.reduceat(pos, starts, axis=0) - np.minimum.reduceat(pos, starts, axis=0)
    bad = np.flatnonzero(spread.max(axis=1) > POSITION_SPREAD_M)
    if bad.size:
        i = int(bad[0])
        rows = pos[starts[i] : (starts[i + 1] if i + 1 < starts.size else pos.shape[0])]
        raise FormatError(
            f"{path}: location {int(loc[starts[i]])} has rows at {rows.min(axis=0).tolist()} and "
            f"{rows.max(axis=0).tolist()} m ({bad.size} such locations): one location, one position"
        )


def load_features(path: str | os.PathLike) -> FeatureSet:
    """Read a features file with :func:`opencsi.formats.features.read_features` (the features reader: it
    checks the datasets, shapes and the ``complete`` flag) and record its path and SHA-256.

    Raises:
        FormatError: missing file, missing dataset, wrong shape or an unfinished file.
    """
    path = Path(path)
    f = read_features(path)
    _check_one_position_per_location(path, np.asarray(f.location_id), np.asarray(f.position_m))
    return replace(
        f,
        features=np.ascontiguousarray(f.features, dtype=np.float32),
        position_m=np.asarray(f.position_m, np.float64),
        location_id=np.asarray(f.location_id, np.int64),
        snapshot_id=np.asarray(f.snapshot_id, np.int64),
        provenance=dict(f.provenance),
        true_position_m=None if f.true_position_m is None else np.asarray(f.true_position_m, np.float64),
        source=str(path),
        sha256=file_sha256(path),
    )


def save_features(path: str | os.PathLike, fs: FeatureSet) -> Path:
    """Write a :class:`FeatureSet` with :func:`opencsi.formats.features.write_features`."""
    return write_features(
        path,
        fs.features,
        fs.position_m,
        fs.location_id,
        fs.snapshot_id,
        provenance=fs.provenance,
        true_position_m=fs.true_position_m,
    )


@dataclass(frozen=True)
class Standardizer:
    """z-scoring per channel and per subcarrier point with training statistics (the paper's normalisation).

    ``mean`` and ``std`` are float32 ``[C, P, 1]`` (C channels, P points), computed over the training
    snapshots and the ports, so the network still sees the ports' relative levels. ``per_port=True``
    gives ``[C, P, ports]`` statistics instead.
    """

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray, per_port: bool = False, eps: float = 1e-8) -> Standardizer:
        """Fit on float ``[N, C, P, ports]`` training inputs."""
        axes = (0,) if per_port else (0, 3)
        x64 = np.asarray(x, dtype=np.float64)
        mean = x64.mean(axis=axes, keepdims=True)[0]
        std = x64.std(axis=axes, keepdims=True)[0]
        return cls(mean=mean.astype(np.float32), std=np.maximum(std, eps).astype(np.float32))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, dtype=np.float32) - self.mean) / self.std).astype(np.float32)

    def to_dict(self) -> dict[str, list]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, list]) -> Standardizer:
        return cls(mean=np.asarray(d["mean"], np.float32), std=np.asarray(d["std"], np.float32))


@dataclass(frozen=True)
class TargetScaler:
    """Positions to network targets: centred on the training centroid and divided by one scale for both
    axes, so the loss (MSE_x + MSE_y)/2 on targets is the same loss in metres up to a constant factor."""

    center_m: np.ndarray
    scale_m: float

    @classmethod
    def fit(cls, position_m: np.ndarray) -> TargetScaler:
        p = np.asarray(position_m, dtype=np.float64)
        c = p.mean(axis=0)
        s = float(np.sqrt(((p - c) ** 2).mean())) or 1.0
        return cls(center_m=c, scale_m=s)

    def forward(self, position_m: np.ndarray) -> np.ndarray:
        return ((np.asarray(position_m) - self.center_m) / self.scale_m).astype(np.float32)

    def inverse(self, t: np.ndarray) -> np.ndarray:
        return np.asarray(t, dtype=np.float64) * self.scale_m + self.center_m


class CSIDataset:
    """A map-style PyTorch Dataset over snapshots: item ``i`` is ``(x[i], y[i])`` as float32 tensors.

    It holds the arrays as tensors (zero copy from numpy), so workers of a DataLoader are not needed; the
    trainer slices batches directly for speed (see :func:`opencsi.localization.train.fit`).
    """

    def __init__(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
        # torch: only the tensor conversion needs it
        import torch

        self.x = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))
        self.y = None if y is None else torch.from_numpy(np.ascontiguousarray(y, dtype=np.float32))
        if self.y is not None and self.y.shape[0] != self.x.shape[0]:
            raise ValueError(f"x has {self.x.shape[0]} rows, y has {self.y.shape[0]}")

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def __getitem__(self, i):
        if self.y is None:
            return self.x[i]
        return self.x[i], self.y[i]
