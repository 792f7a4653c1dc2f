"""Baselines that need no network: the centroid prediction and k-nearest neighbours on sanitised features.

The paper's own baseline (the CNN trained on random inputs) is a network run:
``TrainConfig(random_inputs=True)`` in :mod:`opencsi.localization.train`.
"""

from __future__ import annotations

import numpy as np

from opencsi.localization.sanitise import knn_vectors, large_scale_features


def centroid_predict(train_position_m: np.ndarray, n_test: int) -> np.ndarray:
    """Predict the training centroid for every test row: float64 ``[n_test, 2]``, metres.

    docs/reference.md §1.4: on the paper's 8 x 500 grid the centroid gives 178 cm median error.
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

    def vectors(self, x: np.ndarray) -> np.ndarray:
        """z-scored kNN vectors float32 ``[N, D]`` of paper features ``[N, 2, 39, 4]``."""
        return ((knn_vectors(x).astype(np.float64) - self.mean_) / self.std_).astype(np.float32)

    def distances_sq(self, q: np.ndarray, chunk: int = 2048) -> np.ndarray:
        """Squared Euclidean distances float64 ``[N, L]`` from z-scored vectors to every fingerprint."""
        out = np.empty((len(q), len(self.positions_)))
        fpt = self.fingerprints_.T
        for i in range(0, len(q), chunk):
            qq = q[i : i + chunk]
            d2 = (qq.astype(np.float64) ** 2).sum(1)[:, None] + self.fp_sq_[None, :] - 2.0 * (qq @ fpt)
            out[i : i + chunk] = np.maximum(d2, 0.0)
        return out

    def predict_from_distances(self, d2: np.ndarray, k: int) -> np.ndarray:
        """Inverse-distance-weighted mean position of the ``k`` nearest (``inf`` = excluded)."""
        k = min(k, d2.shape[1])
        nn = (
            np.argpartition(d2, k - 1, axis=1)[:, :k]
            if k < d2.shape[1]
            else np.tile(np.arange(k), (len(d2), 1))
        )
        dn = np.sqrt(np.take_along_axis(d2, nn, axis=1))
        w = np.where(np.isfinite(dn), 1.0 / np.maximum(dn, 1e-6), 0.0)
        w_sum = w.sum(1, keepdims=True)
        w = np.where(w_sum > 0, w, 1.0)
        return (w[..., None] * self.positions_[nn]).sum(1) / w.sum(1, keepdims=True)

    def predict(self, x: np.ndarray, k: int | None = None, chunk: int = 2048) -> np.ndarray:
        """Positions float64 ``[N, 2]`` (metres) for paper features ``[N, 2, 39, 4]``."""
        q = self.vectors(x)
        out = np.empty((len(q), 2))
        for i in range(0, len(q), chunk):
            out[i : i + chunk] = self.predict_from_distances(self.distances_sq(q[i : i + chunk]), k or self.k)
        return out


def _quadratic_design(a: np.ndarray) -> np.ndarray:
    n, d = a.shape
    iu = np.triu_indices(d)
    quad = (a[:, :, None] * a[:, None, :])[:, iu[0], iu[1]]
    return np.concatenate([np.ones((n, 1)), a, quad], axis=1)


class LargeScaleRidge:
    """Quadratic ridge regression of position on :func:`large_scale_features` (z-scored with training
    statistics). ``lam`` is picked from ``lams`` by leave-one-line-out over the training lines (random
    folds when there are fewer than 3 lines), so it is chosen for extrapolation, not interpolation; the
    largest ``lam`` leaves little more than the intercept, the training centroid."""

    def __init__(self, lams: tuple[float, ...] = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5, 1e7)) -> None:
        self.lams = lams

    def _fit_once(self, a: np.ndarray, y: np.ndarray, lam: float) -> np.ndarray:
        d = _quadratic_design(a)
        reg = lam * np.eye(d.shape[1])
        reg[0, 0] = 0.0
        return np.linalg.solve(d.T @ d + reg, d.T @ y)

    def fit(self, x: np.ndarray, position_m: np.ndarray, line: np.ndarray) -> LargeScaleRidge:
        """Args: x float ``[N, 2, 39, 4]``; position_m ``[N, 2]``; line int ``[N]`` line of each row."""
        f = large_scale_features(x)
        self.mean_, self.std_ = f.mean(0), np.maximum(f.std(0), 1e-9)
        a = (f - self.mean_) / self.std_
        y = np.asarray(position_m, dtype=np.float64)
        folds = np.asarray(line)
        if np.unique(folds).size < 3:
            folds = np.random.default_rng(0).integers(0, 4, size=len(y))
        cv_pred = {lam: np.zeros_like(y) for lam in self.lams}
        for fold in np.unique(folds):
            te = folds == fold
            for lam in self.lams:
                w = self._fit_once(a[~te], y[~te], lam)
                cv_pred[lam][te] = _quadratic_design(a[te]) @ w
        cv_mse = {lam: float(((cv_pred[lam] - y) ** 2).sum(1).mean()) for lam in self.lams}
        self.lam_ = min(cv_mse, key=cv_mse.get)
        self.cv_pred_ = cv_pred[self.lam_]
        self.cv_mse_ = cv_mse[self.lam_]
        self.w_ = self._fit_once(a, y, self.lam_)
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        a = (large_scale_features(x) - self.mean_) / self.std_
        return _quadratic_design(a) @ self.w_


class GatedKNN:
    """kNN where the query matches a training fingerprint closely, a large-scale model elsewhere.

    The paper's CNN (and plain kNN) answer every query as if it lay between two training points; on a
    spatially disjoint test set they extrapolate a fingerprint that decorrelates within centimetres
    (docs/reference.md §4) and can end up worse than the centroid. This method asks, per query, how close (in
    feature space) its nearest training fingerprint is, and what kNN's squared error is expected to be at
    that distance. The expectation is calibrated on the *training set alone*: training locations are
    queried against the other training fingerprints with every fingerprint within ``exclusion_m`` of the
    query removed (0 m: an interpolation case like random TP; 5 cm and 50 cm: extrapolation cases like a
    hole or an unseen line). Where the expected kNN error is below the leave-one-line-out error of
    :class:`LargeScaleRidge` the kNN answer is used, elsewhere the ridge's (``blend="soft"``: weights by
    inverse expected squared error instead). ``k`` is picked among ``k_candidates`` on the 0 m cases.
    No validation or test position enters the gate.
    """

    def __init__(
        self,
        k_candidates: tuple[int, ...] = (1, 3, 5, 10),
        exclusion_m: tuple[float, ...] = (0.0, 0.05, 0.5),
        n_calibration: int = 400,
        seed: int = 0,
        blend: str = "hard",
    ) -> None:
        if blend not in ("hard", "soft"):
            raise ValueError(f"blend must be 'hard' or 'soft', got {blend!r}")
        self.k_candidates, self.exclusion_m, self.n_calibration = k_candidates, exclusion_m, n_calibration
        self.seed, self.blend = seed, blend

    def fit(
        self,
        x: np.ndarray,
        location_index: np.ndarray,
        position_m: np.ndarray,
        line: np.ndarray,
        fallback_mse_m2: float | None = None,
    ) -> GatedKNN:
        """Args as :meth:`KNNLocalizer.fit`, plus ``line`` int ``[N]`` (for the ridge's folds).

        ``fallback_mse_m2``: the expected squared error of another fallback model (for example a
        network's validation MSE); then no ridge is fitted and :meth:`predict_with` blends with that
        model's predictions."""
        self.knn_ = KNNLocalizer(1).fit(x, location_index, position_m)
        self.ridge_ = None if fallback_mse_m2 is not None else LargeScaleRidge().fit(x, position_m, line)
        rng = np.random.default_rng(self.seed)
        pos = np.asarray(position_m, dtype=np.float64)
        labels, first = np.unique(np.asarray(location_index), return_index=True)
        pick = rng.choice(len(labels), size=min(self.n_calibration, len(labels)), replace=False)
        rows = first[pick]
        dist_sq = self.knn_.distances_sq(self.knn_.vectors(x[rows]))  # [Q, L]
        space = np.linalg.norm(self.knn_.positions_[None, :, :] - pos[rows][:, None, :], axis=-1)
        masked = [np.where(space <= r + 1e-9, np.inf, dist_sq) for r in self.exclusion_m]
        med = {
            k: float(
                np.median(np.linalg.norm(self.knn_.predict_from_distances(masked[0], k) - pos[rows], axis=1))
            )
            for k in self.k_candidates
        }
        self.k = min(med, key=med.get)
        d = np.concatenate([np.sqrt(m.min(axis=1)) for m in masked])
        e = np.concatenate(
            [((self.knn_.predict_from_distances(m, self.k) - pos[rows]) ** 2).sum(1) for m in masked]
        )
        ok = np.isfinite(d) & np.isfinite(e)
        d, e = d[ok], e[ok]
        edges = np.unique(np.quantile(d, np.linspace(0, 1, 13)))
        idx = np.clip(np.searchsorted(edges, d, side="right") - 1, 0, len(edges) - 2)
        mse = np.array([e[idx == i].mean() if np.any(idx == i) else np.nan for i in range(len(edges) - 1)])
        mse = np.maximum.accumulate(np.nan_to_num(mse, nan=np.nanmax(mse)))  # non-decreasing in distance
        self.bin_edges_, self.bin_mse_ = edges, mse
        self.fallback_mse_ = self.ridge_.cv_mse_ if self.ridge_ is not None else float(fallback_mse_m2)
        return self

    def weights(self, d: np.ndarray) -> np.ndarray:
        """Weight of the kNN answer for nearest-fingerprint feature distances ``d``."""
        idx = np.clip(np.searchsorted(self.bin_edges_, d, side="right") - 1, 0, len(self.bin_mse_) - 1)
        m = self.bin_mse_[idx]
        if self.blend == "hard":
            return (m < self.fallback_mse_).astype(np.float64)
        return self.fallback_mse_ / (m + self.fallback_mse_)

    def predict(self, x: np.ndarray, chunk: int = 2048) -> np.ndarray:
        """Positions float64 ``[N, 2]`` (metres) for paper features ``[N, 2, 39, 4]``."""
        q = self.knn_.vectors(x)
        out = np.empty((len(q), 2))
        for i in range(0, len(q), chunk):
            d2 = self.knn_.distances_sq(q[i : i + chunk])
            w = self.weights(np.sqrt(d2.min(axis=1)))[:, None]
            out[i : i + chunk] = w * self.knn_.predict_from_distances(d2, self.k)
            out[i : i + chunk] += (1 - w) * self.ridge_.predict(x[i : i + chunk])
        return out

    def predict_with(self, x: np.ndarray, fallback_pred_m: np.ndarray, chunk: int = 2048) -> np.ndarray:
        """Like :meth:`predict` with another model's predictions ``[N, 2]`` as the fallback."""
        q = self.knn_.vectors(x)
        out = np.empty((len(q), 2))
        for i in range(0, len(q), chunk):
            d2 = self.knn_.distances_sq(q[i : i + chunk])
            w = self.weights(np.sqrt(d2.min(axis=1)))[:, None]
            out[i : i + chunk] = w * self.knn_.predict_from_distances(d2, self.k)
            out[i : i + chunk] += (1 - w) * fallback_pred_m[i : i + chunk]
        return out
