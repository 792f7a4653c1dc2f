"""The modified srsLTE UE's three binary files: ``ce.txt``, ``else.txt``, ``info.txt``.

All three are flat streams of little-endian float32 records appended once per 1 ms subframe
(REFERENCE.md §1, from the original cleaning script):

``ce.txt``
    one record of 11 float32 (44 bytes) per subcarrier per subframe:
    ``TTI, SC_ID, A0, P0, A1, P1, A2, P2, A3, P3, STOP`` with ``STOP = 123.0``; amplitude linear,
    phase in radians. The recordings hold 400 subcarriers (the pilot positions), or 1200.
``else.txt``
    21 float32 per subframe: ``TTI, NOISE_ESTIMATE_DBM, SNR_DB, SNR_DB_0..3, RSRP_DBM, RSRP_NEIGH,
    RSRP_DBM_0..3, RSRQ_DB, RSRQ_DB_0..3, RSSI_DBM, CFO, SYNC_ERROR``.
``info.txt``
    5 float32 per subframe: ``PCI, NOF_PRB, NOF_PORTS, NOF_RX_ANTENNAS, TTI``.

TTI counts subframes and wraps at 10240 (1024 frames x 10 subframes).

This half of the module is the writer (pure encoders of numpy arrays to bytes); the reader lives below it.
"""

from __future__ import annotations

import numpy as np

#: value in the last float of every ``ce.txt`` record (original cleaning script)
CE_STOP = np.float32(123.0)
CE_RECORD_FLOATS = 11
CE_RECORD_BYTES = CE_RECORD_FLOATS * 4
ELSE_RECORD_FLOATS = 21
INFO_RECORD_FLOATS = 5
#: TTI wraps at 1024 radio frames x 10 subframes (TS 36.211 SFN range)
TTI_MODULO = 10240
N_PORTS = 4

ELSE_FIELDS: tuple[str, ...] = (
    "TTI",
    "NOISE_ESTIMATE_DBM",
    "SNR_DB",
    "SNR_DB_0",
    "SNR_DB_1",
    "SNR_DB_2",
    "SNR_DB_3",
    "RSRP_DBM",
    "RSRP_NEIGH",
    "RSRP_DBM_0",
    "RSRP_DBM_1",
    "RSRP_DBM_2",
    "RSRP_DBM_3",
    "RSRQ_DB",
    "RSRQ_DB_0",
    "RSRQ_DB_1",
    "RSRQ_DB_2",
    "RSRQ_DB_3",
    "RSSI_DBM",
    "CFO",
    "SYNC_ERROR",
)
INFO_FIELDS: tuple[str, ...] = ("PCI", "NOF_PRB", "NOF_PORTS", "NOF_RX_ANTENNAS", "TTI")
CE_FIELDS: tuple[str, ...] = ("TTI", "SC_ID", "A0", "P0", "A1", "P1", "A2", "P2", "A3", "P3", "STOP")

_LE_F32 = np.dtype("<f4")


def encode_ce(tti: np.ndarray, csi: np.ndarray) -> bytes:
    """Encode CSI as ``ce.txt`` bytes.

    Args:
        tti: ``[n_subframes]`` integer TTI of each subframe (taken modulo 10240).
        csi: ``[n_subframes, 4, n_subcarriers]`` complex estimate per port and subcarrier.

    Returns:
        ``n_subframes * n_subcarriers`` records of 44 bytes, subframe by subframe, subcarrier ids
        ``0 .. n_subcarriers-1`` in order, amplitude ``|h|`` and phase ``angle(h)`` in radians.
    """
    csi = np.asarray(csi)
    tti = np.asarray(tti)
    if csi.ndim != 3 or csi.shape[1] != N_PORTS:
        raise ValueError(f"csi must be [n_subframes, {N_PORTS}, n_subcarriers], got shape {csi.shape}")
    if tti.shape != (csi.shape[0],):
        raise ValueError(f"tti must be [{csi.shape[0]}], got shape {tti.shape}")
    n_sf, _, n_sc = csi.shape
    rec = np.empty((n_sf, n_sc, CE_RECORD_FLOATS), dtype=_LE_F32)
    rec[:, :, 0] = (tti % TTI_MODULO)[:, None]
    rec[:, :, 1] = np.arange(n_sc, dtype=np.float32)[None, :]
    c = np.transpose(csi, (0, 2, 1))  # [n_sf, n_sc, 4]
    rec[:, :, 2:10:2] = np.abs(c)
    rec[:, :, 3:10:2] = np.angle(c)
    rec[:, :, 10] = CE_STOP
    return rec.tobytes()


def encode_else(metrics: np.ndarray) -> bytes:
    """Encode ``[n_subframes, 21]`` metrics (columns as :data:`ELSE_FIELDS`) as ``else.txt`` bytes."""
    m = np.asarray(metrics, dtype=_LE_F32)
    if m.ndim != 2 or m.shape[1] != ELSE_RECORD_FLOATS:
        raise ValueError(f"else metrics must be [n_subframes, {ELSE_RECORD_FLOATS}], got shape {m.shape}")
    return m.tobytes()


def encode_info(info: np.ndarray) -> bytes:
    """Encode ``[n_subframes, 5]`` info rows (columns as :data:`INFO_FIELDS`) as ``info.txt`` bytes."""
    m = np.asarray(info, dtype=_LE_F32)
    if m.ndim != 2 or m.shape[1] != INFO_RECORD_FLOATS:
        raise ValueError(f"info rows must be [n_subframes, {INFO_RECORD_FLOATS}], got shape {m.shape}")
    return m.tobytes()
