"""The localizer seam: a localization method learns positions from CSI features and predicts them.

What it must do: ``fit(train, validation)`` on two sets of snapshots with positions, then
``predict(features) -> [N, 2]`` float positions in metres (finite) for snapshots without them. Each set is
a :class:`opencsi.localization.seam.Snapshots`: ``features`` float32 ``[N, 2, 39, 4]`` (the paper's
amplitude and sanitised phase, 39 points, 4 ports), ``location_id`` and ``snapshot_id`` ``[N]``, and on the
training and validation sets ``position_m`` ``[N, 2]`` metres. The validation set's locations are in
neither train nor test (for early stopping and hyper-parameters). Who calls it:
:func:`opencsi.localization.seam.run_localizer` in ``opencsi experiment`` and ``opencsi benchmark``, built
from ``--model`` by :func:`opencsi.registry.make_localizer` with ``seed`` and ``train`` given
where the constructor takes them. Its checker: :func:`opencsi.testing.check_localizer`.

:class:`TrainConfig` is what a network's constructor receives as ``train`` (the experiment's learning
rate, epochs, patience and device); :mod:`opencsi.localization.train` trains by it.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from opencsi.errors import OpenCSIError
from opencsi.parts.declaration import Declaration, has_methods


class LocalizerError(OpenCSIError):
    """A localizer broke its contract (wrong shape, NaN, over its time budget, no fit/predict)."""


@dataclass(frozen=True)
class Snapshots:
    """Snapshots handed to a localizer.

    Attributes:
        features: float32 ``[N, 2, 39, 4]`` preprocessed features (channel 0 amplitude, linear; channel 1
            phase, rad, sanitised; 39 points; 4 ports).
        location_id: int64 ``[N]`` the radio map location (stop) each snapshot was recorded at; snapshots
            with one id were recorded together, at one place.
        snapshot_id: int64 ``[N]`` the snapshot's index within its location (its order in time).
        position_m: float64 ``[N, 2]`` (x, y) of the stop, metres, on training and validation sets;
            ``None`` on the set a localizer predicts.
        meta: other per-snapshot columns of the features file, name -> ``[N, ...]`` array.
    """

    features: np.ndarray
    location_id: np.ndarray
    snapshot_id: np.ndarray
    position_m: np.ndarray | None = None
    meta: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.features.shape[0])

    @classmethod
    def of(cls, fs, rows: np.ndarray, labelled: bool = True) -> Snapshots:
        """The chosen rows of a :class:`~opencsi.localization.data.FeatureSet`, with positions or not."""
        rows = np.asarray(rows, dtype=np.int64)
        return cls(
            features=fs.features[rows],
            location_id=fs.location_id[rows],
            snapshot_id=fs.snapshot_id[rows],
            position_m=fs.position_m[rows] if labelled else None,
        )

    def labels(self) -> np.ndarray:
        """``position_m``, or a :class:`LocalizerError` on a set without positions."""
        if self.position_m is None:
            raise LocalizerError("these snapshots carry no positions (a query set)")
        return self.position_m

    def lines(self) -> np.ndarray:
        """int64 ``[N]`` the taped line of each row's location (from the positions' y)."""
        from opencsi.parts.locations import Locations

        locs = Locations.from_rows(self.location_id, self.labels())
        return locs.line[locs.row_index]


class Localizer(abc.ABC):
    """A localization method (see the module's doc). A class with ``fit`` and ``predict`` is one without
    inheriting from it (``issubclass`` says so)."""

    @abc.abstractmethod
    def fit(self, train: Snapshots, validation: Snapshots) -> Any:
        """Learn from the training snapshots (positions known), stopping early on the validation ones."""

    @abc.abstractmethod
    def predict(self, features: Snapshots) -> np.ndarray:
        """``[N, 2]`` float positions in metres for snapshots without positions."""

    @classmethod
    def __subclasshook__(cls, other: type) -> Any:
        return has_methods(other, ("fit", "predict")) if cls is Localizer else NotImplemented


#: the arithmetic a network may train in (:class:`TrainConfig`'s ``precision``)
PRECISIONS = ("fp32", "tf32", "bf16")
#: smallest batch the robust mode shrinks to (keeps the per-step noise of Adam moderate)
MIN_BATCH = 32


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of one training run (see the module docstring for the two modes).

    Attributes:
        lr: Adam learning rate (the peak one, after the warm-up of the robust mode).
        weight_decay: Adam weight decay (L2, as ``torch.optim.Adam``).
        batch_size: samples per step (512); the robust mode may use fewer (``min_steps_per_epoch``).
        max_epochs: upper bound on epochs.
        patience: stop after this many epochs without a better validation loss (smoothed in the robust
            mode); the best epoch's weights are restored.
        random_inputs: train (and validate) on fresh N(0, 1) inputs of the same shape instead of the
            features: the paper's no-information baseline.
        device: ``cpu`` or ``cuda``.
        precision: ``fp32`` (the default), ``tf32`` (TF32 products on CUDA) or ``bf16`` (bfloat16
            autocast of the forward passes; the loss, reductions and optimiser state stay fp32):
            :class:`opencsi.localization.device.TrainDevice`.
        mode: ``faithful`` (the paper's recipe; every field below is ignored) or ``robust``.
        min_epochs: no early stop before this many epochs.
        patience_fraction: patience is at least this share of ``max_epochs`` (rounded up).
        smoothing: weight of the past in the moving average of the validation loss (0 = raw loss).
        warmup_epochs: epochs of linear learning-rate warm-up.
        min_steps_per_epoch: the batch shrinks so that an epoch has at least this many steps.
        max_restarts: restarts after a divergent epoch, each at half the learning rate.
        divergence_factor: an epoch diverged when its training loss exceeds this many times the loss of
            predicting the training centroid.
    """

    lr: float = 1e-3
    weight_decay: float = 1e-3
    batch_size: int = 512
    max_epochs: int = 100
    patience: int = 10
    random_inputs: bool = False
    device: str = "cpu"
    precision: str = "fp32"
    mode: str = "faithful"
    min_epochs: int = 0
    patience_fraction: float = 0.0
    smoothing: float = 0.0
    warmup_epochs: float = 0.0
    min_steps_per_epoch: int = 1
    max_restarts: int = 0
    divergence_factor: float = 10.0

    def __post_init__(self) -> None:
        if self.mode not in ("faithful", "robust"):
            raise ValueError(f"training mode {self.mode!r}: known are 'faithful' and 'robust'")
        if self.precision not in PRECISIONS:
            raise ValueError(f"precision {self.precision!r}: known are {', '.join(PRECISIONS)}")
        if not 0.0 <= self.smoothing < 1.0:
            raise ValueError(f"smoothing must be in [0, 1), got {self.smoothing}")

    @property
    def robust(self) -> bool:
        return self.mode == "robust"

    def effective_patience(self) -> int:
        if not self.robust:
            return self.patience
        return max(self.patience, int(math.ceil(self.patience_fraction * self.max_epochs)))

    def effective_batch(self, n_train: int) -> int:
        if not self.robust:
            return self.batch_size
        want = int(math.ceil(n_train / max(self.min_steps_per_epoch, 1)))
        return int(min(self.batch_size, max(MIN_BATCH, want)))


#: the localizer kind: chosen by ``--model``, entry-point group ``opencsi.localizers``; the built-ins'
#: order is the order of method lists (CLI, reports, leaderboards)
KIND = Declaration(
    "localizer",
    {
        "centroid": "opencsi.localization.methods:Centroid",
        "random-input": "opencsi.localization.methods:RandomInput",
        "paper-cnn": "opencsi.localization.methods:PaperCNN",
        "knn": "opencsi.localization.methods:KNN",
        "inv-cnn": "opencsi.localization.methods:InvCNN",
        "inv-mlp": "opencsi.localization.methods:InvMLP",
        "large-scale": "opencsi.localization.methods:LargeScale",
        "gated-knn": "opencsi.localization.methods:GatedKNNLocalizer",
        "knn-cnn": "opencsi.localization.methods:KnnCNN",
        "horus": "opencsi.localization.literature:Horus",
        "confi": "opencsi.localization.literature:ConFi",
        "deepfi": "opencsi.localization.literature:DeepFi",
        "wknn": "opencsi.localization.literature:WeightedKNN",
        "gp": "opencsi.localization.literature:GaussianProcess",
    },
    "a class with fit(train, validation) and predict(features) -> [N, 2] metres",
    base="opencsi.parts.localizer:Localizer",
    checker="opencsi.testing.localizer:check_localizer",
    methods={"fit": ("train", "validation"), "predict": ("features",)},
    given=("seed", "train"),
)
