"""Baselines that need no network: the centroid prediction and k-nearest neighbours on sanitised features.

The paper's own baseline (the CNN trained on random inputs) is a network run:
``TrainConfig(random_inputs=True)`` in :mod:`opencsi.localization.train`.
"""

from __future__ import annotations

import numpy as np

from opencsi.localization.sanitise import knn_vectors


def centroid_predict(train_position_m: np.ndarray, n_test: int) -> np.ndarray:
    """Predict the training centroid for every test row: float64 ``[n_test, 2]``, metres.

    REFERENCE §1: on the paper's 8 x 500 grid the centroid gives 178 cm median error.
    """
    c = np.asarray(train_position_m, dtype=np.float64).mean(axis=0)
    return np.repeat(c[None, :], n_test, axis=0)


class KNNLocalizer:
    """k nearest neighbours over location fingerprints of sanitised features.

    Each training location's fingerprint is the mean over its snapshots of :func:`knn_vectors` (dB
    amplitude and cos/sin of inter-port phase differences), z-scored per dimension with training
    statistics. A query (one snapshot) takes the ``k`` nearest fingerprints (Euclidean) and returns their
    positions' inverse-distance-weighted mean.
    """

    def __init__(self, k: int = 5) -> None:
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        self.k = k

    def fit(self, x: np.ndarray, location_index: np.ndarray, position_m: np.ndarray) -> KNNLocalizer:
        """Args: x float ``[N, 2, 39, 4]`` paper features of the training snapshots; location_index int
        ``[N]`` (any labels; rows with one label form one fingerprint); position_m float ``[N, 2]``."""
        v = knn_vectors(x).astype(np.float64)
        self.mean_ = v.mean(axis=0)
        self.std_ = np.maximum(v.std(axis=0), 1e-8)
        v = (v - self.mean_) / self.std_
        labels, inv = np.unique(location_index, return_inverse=True)
        inv = inv.ravel()
        counts = np.bincount(inv, minlength=len(labels)).astype(np.float64)
        fp = np.zeros((len(labels), v.shape[1]))
        np.add.at(fp, inv, v)
        self.fingerprints_ = (fp / counts[:, None]).astype(np.float32)
        pos = np.zeros((len(labels), 2))
        np.add.at(pos, inv, np.asarray(position_m, dtype=np.float64))
        self.positions_ = pos / counts[:, None]
        self.fp_sq_ = (self.fingerprints_.astype(np.float64) ** 2).sum(axis=1)
        return self

    def predict(self, x: np.ndarray, k: int | None = None, chunk: int = 2048) -> np.ndarray:
        """Positions float64 ``[N, 2]`` (metres) for paper features ``[N, 2, 39, 4]``."""
        k = min(k or self.k, len(self.positions_))
        q_all = ((knn_vectors(x).astype(np.float64) - self.mean_) / self.std_).astype(np.float32)
        out = np.empty((len(q_all), 2))
        fpt = self.fingerprints_.T
        for i in range(0, len(q_all), chunk):
            q = q_all[i : i + chunk]
            d2 = (q.astype(np.float64) ** 2).sum(1)[:, None] + self.fp_sq_[None, :] - 2.0 * (q @ fpt)
            d2 = np.maximum(d2, 0.0)
            nn = (
                np.argpartition(d2, k - 1, axis=1)[:, :k]
                if k < d2.shape[1]
                else np.tile(np.arange(d2.shape[1]), (len(q), 1))
            )
            dn = np.sqrt(np.take_along_axis(d2, nn, axis=1))
            w = 1.0 / np.maximum(dn, 1e-6)
            out[i : i + chunk] = (w[..., None] * self.positions_[nn]).sum(1) / w.sum(1, keepdims=True)
        return out
