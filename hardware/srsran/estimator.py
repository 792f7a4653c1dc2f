"""``[channel] estimator = "srsran"``: the CSI of a map is srsRAN's own estimate of the twin's signal.

Instead of lte.py's model of srsLTE's estimator, each location's recording is made as the cross-check makes
it (:mod:`.crosscheck`): srsRAN's 4-port eNodeB signal through the twin's channel at the location (port
offsets, slow port-gain drift, a timing drift of ``[channel] timing_drift_ppm``, thermal noise at
``snr_db`` plus the EVM floor), received by ``opencsi-ue-offline`` (srsue's chain, ``[channel]
srsran_cfo_ref_mask`` as its ``phy.cfo_ref_mask``), written through the patch and read back. The result is
the same :class:`~opencsi.twin.channel.twin.Chunk` lte.py gives, so the same files, store and pipeline
follow. It needs the build (``opencsi srsran build``) and says so when it is missing; it takes about a
second of CPU per 100 subframes.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from opencsi.errors import ConfigError, RadioError
from opencsi.formats.srsfiles import ELSE_FIELDS
from opencsi.hardware.srsran import crosscheck as xc
from opencsi.hardware.srsran.build import HOW_TO_BUILD, find_build
from opencsi.twin.channel import lte

#: subframes transmitted before the requested ones: cell sync, then the MIB of the next subframe 0
LEAD_SUBFRAMES = 25


def _noise_var(twin, h_pilot: np.ndarray) -> float:
    """Per-RE noise variance of one location, as :func:`lte.noise_sigma` sets it before averaging."""
    p_rx = float(np.mean(np.abs(h_pilot[0]) ** 2))
    return twin.p_ref * 10 ** (-twin.cfg.snr_db / 10) + p_rx * 10 ** (-twin.params.evm_floor_db / 10)


def _one(build, twin, tx, p_pilot_re: float, h_full: np.ndarray, index: int, n: int, work: Path):
    """srsRAN's estimate of one location: ``(tti [n], csi [n, 4, 400], metrics [n, 21], info [n, 5])``."""
    d = twin.draws(int(index), tx.shape[0])
    port = twin.hardware.port_gain * np.exp(1j * twin.hardware.port_phase_rad)
    h_eff = h_full * port[:, None]
    t_s = np.arange(tx.shape[0]) * lte.SUBFRAME_S
    rx = xc.apply_channel(tx, h_eff, d.tau_s[0] + twin.hardware.drift_s_per_s * t_s)
    rng = twin.recording_streams(int(index))[1]
    var = _noise_var(twin, h_eff[:, lte.pilot_indices(twin.cfg.pci)]) * p_pilot_re / xc.FFT_SIZE
    g = rng.standard_normal((rx.shape[0], 2), dtype=np.float32).view(np.complex64)[:, 0]
    rx += np.float32(np.sqrt(var / 2)) * g
    run = xc.receive(build, rx, work, pci=twin.cfg.pci, cfo_ref_mask=twin.cfg.srsran_cfo_ref_mask)
    if len(run.tti) < n:
        raise RadioError(f"srsRAN's UE estimated {len(run.tti)} of {n} subframes at recording {index}")
    return run.tti[:n], run.csi[:n], run.metrics[:n], run.info[:n]


def simulate(twin, positions_m: np.ndarray, indices: np.ndarray, n_subframes: int) -> dict[str, np.ndarray]:
    """:meth:`ChannelTwin.simulate`'s arrays with srsRAN's estimator (see the module docstring): the
    fields of a :class:`~opencsi.twin.channel.twin.Chunk` by name."""
    build = find_build()
    if build is None:
        raise ConfigError(f'channel.estimator = "srsran": no srsRAN build of this patch; {HOW_TO_BUILD}')
    pos = twin.antenna_positions(positions_m)
    times_s = np.asarray(indices, dtype=np.float64) * twin.cfg.recording_interval_s
    h = twin.full_channel(pos, times_s)
    if twin.drift is not None:
        h = (h * (10 ** (twin.drift.db(times_s) / 20))[:, :, None]).astype(np.complex64)
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        tx = xc.transmit(build, Path(tmp), n_subframes + LEAD_SUBFRAMES, pci=twin.cfg.pci)
        p_pilot_re = xc.pilot_re_power(tx)
        for i, index in enumerate(indices):
            out.append(_one(build, twin, tx, p_pilot_re, h[i], int(index), n_subframes, Path(tmp) / str(i)))
    tti, csi, metrics, info = (np.stack(x) for x in zip(*out, strict=True))
    if twin.params.n_subcarriers == lte.N_SUBCARRIERS:
        csi = lte.interpolate(csi, twin.cfg.pci)
    assert metrics.shape[-1] == len(ELSE_FIELDS)
    return dict(
        location_index=np.asarray(indices, dtype=np.int64),
        position_m=pos,
        tti=tti,
        csi=csi.astype(np.complex64),
        metrics=metrics.astype(np.float32),
        info=info.astype(np.float32),
        reduced=np.zeros(tti.shape, dtype=bool),
    )
