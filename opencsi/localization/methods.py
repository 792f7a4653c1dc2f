"""The project's built-in localizers, each a class on the seam of :mod:`opencsi.localization.seam`.

================  ==========================================================================================
name              what it is
================  ==========================================================================================
``paper-cnn``     the paper's CNN on the paper's features (z-scored per channel and point)
``random-input``  the paper's baseline: the same CNN trained and tested on N(0, 1) inputs
``centroid``      the training centroid for every test snapshot
``knn``           kNN over location fingerprints of sanitised features (k picked on the validation set)
``inv-cnn``       the paper's CNN architecture on sanitised features (dB amplitude, cos/sin of inter-port
                  phase differences: invariant to the common phase and the timing slope)
``inv-mlp``       a 2-hidden-layer MLP on the sanitised features
``large-scale``   quadratic ridge on band-level features (port powers, Dot power difference, inter-port
                  coherence and phase slopes), regularisation picked by leave-one-line-out
``gated-knn``     kNN where the query is close to a training fingerprint, ``large-scale`` elsewhere,
                  blended by expected error calibrated on the training set alone (built for honest splits)
``knn-cnn``       the same gate with the paper's CNN (same seed and lr as ``paper-cnn``) as the fallback,
                  its expected error taken from its validation MSE: kNN where it has a close match, the
                  CNN elsewhere
================  ==========================================================================================

The literature's methods (Horus, ConFi, DeepFi, weighted kNN, GP) are in
:mod:`opencsi.localization.literature`. Every method is also evaluated with its predictions averaged over
each test location's snapshots (the rig records hundreds at every stop); results name that variant
``<method>+avg``.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from typing import Any

import numpy as np

from opencsi.localization.baselines import GatedKNN, KNNLocalizer, LargeScaleRidge
from opencsi.localization.data import Standardizer, TargetScaler
from opencsi.localization.sanitise import invariant_features
from opencsi.localization.seam import Snapshots

log = logging.getLogger(__name__)

KNN_CANDIDATES = (1, 3, 5, 10, 20)
#: learning rate of the project's own networks, the same in every experiment (the paper's networks take
#: the experiment's paper lr)
OWN_LR = 1e-3


def _inputs(x: np.ndarray, kind: str) -> np.ndarray:
    if kind == "paper":
        return x
    if kind == "invariant":
        return invariant_features(x)
    raise ValueError(f"unknown input kind {kind!r}")


def _median_error_m(pred_m: np.ndarray, true_m: np.ndarray) -> float:
    return float(np.median(np.linalg.norm(pred_m - true_m, axis=1))) if len(true_m) else float("inf")


class Centroid:
    """The training centroid for every query (docs/reference.md §1.4: 178 cm median on the paper's grid)."""

    deterministic = True

    def fit(self, train: Snapshots, validation: Snapshots) -> Centroid:
        self.center_m_ = np.asarray(train.labels(), dtype=np.float64).mean(axis=0)
        self.chosen_: dict[str, Any] = {}
        return self

    def predict(self, features: Snapshots) -> np.ndarray:
        return np.repeat(self.center_m_[None, :], len(features), axis=0)


class KNN:
    """kNN over location fingerprints of sanitised features (:class:`~opencsi.localization.baselines.
    KNNLocalizer`), ``k`` the candidate with the smallest median validation error."""

    deterministic = True

    def __init__(self, k_candidates: tuple[int, ...] = KNN_CANDIDATES) -> None:
        if not k_candidates or min(k_candidates) < 1:
            raise ValueError(f"k_candidates must be integers >= 1, got {k_candidates!r}")
        self.k_candidates = tuple(int(k) for k in k_candidates)

    def fit(self, train: Snapshots, validation: Snapshots) -> KNN:
        self.knn_ = KNNLocalizer().fit(train.features, train.location_id, train.labels())
        best_k, best_err = self.k_candidates[0], float("inf")
        if len(validation):
            d2 = self.knn_.distances_sq(self.knn_.vectors(validation.features))  # once for every k
            for k in self.k_candidates:
                e = _median_error_m(self.knn_.predict_from_distances(d2, k), validation.labels())
                if e < best_err:
                    best_k, best_err = k, e
        self.k_ = best_k
        self.chosen_ = {"k": best_k, "val_median_m": best_err}
        return self

    def predict(self, features: Snapshots) -> np.ndarray:
        return self.knn_.predict(features.features, self.k_)


class LargeScale:
    """Quadratic ridge on band-level features, ``lam`` by leave-one-line-out over the training lines."""

    deterministic = True

    def fit(self, train: Snapshots, validation: Snapshots) -> LargeScale:
        self.ridge_ = LargeScaleRidge().fit(train.features, train.labels(), train.lines())
        self.chosen_ = {"lam": self.ridge_.lam_, "cv_mse_m2": self.ridge_.cv_mse_}
        return self

    def predict(self, features: Snapshots) -> np.ndarray:
        return self.ridge_.predict(features.features)


class GatedKNNLocalizer:
    """kNN where it has a close match, :class:`LargeScale` elsewhere (:class:`~opencsi.localization.
    baselines.GatedKNN`; the gate is calibrated on the training set alone)."""

    def __init__(self, seed: int = 0, blend: str = "hard") -> None:
        self.seed, self.blend = seed, blend

    def fit(self, train: Snapshots, validation: Snapshots) -> GatedKNNLocalizer:
        g = GatedKNN(seed=self.seed, blend=self.blend)
        self.gate_ = g.fit(train.features, train.location_id, train.labels(), train.lines())
        self.chosen_ = {
            "k": g.k,
            "lam": g.ridge_.lam_,
            "fallback_mse_m2": g.fallback_mse_,
            "bin_mse_m2": g.bin_mse_.tolist(),
            "bin_edges": g.bin_edges_.tolist(),
        }
        return self

    def predict(self, features: Snapshots) -> np.ndarray:
        return self.gate_.predict(features.features)


class Network:
    """A network trained with early stopping on the validation set (:func:`opencsi.localization.train.
    fit_group`, alone as a group of one).

    Args:
        seed: torch's seed for the weights and batches.
        train: the experiment's :class:`~opencsi.localization.train.TrainConfig`.
        arch: ``paper-cnn`` or ``mlp`` (:func:`opencsi.localization.models.build_network`).
        inputs: ``paper`` (the paper's features) or ``invariant`` (:func:`~opencsi.localization.sanitise.
            invariant_features`).
        random_inputs: train and test on N(0, 1) inputs (the paper's no-information baseline).
        lr, weight_decay, max_epochs, patience: override the experiment's values.
    """

    #: the method's own learning rate (``None``: the experiment's paper lr)
    default_lr: float | None = None
    method_name = "network"

    def __init__(
        self,
        seed: int = 0,
        train: Any = None,
        arch: str = "paper-cnn",
        inputs: str = "paper",
        random_inputs: bool = False,
        lr: float | None = None,
        weight_decay: float | None = None,
        max_epochs: int | None = None,
        patience: int | None = None,
    ) -> None:
        # torch: a network method loads it when it builds or trains
        from opencsi.localization.train import TrainConfig

        if arch not in ("paper-cnn", "mlp"):
            raise ValueError(f"arch must be 'paper-cnn' or 'mlp', got {arch!r}")
        if inputs not in ("paper", "invariant"):
            raise ValueError(f"inputs must be 'paper' or 'invariant', got {inputs!r}")
        cfg = train if train is not None else TrainConfig()
        lr = lr if lr is not None else self.default_lr
        over = {"lr": lr, "weight_decay": weight_decay, "max_epochs": max_epochs, "patience": patience}
        cfg = replace(cfg, **{k: v for k, v in over.items() if v is not None})
        if random_inputs:
            cfg = replace(cfg, random_inputs=True)
        self.seed, self.cfg, self.arch, self.inputs = int(seed), cfg, arch, inputs

    def _x(self, x: np.ndarray) -> np.ndarray:
        return self.std_(_inputs(x, self.inputs))

    def fit(self, train: Snapshots, validation: Snapshots) -> Network:
        """Train alone: as a group of one (:func:`fit_networks`), so that a seed's network is the same
        whether it trains alone or batched with other seeds (bit for bit on a CPU)."""
        _fit_stacked([self], train, validation)
        return self

    def predict_network(self, features: Snapshots, seed: int | None = None) -> np.ndarray:
        """Positions in metres; ``seed`` draws the random-input baseline's N(0, 1) inputs."""
        # torch: a network method loads it when it builds or trains
        from opencsi.localization.train import predict_group

        random = self.cfg.random_inputs and seed is not None
        out = predict_group(
            [self.model_],
            self._x(features.features),
            device=self.cfg.device,
            random_seeds=[seed or 0] if random else None,
            precision=self.cfg.precision,
        )
        return self.scaler_.inverse(out[0])

    def predict(self, features: Snapshots) -> np.ndarray:
        return self.predict_network(features, seed=self.seed + 3)

    def checkpoint(self) -> tuple[Any, dict[str, Any]]:
        """The trained module and what :func:`load_model` needs to rebuild its input pipeline."""
        # torch: a network method loads it when it builds or trains
        from opencsi.localization.train import config_dict

        return self.model_, {
            "method": self.method_name,
            "arch": self.arch,
            "inputs": self.inputs,
            "in_channels": self.in_channels_,
            "train": config_dict(self.cfg),
            "seed": self.seed,
            "standardizer": self.std_.to_dict(),
            "target_center_m": self.scaler_.center_m.tolist(),
            "target_scale_m": self.scaler_.scale_m,
        }


class PaperCNN(Network):
    """The paper's CNN on the paper's features, at the experiment's paper lr."""

    method_name = "paper-cnn"

    def __init__(
        self,
        seed: int = 0,
        train: Any = None,
        lr: float | None = None,
        weight_decay: float | None = None,
        max_epochs: int | None = None,
        patience: int | None = None,
    ) -> None:
        super().__init__(
            seed, train, lr=lr, weight_decay=weight_decay, max_epochs=max_epochs, patience=patience
        )


class RandomInput(Network):
    """The paper's baseline: the paper's CNN trained and tested on N(0, 1) inputs."""

    method_name = "random-input"

    def __init__(
        self, seed: int = 0, train: Any = None, lr: float | None = None, max_epochs: int | None = None
    ) -> None:
        super().__init__(seed, train, random_inputs=True, lr=lr, max_epochs=max_epochs)


class InvCNN(Network):
    """The paper's CNN architecture on phase/timing-invariant features, lr 1e-3."""

    default_lr = OWN_LR
    method_name = "inv-cnn"

    def __init__(
        self, seed: int = 0, train: Any = None, lr: float | None = None, max_epochs: int | None = None
    ) -> None:
        super().__init__(seed, train, inputs="invariant", lr=lr, max_epochs=max_epochs)


class InvMLP(Network):
    """A two-hidden-layer MLP on the invariant features, lr 1e-3."""

    default_lr = OWN_LR
    method_name = "inv-mlp"

    def __init__(
        self, seed: int = 0, train: Any = None, lr: float | None = None, max_epochs: int | None = None
    ) -> None:
        super().__init__(seed, train, arch="mlp", inputs="invariant", lr=lr, max_epochs=max_epochs)


class KnnCNN(PaperCNN):
    """kNN where it has a close training fingerprint, the paper's CNN elsewhere; the CNN's expected
    squared error is its validation MSE."""

    method_name = "knn-cnn"

    def fit(self, train: Snapshots, validation: Snapshots) -> KnnCNN:
        super().fit(train, validation)
        val_pred = self.predict_network(validation)
        val_mse = float(((val_pred - validation.labels()) ** 2).sum(1).mean())
        self.gate_ = GatedKNN(seed=self.seed).fit(
            train.features, train.location_id, train.labels(), None, fallback_mse_m2=val_mse
        )
        self.chosen_.update(
            {"k": self.gate_.k, "cnn_val_mse_m2": val_mse, "bin_mse_m2": self.gate_.bin_mse_.tolist()}
        )
        return self

    def predict(self, features: Snapshots) -> np.ndarray:
        return self.gate_.predict_with(features.features, super().predict(features))


def group_key(loc: Any) -> tuple | None:
    """What members of one batched training must share (:func:`fit_networks`), or ``None`` when ``loc``
    cannot join one: a :class:`Network` whose ``fit`` and ``predict`` are :class:`Network`'s own (a
    subclass that adds to them, such as :class:`KnnCNN`, trains alone)."""
    # torch: a network method loads it when it builds or trains
    from opencsi.localization.models import MODEL_BUILDERS

    cls = type(loc)
    if not groupable_class(cls) or loc.arch not in MODEL_BUILDERS:
        return None
    return (cls, loc.arch, loc.inputs, loc.cfg)


def groupable_class(cls: Any) -> bool:
    """Whether instances of ``cls`` can train in a batched group: a :class:`Network` subclass that keeps
    :class:`Network`'s ``fit``, ``predict`` and ``predict_network``."""
    return (
        isinstance(cls, type)
        and issubclass(cls, Network)
        and cls.fit is Network.fit
        and cls.predict is Network.predict
        and cls.predict_network is Network.predict_network
    )


def fit_networks(nets: list[Network], train: Snapshots, validation: Snapshots) -> list[Network]:
    """Fit networks that differ only by seed (one :func:`group_key`) as one batched program
    (:func:`opencsi.localization.train.fit_group`): the inputs are prepared and z-scored once for all
    of them, and each ends as its own :meth:`Network.fit` would leave it (weights, history, ``chosen_``).
    """
    keys = {group_key(n) for n in nets}
    if len(keys) != 1 or None in keys:
        raise ValueError("fit_networks: the networks must share their class, architecture, inputs and config")
    return _fit_stacked(nets, train, validation)


def _fit_stacked(nets: list[Network], train: Snapshots, validation: Snapshots) -> list[Network]:
    """:func:`fit_networks` without the check that the networks may group (a lone network of a subclass
    that adds to :meth:`Network.fit`, such as :class:`KnnCNN`, trains as a group of one too)."""
    # torch: a network method loads it when it builds or trains
    from opencsi.localization.models import build_network
    from opencsi.localization.train import fit_group, seeded_networks

    first = nets[0]
    x_train = _inputs(train.features, first.inputs)
    std = Standardizer.fit(x_train)
    scaler = TargetScaler.fit(train.labels())
    in_channels = int(x_train.shape[1])
    seeds = [n.seed for n in nets]
    models, gens = seeded_networks(lambda: build_network(first.arch, in_channels), seeds, first.cfg.device)
    x_val = std(_inputs(validation.features, first.inputs))
    results = fit_group(
        models,
        std(x_train),
        scaler.forward(train.labels()),
        x_val,
        scaler.forward(validation.labels()),
        first.cfg,
        seeds,
        gens,
    )
    for net, res in zip(nets, results, strict=True):
        net.std_, net.scaler_, net.in_channels_ = std, scaler, in_channels
        net.model_ = res.model
        net.history_ = res.history()
        net.chosen_ = {"lr": net.cfg.lr, "weight_decay": net.cfg.weight_decay}
    return nets


def predict_networks(nets: list[Network], features: Snapshots) -> list[np.ndarray]:
    """Each network's :meth:`Network.predict` of ``features`` (positions in metres), computed for all of
    them as one batched program on inputs prepared once (they must share a :func:`group_key` and the input
    pipeline :func:`fit_networks` gave them)."""
    # torch: a network method loads it when it builds or trains
    from opencsi.localization.train import predict_group

    first = nets[0]
    if any(n.std_ is not first.std_ or n.scaler_ is not first.scaler_ for n in nets):
        raise ValueError("predict_networks: the networks were not fitted together (fit_networks)")
    x = first._x(features.features)
    seeds = [n.seed + 3 for n in nets] if first.cfg.random_inputs else None
    out = predict_group(
        [n.model_ for n in nets],
        x,
        device=first.cfg.device,
        random_seeds=seeds,
        precision=first.cfg.precision,
    )
    return [first.scaler_.inverse(o) for o in out]


def load_model(path):
    """Rebuild a network and its input pipeline from a checkpoint (loaded with ``weights_only=True``).

    Returns ``(model, predict_fn)`` where ``predict_fn(features [N, 2, 39, 4]) -> position_m [N, 2]``.
    """
    # torch: a network method loads it when it builds or trains
    from opencsi.localization.models import build_network
    from opencsi.localization.train import load_checkpoint, predict

    state, cfg = load_checkpoint(path)
    model = build_network(cfg["arch"], int(cfg["in_channels"]))
    model.load_state_dict(state)
    std = Standardizer.from_dict(cfg["standardizer"])
    scaler = TargetScaler(np.asarray(cfg["target_center_m"]), float(cfg["target_scale_m"]))

    def predict_fn(x: np.ndarray) -> np.ndarray:
        return scaler.inverse(predict(model, std(_inputs(x, cfg["inputs"]))))

    return model, predict_fn
