"""Features invariant to the random common phase and the timing slope of each snapshot (REFERENCE §3).

The measured phase of port p at point k is ``arg H_p(k) + phi0(t) - 2 pi k df tau(t)`` plus a fixed
per-port offset; phi0 and tau are common to the four ports, so the phase *differences between ports* are
free of both. Taking their cosine and sine also removes the 2 pi ambiguities that unwrapping leaves
between ports. Amplitude is kept in dB (the paper's plots take 20 log10).
"""

from __future__ import annotations

import numpy as np

#: floor on linear amplitude before the log, so a zero (dropped) point gives a finite value
AMPLITUDE_FLOOR = 1e-12


def invariant_features(x: np.ndarray) -> np.ndarray:
    """Sanitised features float32 ``[N, 3, 39, 4]`` from paper features float ``[N, 2, 39, 4]``.

    Channel 0: amplitude, dB (``20 log10``); channel 1: ``cos(phi_p - phi_0)``; channel 2:
    ``sin(phi_p - phi_0)`` (port 0's column is 1 and 0; z-scoring makes it 0).
    """
    x = np.asarray(x, dtype=np.float32)
    amp_db = 20.0 * np.log10(np.maximum(x[:, 0], AMPLITUDE_FLOOR))
    dphi = x[:, 1] - x[:, 1, :, :1]
    return np.stack([amp_db, np.cos(dphi), np.sin(dphi)], axis=1).astype(np.float32)


def knn_vectors(x: np.ndarray) -> np.ndarray:
    """Flat float32 ``[N, 3 * 39 * 3]`` vectors for kNN: dB amplitude of the 4 ports and cos/sin of the
    three inter-port phase differences (port 0's constant columns left out)."""
    f = invariant_features(x)
    return np.concatenate([f[:, 0].reshape(len(f), -1), f[:, 1:, :, 1:].reshape(len(f), -1)], axis=1)
