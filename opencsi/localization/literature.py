"""The literature's localization methods the paper cites, written against the seam from their papers.

==========  ================================================================================================
name        what it is (``docs/methods.md`` says what was kept and what was adapted to 4-port LTE CSI)
==========  ================================================================================================
``horus``   Horus (Youssef and Agrawala, MobiSys 2005): per-RP Gaussian likelihood of the per-port sub-band
            powers, the likelihood-weighted average of the ``k`` most likely RPs (``k`` on validation)
``confi``   ConFi (Chen et al., IEEE Trans. Veh. Technol. 2017): a CNN on CSI amplitude images, ports as
            the image channels, subcarriers x ``window`` consecutive snapshots of one stop
``deepfi``  DeepFi (Wang et al., IEEE Trans. Veh. Technol. 2017): one autoencoder per RP (per cluster of
            RPs where there are more than ``n_clusters``), the query's reconstruction error under each
            scored as a probability, the probability-weighted average of the RPs' positions
``wknn``    weighted kNN over location fingerprints, ``k`` and the metric chosen on validation
``gp``      a Gaussian-process radio map (Ferris et al., RSS 2006): scikit-learn GP regression of the
            sub-band powers over position on a subsample of RPs, the query placed by likelihood on a grid
==========  ================================================================================================

An RP (reference point) is a training location: the snapshots of one stop.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from opencsi.localization.data import Standardizer, TargetScaler
from opencsi.localization.sanitise import AMPLITUDE_FLOOR, knn_vectors
from opencsi.localization.seam import Snapshots

K_CANDIDATES = (1, 3, 5, 10, 20)


def subband_powers_db(x: np.ndarray, n_subbands: int = 3) -> np.ndarray:
    """Mean power (dB) of each port over ``n_subbands`` contiguous groups of the 39 points: float64
    ``[N, 4 * n_subbands]``; the band-power analogue of an access point's RSS, invariant to the common
    phase and the timing offset."""
    a = np.maximum(np.asarray(x, dtype=np.float64)[:, 0], AMPLITUDE_FLOOR)  # [N, 39, 4]
    groups = np.array_split(np.arange(a.shape[1]), n_subbands)
    pw = np.stack([(a[:, g, :] ** 2).mean(axis=1) for g in groups], axis=1)  # [N, B, 4]
    return (10.0 * np.log10(pw)).reshape(len(a), -1)


def _rp_table(location_id: np.ndarray, position_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(labels [L], inverse [N], RP positions [L, 2]) of the rows' locations."""
    labels, inv = np.unique(location_id, return_inverse=True)
    inv = inv.ravel()
    cnt = np.bincount(inv, minlength=len(labels)).astype(np.float64)
    pos = np.zeros((len(labels), 2))
    np.add.at(pos, inv, np.asarray(position_m, dtype=np.float64))
    return labels, inv, pos / cnt[:, None]


def _top_k_average(score: np.ndarray, positions_m: np.ndarray, k: int) -> np.ndarray:
    """Weighted average of the positions of the ``k`` best-scoring RPs, weights ``softmax(score)``
    (``score`` a log-likelihood ``[N, L]``)."""
    k = min(k, score.shape[1])
    top = np.argpartition(-score, k - 1, axis=1)[:, :k]
    s = np.take_along_axis(score, top, axis=1)
    w = np.exp(s - s.max(axis=1, keepdims=True))
    w /= w.sum(axis=1, keepdims=True)
    return (w[..., None] * positions_m[top]).sum(axis=1)


def _pick_k(score_fn, validation: Snapshots, positions_m, candidates) -> tuple[int, float]:
    if not len(validation):
        return candidates[0], float("nan")
    score = score_fn(validation.features)
    med = {
        k: float(
            np.median(np.linalg.norm(_top_k_average(score, positions_m, k) - validation.labels(), axis=1))
        )
        for k in candidates
    }
    best = min(med, key=med.get)
    return best, med[best]


class Horus:
    """Horus-style probabilistic fingerprinting.

    Each RP's distribution of the per-port sub-band powers (:func:`subband_powers_db`) is an independent
    Gaussian per dimension, its variance shrunk towards the pooled within-RP variance
    (``prior_snapshots`` pseudo-snapshots; an RP has few snapshots); a query's log-likelihood under each RP
    ranks them and the ``k`` most likely are averaged, weighted by their likelihood (Horus's "centre of
    mass" refinement). ``k`` is picked on the validation set.
    """

    deterministic = True

    def __init__(
        self, n_subbands: int = 3, k_candidates: tuple[int, ...] = K_CANDIDATES, prior_snapshots: float = 4.0
    ) -> None:
        if n_subbands < 1 or n_subbands > 39:
            raise ValueError(f"n_subbands must be in 1..39, got {n_subbands}")
        self.n_subbands, self.k_candidates, self.prior = int(n_subbands), tuple(k_candidates), prior_snapshots

    def fit(self, train: Snapshots, validation: Snapshots) -> Horus:
        f = subband_powers_db(train.features, self.n_subbands)
        _, inv, self.rp_pos_ = _rp_table(train.location_id, train.labels())
        n_rp = len(self.rp_pos_)
        cnt = np.bincount(inv, minlength=n_rp).astype(np.float64)[:, None]
        s1 = np.zeros((n_rp, f.shape[1]))
        s2 = np.zeros_like(s1)
        np.add.at(s1, inv, f)
        np.add.at(s2, inv, f**2)
        self.mean_ = s1 / cnt
        ss = np.maximum(s2 - cnt * self.mean_**2, 0.0)
        pooled = ss.sum(0) / max(float(cnt.sum() - n_rp), 1.0) + 1e-6
        self.var_ = (ss + self.prior * pooled) / (cnt - 1.0 + self.prior)
        self.k_, val = _pick_k(self.log_likelihood, validation, self.rp_pos_, self.k_candidates)
        self.chosen_ = {"k": self.k_, "val_median_m": val, "n_rp": n_rp}
        return self

    def log_likelihood(self, x: np.ndarray, chunk: int = 1024) -> np.ndarray:
        """float64 ``[N, L]`` log-likelihood of each query under each RP's Gaussian."""
        f = subband_powers_db(x, self.n_subbands)
        inv_var = 1.0 / self.var_
        const = -0.5 * np.log(self.var_).sum(1)
        # sum_d (f - mu)^2 / var = f^2 . iv - 2 f . (mu iv) + sum mu^2 iv
        a, b, c = inv_var.T, (self.mean_ * inv_var).T, (self.mean_**2 * inv_var).sum(1)
        out = np.empty((len(f), len(self.mean_)))
        for i in range(0, len(f), chunk):
            q = f[i : i + chunk]
            out[i : i + chunk] = const - 0.5 * ((q**2) @ a - 2.0 * q @ b + c)
        return out

    def predict(self, features: Snapshots) -> np.ndarray:
        return _top_k_average(self.log_likelihood(features.features), self.rp_pos_, self.k_)


class WeightedKNN:
    """Weighted kNN over location fingerprints of sanitised features (dB amplitude, cos/sin of the
    inter-port phase differences; z-scored), inverse-distance weights; ``k`` and the metric
    (``euclidean``, ``manhattan``, ``cosine``) are the pair with the smallest median validation error."""

    deterministic = True

    def __init__(
        self,
        k_candidates: tuple[int, ...] = K_CANDIDATES,
        metrics: tuple[str, ...] = ("euclidean", "manhattan", "cosine"),
    ) -> None:
        unknown = set(metrics) - {"euclidean", "manhattan", "cosine"}
        if unknown or not metrics:
            raise ValueError(f"metrics must be among euclidean, manhattan, cosine, got {metrics!r}")
        self.k_candidates, self.metrics = tuple(int(k) for k in k_candidates), tuple(metrics)

    def _vectors(self, x: np.ndarray) -> np.ndarray:
        return (knn_vectors(x).astype(np.float64) - self.mu_) / self.sd_

    def fit(self, train: Snapshots, validation: Snapshots) -> WeightedKNN:
        # scikit-learn/SciPy: only the method that uses it loads it
        from sklearn.neighbors import NearestNeighbors

        v = knn_vectors(train.features).astype(np.float64)
        self.mu_, self.sd_ = v.mean(0), np.maximum(v.std(0), 1e-8)
        v = (v - self.mu_) / self.sd_
        _, inv, self.pos_ = _rp_table(train.location_id, train.labels())
        fp = np.zeros((len(self.pos_), v.shape[1]))
        np.add.at(fp, inv, v)
        fp /= np.bincount(inv, minlength=len(self.pos_))[:, None]
        self.fp_ = fp
        ks = [min(k, len(fp)) for k in self.k_candidates]
        best = (float("inf"), ks[0], self.metrics[0])
        if len(validation):
            val_v = self._vectors(validation.features)
            for metric in self.metrics:
                nn = NearestNeighbors(n_neighbors=max(ks), metric=metric).fit(fp)
                d, idx = nn.kneighbors(val_v)  # one search per metric, every k from it
                for k in ks:
                    pred = self._weighted(d[:, :k], idx[:, :k])
                    e = float(np.median(np.linalg.norm(pred - validation.labels(), axis=1)))
                    if e < best[0]:
                        best = (e, k, metric)
        _, self.k_, self.metric_ = best
        self.nn_ = NearestNeighbors(n_neighbors=self.k_, metric=self.metric_).fit(fp)
        self.chosen_ = {"k": self.k_, "metric": self.metric_, "val_median_m": best[0]}
        return self

    def _weighted(self, d: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Inverse-distance weights; a query at distance 0 from fingerprints takes their mean."""
        zero = d <= 1e-12
        w = np.where(zero.any(1, keepdims=True), zero.astype(np.float64), 1.0 / np.maximum(d, 1e-12))
        return (w[..., None] * self.pos_[idx]).sum(1) / w.sum(1, keepdims=True)

    def predict(self, features: Snapshots) -> np.ndarray:
        d, idx = self.nn_.kneighbors(self._vectors(features.features))
        return self._weighted(d, idx)


class GaussianProcess:
    """A Gaussian-process radio map: the sub-band powers (:func:`subband_powers_db`) as a function of
    position, one scikit-learn ``GaussianProcessRegressor`` (RBF + white noise, hyper-parameters by
    marginal likelihood) on the location means of at most ``max_rps`` RPs (a random subsample: a GP is
    cubic in its points). A query is scored on a grid of candidate positions ``grid_step_m`` apart over
    the training area with the GP's mean and variance plus the within-RP snapshot variance, and placed at
    the likelihood-weighted mean of the ``k`` best candidates (``k`` on validation). Between RPs this
    interpolates the map, which is what the spacing experiment asks of a method.
    """

    deterministic = True

    def __init__(
        self,
        n_subbands: int = 3,
        max_rps: int = 600,
        grid_step_m: float = 0.05,
        k_candidates: tuple[int, ...] = (1, 5, 20, 50),
        seed: int = 0,
    ) -> None:
        if max_rps < 10 or grid_step_m <= 0:
            raise ValueError(f"need max_rps >= 10 and grid_step_m > 0, got {max_rps}, {grid_step_m}")
        self.n_subbands, self.max_rps, self.grid_step_m = int(n_subbands), int(max_rps), float(grid_step_m)
        self.k_candidates, self.seed = tuple(k_candidates), int(seed)

    def fit(self, train: Snapshots, validation: Snapshots) -> GaussianProcess:
        # scikit-learn/SciPy: only the method that uses it loads it
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        f = subband_powers_db(train.features, self.n_subbands)
        _, inv, pos = _rp_table(train.location_id, train.labels())
        cnt = np.bincount(inv, minlength=len(pos)).astype(np.float64)[:, None]
        mean = np.zeros((len(pos), f.shape[1]))
        np.add.at(mean, inv, f)
        mean /= cnt
        self.snap_var_ = ((f - mean[inv]) ** 2).sum(0) / max(len(f) - len(pos), 1) + 1e-6
        self.f_mu_, self.f_sd_ = mean.mean(0), np.maximum(mean.std(0), 1e-6)
        rng = np.random.default_rng(self.seed)
        pick = rng.choice(len(pos), size=min(self.max_rps, len(pos)), replace=False)
        kernel = ConstantKernel(1.0, (1e-2, 1e2)) * RBF(0.3, (0.01, 5.0)) + WhiteKernel(0.1, (1e-4, 1.0))
        self.gp_ = GaussianProcessRegressor(kernel, normalize_y=False, random_state=self.seed)
        self.gp_.fit(pos[pick], (mean[pick] - self.f_mu_) / self.f_sd_)
        lo, hi = pos.min(0), pos.max(0)
        gx = np.arange(lo[0], hi[0] + 1e-9, self.grid_step_m)
        gy = np.arange(lo[1], hi[1] + 1e-9, self.grid_step_m)
        self.grid_m_ = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
        mu, sd = self.gp_.predict(self.grid_m_, return_std=True)
        sd = np.asarray(sd).reshape(len(self.grid_m_), -1)
        self.grid_mean_ = mu * self.f_sd_ + self.f_mu_  # [G, D] dB
        self.grid_var_ = (sd * self.f_sd_) ** 2 + self.snap_var_  # [G, D]
        self.k_, val = _pick_k(self.log_likelihood, validation, self.grid_m_, self.k_candidates)
        self.chosen_ = {
            "k": self.k_,
            "val_median_m": val,
            "kernel": str(self.gp_.kernel_),
            "n_rp_fitted": int(len(pick)),
            "n_grid": int(len(self.grid_m_)),
        }
        return self

    def log_likelihood(self, x: np.ndarray, chunk: int = 512) -> np.ndarray:
        f = subband_powers_db(x, self.n_subbands)
        iv = 1.0 / self.grid_var_
        const = -0.5 * np.log(self.grid_var_).sum(1)
        a, b, c = iv.T, (self.grid_mean_ * iv).T, (self.grid_mean_**2 * iv).sum(1)
        out = np.empty((len(f), len(self.grid_m_)))
        for i in range(0, len(f), chunk):
            q = f[i : i + chunk]
            out[i : i + chunk] = const - 0.5 * ((q**2) @ a - 2.0 * q @ b + c)
        return out

    def predict(self, features: Snapshots) -> np.ndarray:
        return _top_k_average(self.log_likelihood(features.features), self.grid_m_, self.k_)


def consecutive_windows(location_id: np.ndarray, snapshot_id: np.ndarray, window: int) -> np.ndarray:
    """int64 ``[N, window]`` rows: each row followed by the next ``window - 1`` snapshots of its location
    in recording order (wrapping round within the location; a location with fewer snapshots repeats)."""
    n = len(location_id)
    order = np.lexsort((snapshot_id, location_id))
    loc = location_id[order]
    starts = np.flatnonzero(np.concatenate([[True], loc[1:] != loc[:-1]]))
    counts = np.diff(np.concatenate([starts, [n]]))
    start_of = np.repeat(starts, counts)
    count_of = np.repeat(counts, counts)
    rank = np.arange(n) - start_of
    out = np.empty((n, window), dtype=np.int64)
    for j in range(window):
        out[order, j] = order[start_of + (rank + j) % count_of]
    return out


def confi_images(x: np.ndarray, location_id, snapshot_id, window: int) -> np.ndarray:
    """float32 ``[N, 4, 39, window]`` amplitude images (dB): ports as channels, subcarrier points x
    consecutive snapshots of the same stop."""
    amp_db = 20.0 * np.log10(np.maximum(np.asarray(x, np.float32)[:, 0], AMPLITUDE_FLOOR))  # [N, 39, 4]
    rows = consecutive_windows(np.asarray(location_id), np.asarray(snapshot_id), window)
    return np.ascontiguousarray(amp_db[rows].transpose(0, 3, 2, 1), dtype=np.float32)


def _confi_net(window: int):
    # torch: loaded when a network method builds or trains
    from torch import nn

    # widths 16-32-32: about 4 MFLOP forward per sample at window 5, the paper CNN's cost order
    return nn.Sequential(
        nn.Conv2d(4, 16, 3, padding=1),
        nn.BatchNorm2d(16),
        nn.ReLU(),
        nn.Conv2d(16, 32, 3, padding=1),
        nn.BatchNorm2d(32),
        nn.ReLU(),
        nn.MaxPool2d((2, 1)),
        nn.Conv2d(32, 32, 3, padding=1),
        nn.BatchNorm2d(32),
        nn.ReLU(),
        nn.AdaptiveAvgPool2d((4, 1)),
        nn.Flatten(),
        nn.Linear(128, 128),
        nn.ReLU(),
        nn.Linear(128, 2),
    )


class ConFi:
    """ConFi-style CNN on CSI amplitude images stacked over ``window`` consecutive snapshots of one stop
    (the time window the OpenCSI paper chose not to use): ports as the image channels (ConFi's antennas
    as RGB), 39 points x ``window`` snapshots; three convolution layers, regression of (x, y) trained
    with early stopping on the validation set (:func:`opencsi.localization.train.fit`)."""

    def __init__(self, seed: int = 0, train: Any = None, window: int = 5, lr: float = 1e-3) -> None:
        # torch: loaded when a network method builds or trains
        from opencsi.localization.train import TrainConfig

        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.seed, self.window = int(seed), int(window)
        self.cfg = replace(train if train is not None else TrainConfig(), lr=lr)

    def _images(self, s: Snapshots) -> np.ndarray:
        return self.std_(confi_images(s.features, s.location_id, s.snapshot_id, self.window))

    def fit(self, train: Snapshots, validation: Snapshots) -> ConFi:
        # torch: loaded when a network method builds or trains
        import torch

        from opencsi.localization.train import fit

        raw = confi_images(train.features, train.location_id, train.snapshot_id, self.window)
        self.std_ = Standardizer.fit(raw)
        self.scaler_ = TargetScaler.fit(train.labels())
        torch.manual_seed(self.seed)
        res = fit(
            _confi_net(self.window),
            self.std_(raw),
            self.scaler_.forward(train.labels()),
            self._images(validation),
            self.scaler_.forward(validation.labels()),
            self.cfg,
            self.seed,
        )
        self.model_, self.history_ = res.model, res.history()
        self.chosen_ = {"window": self.window, "lr": self.cfg.lr}
        return self

    def predict(self, features: Snapshots) -> np.ndarray:
        # torch: loaded when a network method builds or trains
        from opencsi.localization.train import predict

        return self.scaler_.inverse(predict(self.model_, self._images(features), device=self.cfg.device))


class DeepFi:
    """DeepFi-style fingerprinting by per-RP reconstruction.

    DeepFi trains one deep autoencoder per RP on its CSI amplitudes; a query is reconstructed by every
    RP's network and RP ``i`` gets probability ``exp(-e_i / (lam * s))`` from its reconstruction error
    ``e_i`` (``s`` the errors' spread over RPs), and the position is the probability-weighted average of
    the most probable RPs. With thousands of 1-cm RPs that is thousands of networks, so RPs are grouped
    into ``n_clusters`` spatial clusters (k-means on position) when there are more, one autoencoder per
    cluster at the cluster's mean position; maps with at most ``n_clusters`` RPs get one per RP, as the
    paper. Inputs: dB amplitudes of the 4 ports x 39 points, z-scored; autoencoders 156-64-16-64-156
    trained together (full batch, Adam, ``steps``). ``k`` is picked on validation.
    """

    def __init__(
        self,
        seed: int = 0,
        n_clusters: int = 64,
        steps: int = 200,
        lam: float = 0.5,
        k_candidates: tuple[int, ...] = (1, 3, 5, 10),
    ) -> None:
        if n_clusters < 2 or steps < 1 or lam <= 0:
            raise ValueError(f"need n_clusters >= 2, steps >= 1, lam > 0; got {n_clusters}, {steps}, {lam}")
        self.seed, self.n_clusters, self.steps, self.lam = int(seed), int(n_clusters), int(steps), float(lam)
        self.k_candidates = tuple(k_candidates)

    def _amp(self, x: np.ndarray) -> np.ndarray:
        a = 20.0 * np.log10(np.maximum(np.asarray(x, np.float32)[:, 0], AMPLITUDE_FLOOR)).reshape(len(x), -1)
        return ((a - self.mu_) / self.sd_).astype(np.float32)

    def fit(self, train: Snapshots, validation: Snapshots) -> DeepFi:
        # torch: loaded when a network method builds or trains
        import torch

        a = 20.0 * np.log10(np.maximum(train.features[:, 0], AMPLITUDE_FLOOR)).reshape(len(train), -1)
        self.mu_, self.sd_ = a.mean(0), np.maximum(a.std(0), 1e-6)
        x = self._amp(train.features)
        _, inv, pos = _rp_table(train.location_id, train.labels())
        if len(pos) <= self.n_clusters:
            cluster_of_rp = np.arange(len(pos))
        else:
            # scikit-learn/SciPy: only the method that uses it loads it
            from scipy.cluster.vq import kmeans2

            _, cluster_of_rp = kmeans2(pos, self.n_clusters, minit="++", seed=self.seed)
        used, cluster_of_rp = np.unique(cluster_of_rp, return_inverse=True)
        n_c = len(used)
        cl = cluster_of_rp[inv]
        centre = np.zeros((n_c, 2))
        np.add.at(centre, cluster_of_rp, pos)
        self.centre_m_ = centre / np.bincount(cluster_of_rp, minlength=n_c)[:, None]
        torch.manual_seed(self.seed)
        d, h1, h2 = x.shape[1], 64, 16

        def p(*shape):
            return torch.nn.Parameter(torch.randn(*shape) / np.sqrt(shape[-2]))

        self.w_ = [p(n_c, d, h1), p(n_c, h1, h2), p(n_c, h2, h1), p(n_c, h1, d)]
        self.b_ = [torch.nn.Parameter(torch.zeros(n_c, 1, k)) for k in (h1, h2, h1, d)]
        opt = torch.optim.Adam([*self.w_, *self.b_], lr=1e-3)
        # each cluster's samples, padded to the largest cluster with a mask
        counts = np.bincount(cl, minlength=n_c)
        m = int(counts.max())
        idx = np.zeros((n_c, m), dtype=np.int64)
        mask = np.zeros((n_c, m), dtype=np.float32)
        for c in range(n_c):
            r = np.flatnonzero(cl == c)
            idx[c, : len(r)], mask[c, : len(r)] = r, 1.0
        xb = torch.from_numpy(x[idx])  # [C, M, D]
        mk = torch.from_numpy(mask)[..., None]
        for _ in range(self.steps):
            err = ((self._forward(xb) - xb) ** 2 * mk).sum() / mk.sum() / d
            opt.zero_grad(set_to_none=True)
            err.backward()
            opt.step()
        self.history_ = {"final_reconstruction_mse": float(err.detach())}
        self.k_, val = _pick_k(self.score, validation, self.centre_m_, self.k_candidates)
        self.chosen_ = {"k": self.k_, "val_median_m": val, "n_autoencoders": n_c}
        return self

    def _forward(self, xb):
        # torch: loaded when a network method builds or trains
        import torch

        h = xb
        for i, (w, b) in enumerate(zip(self.w_, self.b_, strict=True)):
            h = torch.bmm(h, w) + b
            if i < 3:
                h = torch.tanh(h)
        return h

    def score(self, x: np.ndarray, chunk: int = 512) -> np.ndarray:
        """float64 ``[N, C]`` log-probability (up to a constant) of each query under each autoencoder."""
        # torch: loaded when a network method builds or trains
        import torch

        q = self._amp(x)
        n_c = self.w_[0].shape[0]
        out = np.empty((len(q), n_c))
        with torch.no_grad():
            for i in range(0, len(q), chunk):
                qb = torch.from_numpy(q[i : i + chunk])[None].expand(n_c, -1, -1).contiguous()
                e = ((self._forward(qb) - qb) ** 2).mean(-1).T.numpy()  # [n, C]
                s = np.maximum(e.std(axis=1, keepdims=True), 1e-9)
                out[i : i + chunk] = -e / (self.lam * s)
        return out

    def predict(self, features: Snapshots) -> np.ndarray:
        return _top_k_average(self.score(features.features), self.centre_m_, self.k_)
