"""Localization methods by name, each trained on training rows and predicting test rows.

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
================  ==========================================================================================

Every method is also evaluated with its predictions averaged over each test location's snapshots (the
rig records hundreds at every stop); results name that variant ``<method>+avg``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from opencsi.localization.data import FeatureSet, Standardizer, TargetScaler

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MethodSpec:
    """How a method is built: ``kind`` network | centroid | knn; for networks the architecture, the input
    features (``paper`` or ``invariant``) and whether inputs are random."""

    name: str
    kind: str
    arch: str = "paper-cnn"
    inputs: str = "paper"
    random_inputs: bool = False
    #: learning rate of the project's own methods (the paper's methods take the experiment's paper lr)
    own_lr: float | None = None


METHODS: dict[str, MethodSpec] = {
    "paper-cnn": MethodSpec("paper-cnn", "network"),
    "random-input": MethodSpec("random-input", "network", random_inputs=True),
    "centroid": MethodSpec("centroid", "centroid"),
    "knn": MethodSpec("knn", "knn"),
    "inv-cnn": MethodSpec("inv-cnn", "network", inputs="invariant", own_lr=1e-3),
    "inv-mlp": MethodSpec("inv-mlp", "network", arch="mlp", inputs="invariant", own_lr=1e-3),
    "large-scale": MethodSpec("large-scale", "ridge"),
    "gated-knn": MethodSpec("gated-knn", "gated-knn"),
}

KNN_CANDIDATES = (1, 3, 5, 10, 20)


def method_spec(name: str) -> MethodSpec:
    try:
        return METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; known: {sorted(METHODS)}") from None


def _inputs(x: np.ndarray, kind: str) -> np.ndarray:
    if kind == "paper":
        return x
    if kind == "invariant":
        from opencsi.localization.sanitise import invariant_features

        return invariant_features(x)
    raise ValueError(f"unknown input kind {kind!r}")


@dataclass
class MethodOutput:
    """Predictions of one method for the test rows: ``pred_m`` float64 ``[n_test, 2]`` metres, plus the
    training history (networks), the chosen hyper-parameters and, when asked, the model and its config."""

    pred_m: np.ndarray
    history: dict[str, Any]
    chosen: dict[str, Any]
    model: Any = None
    checkpoint_config: dict[str, Any] | None = None


def run_method(
    name: str,
    fs: FeatureSet,
    train_rows: np.ndarray,
    val_rows: np.ndarray,
    test_rows: np.ndarray,
    seed: int,
    train_cfg,
    keep_model: bool = False,
) -> MethodOutput:
    """Train method ``name`` on ``train_rows`` (early stopping / selection on ``val_rows``) and predict
    ``test_rows`` of ``fs``.

    Args:
        train_cfg: a :class:`~opencsi.localization.train.TrainConfig` (its lr is replaced by the method's
            own lr for the project's methods).
    """
    spec = method_spec(name)
    pos = fs.position_m
    if spec.kind == "centroid":
        from opencsi.localization.baselines import centroid_predict

        return MethodOutput(centroid_predict(pos[train_rows], len(test_rows)), {}, {})
    if spec.kind == "knn":
        from opencsi.localization.baselines import KNNLocalizer

        knn = KNNLocalizer().fit(fs.features[train_rows], fs.location_id[train_rows], pos[train_rows])
        best_k, best_err = KNN_CANDIDATES[0], np.inf
        if len(val_rows):
            for k in KNN_CANDIDATES:
                e = float(
                    np.median(np.linalg.norm(knn.predict(fs.features[val_rows], k) - pos[val_rows], axis=1))
                )
                if e < best_err:
                    best_k, best_err = k, e
        return MethodOutput(
            knn.predict(fs.features[test_rows], best_k), {}, {"k": best_k, "val_median_m": best_err}
        )
    if spec.kind in ("ridge", "gated-knn"):
        from opencsi.localization.baselines import GatedKNN, LargeScaleRidge

        locs = fs.locations()
        line = locs.line[locs.row_index[train_rows]]
        if spec.kind == "ridge":
            r = LargeScaleRidge().fit(fs.features[train_rows], pos[train_rows], line)
            return MethodOutput(
                r.predict(fs.features[test_rows]), {}, {"lam": r.lam_, "cv_mse_m2": r.cv_mse_}
            )
        g = GatedKNN(seed=seed).fit(
            fs.features[train_rows], fs.location_id[train_rows], pos[train_rows], line
        )
        chosen = {
            "k": g.k,
            "lam": g.ridge_.lam_,
            "fallback_mse_m2": g.fallback_mse_,
            "bin_mse_m2": g.bin_mse_.tolist(),
            "bin_edges": g.bin_edges_.tolist(),
        }
        return MethodOutput(g.predict(fs.features[test_rows]), {}, chosen)
    import torch

    from opencsi.localization.models import build_network
    from opencsi.localization.train import fit, predict

    cfg = train_cfg
    if spec.own_lr is not None:
        cfg = replace(cfg, lr=spec.own_lr)
    if spec.random_inputs:
        cfg = replace(cfg, random_inputs=True)
    x_train = _inputs(fs.features[train_rows], spec.inputs)
    std = Standardizer.fit(x_train)
    scaler = TargetScaler.fit(pos[train_rows])
    torch.manual_seed(seed)
    model = build_network(spec.arch, x_train.shape[1])
    res = fit(
        model,
        std(x_train),
        scaler.forward(pos[train_rows]),
        std(_inputs(fs.features[val_rows], spec.inputs)),
        scaler.forward(pos[val_rows]),
        cfg,
        seed,
    )
    out = predict(
        res.model,
        std(_inputs(fs.features[test_rows], spec.inputs)),
        device=cfg.device,
        random_inputs=cfg.random_inputs,
        seed=seed + 3,
    )
    hist = res.history()
    ck = None
    if keep_model:
        from opencsi.localization.train import config_dict

        ck = {
            "method": name,
            "arch": spec.arch,
            "inputs": spec.inputs,
            "in_channels": int(x_train.shape[1]),
            "train": config_dict(cfg),
            "seed": seed,
            "standardizer": std.to_dict(),
            "target_center_m": scaler.center_m.tolist(),
            "target_scale_m": scaler.scale_m,
        }
    return MethodOutput(
        scaler.inverse(out),
        hist,
        {"lr": cfg.lr, "weight_decay": cfg.weight_decay},
        model=res.model if keep_model else None,
        checkpoint_config=ck,
    )


def load_model(path):
    """Rebuild a network and its input pipeline from a checkpoint (loaded with ``weights_only=True``).

    Returns ``(model, predict_fn)`` where ``predict_fn(features [N, 2, 39, 4]) -> position_m [N, 2]``.
    """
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
