"""The localization models' input: the features file, per-location bookkeeping, z-scoring, a torch Dataset.

The features file is written by the preprocessing (issue 5, :mod:`opencsi.formats.features`); its contract:
``/features`` float32 ``[N, 2, 39, 4]`` (channel 0 amplitude, linear; channel 1 phase, rad, sanitised),
``/position_m`` float64 ``[N, 2]``, ``/location_id`` int64 ``[N]``, ``/snapshot_id`` int64 ``[N]``, optional
``/true_position_m`` float64 ``[N, 2]``, root attribute ``provenance`` (JSON). While that module is not on
this branch, :func:`load_features` and :func:`save_features` read and write the same layout with h5py.

torch and h5py are imported inside functions: importing this module stays light.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.errors import FormatError

log = logging.getLogger(__name__)

FEATURE_SHAPE = (2, 39, 4)


@dataclass(frozen=True)
class FeatureSet:
    """N snapshots of features with their positions, as read from ``features.h5``.

    Attributes:
        features: float32 ``[N, 2, 39, 4]``.
        position_m: float64 ``[N, 2]`` stop position (x, y), metres (the label the models learn).
        location_id: int64 ``[N]``.
        snapshot_id: int64 ``[N]``.
        provenance: decoded provenance JSON of the file.
        true_position_m: float64 ``[N, 2]`` or ``None``.
        source: path the set was read from (``""`` when built in memory).
        sha256: hex digest of the file's bytes (``""`` when built in memory).
    """

    features: np.ndarray
    position_m: np.ndarray
    location_id: np.ndarray
    snapshot_id: np.ndarray
    provenance: dict[str, Any] = field(default_factory=dict)
    true_position_m: np.ndarray | None = None
    source: str = ""
    sha256: str = ""

    def __len__(self) -> int:
        return int(self.features.shape[0])

    def locations(self) -> Locations:
        """The distinct locations of the set (sorted by id) with their positions and snapshot rows."""
        return Locations.from_rows(self.location_id, self.position_m)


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


def file_sha256(path: str | os.PathLike, chunk_bytes: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(chunk_bytes):
            h.update(chunk)
    return h.hexdigest()


def load_features(path: str | os.PathLike) -> FeatureSet:
    """Read a features file (see the module docstring for the layout).

    Uses :func:`opencsi.formats.features.read_features` when that module is present, else h5py directly.

    Raises:
        FormatError: missing file, missing dataset or wrong shape.
    """
    path = Path(path)
    try:
        from opencsi.formats.features import read_features  # issue 5's reader, once merged
    except ImportError:
        read_features = None
    if read_features is not None:
        f = read_features(path)
        feats, pos, loc, snap = f.features, f.position_m, f.location_id, f.snapshot_id
        prov, true = dict(f.provenance), f.true_position_m
    else:
        feats, pos, loc, snap, prov, true = _read_h5(path)
    return FeatureSet(
        features=np.ascontiguousarray(feats, dtype=np.float32),
        position_m=np.asarray(pos, np.float64),
        location_id=np.asarray(loc, np.int64),
        snapshot_id=np.asarray(snap, np.int64),
        provenance=prov,
        true_position_m=None if true is None else np.asarray(true, np.float64),
        source=str(path),
        sha256=file_sha256(path),
    )


def _read_h5(path: Path):
    import h5py

    if not path.exists():
        raise FormatError(f"{path}: no such features file; make one with `opencsi preprocess`")
    with h5py.File(path, "r") as h:
        missing = [k for k in ("features", "position_m", "location_id", "snapshot_id") if k not in h]
        if missing:
            raise FormatError(f"{path}: not a features file, missing datasets {missing}")
        feats = h["features"][:]
        if feats.shape[1:] != FEATURE_SHAPE:
            raise FormatError(f"{path}: /features has shape {feats.shape}, expected [N, 2, 39, 4]")
        n = feats.shape[0]
        pos, loc, snap = h["position_m"][:], h["location_id"][:], h["snapshot_id"][:]
        for name, a, shape in (
            ("position_m", pos, (n, 2)),
            ("location_id", loc, (n,)),
            ("snapshot_id", snap, (n,)),
        ):
            if a.shape != shape:
                raise FormatError(f"{path}: /{name} has shape {a.shape}, expected {list(shape)}")
        true = h["true_position_m"][:] if "true_position_m" in h else None
        raw = h.attrs.get("provenance", "{}")
        prov = json.loads(raw.decode() if isinstance(raw, bytes) else raw)
    return feats, pos, loc, snap, prov, true


def save_features(path: str | os.PathLike, fs: FeatureSet) -> Path:
    """Write a :class:`FeatureSet` in the features-file layout (issue 5's writer when present)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        from opencsi.formats.features import write_features
    except ImportError:
        write_features = None
    if write_features is not None:
        return write_features(
            path,
            fs.features,
            fs.position_m,
            fs.location_id,
            fs.snapshot_id,
            provenance=fs.provenance,
            true_position_m=fs.true_position_m,
        )
    import h5py

    tmp = path.with_name(f".{path.name}.partial")
    with h5py.File(tmp, "w") as h:
        h.create_dataset("features", data=fs.features.astype("<f4"))
        h.create_dataset("position_m", data=fs.position_m.astype("<f8"))
        h.create_dataset("location_id", data=fs.location_id.astype("<i8"))
        h.create_dataset("snapshot_id", data=fs.snapshot_id.astype("<i8"))
        if fs.true_position_m is not None:
            h.create_dataset("true_position_m", data=fs.true_position_m.astype("<f8"))
        h.attrs["provenance"] = json.dumps(fs.provenance, sort_keys=True)
        h.attrs["schema"] = "opencsi.features/1"
        h.attrs["complete"] = 1
    os.replace(tmp, path)
    return path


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


def make_dataset(x: np.ndarray, y: np.ndarray | None = None):
    """A :class:`torch.utils.data.TensorDataset`-like Dataset over prepared inputs.

    Args:
        x: float32 ``[N, C, P, ports]`` network inputs (already standardised).
        y: float32 ``[N, 2]`` targets or ``None``.
    """
    return CSIDataset(x, y)


class CSIDataset:
    """A map-style PyTorch Dataset over snapshots: item ``i`` is ``(x[i], y[i])`` as float32 tensors.

    It holds the arrays as tensors (zero copy from numpy), so workers of a DataLoader are not needed; the
    trainer slices batches directly for speed (see :func:`opencsi.localization.train.fit`).
    """

    def __init__(self, x: np.ndarray, y: np.ndarray | None = None) -> None:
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


def features_from_file_dataset(
    fs: FeatureSet, rows: np.ndarray, standardizer: Standardizer, scaler: TargetScaler
) -> CSIDataset:
    """The Dataset of the paper's CNN over the chosen snapshot rows of a feature set."""
    return CSIDataset(standardizer(fs.features[rows]), scaler.forward(fs.position_m[rows]))
