"""srsRAN's own downlink estimator beside the twin's model of it (``twin/channel/lte.py``), offline.

For each location of a set, at each SNR:

1. **Transmit.** ``opencsi-enbtx`` (srsRAN's ``srsran_enb_dl`` with 4 ports: PSS/SSS, CRS, PBCH, PCFICH)
   makes the idle cell's baseband, ``[subframes, 4, 23040]`` at 23.04 Msps for 100 PRB.
2. **Channel.** Each port's signal goes through the twin's channel at the location, port offsets of the
   twin's :class:`~opencsi.twin.channel.lte.Hardware` included, applied per OFDM symbol in the frequency
   domain (exact for paths shorter than the cyclic prefix: 4.7 us, about 1.4 km; the indoor paths are a
   few tens of ns); a timing offset drifting by ``drift_ppm`` (a delay applied the same way, so a
   circular shift inside the cyclic prefix), a carrier offset ``cfo_hz`` rotating the summed signal, and
   white Gaussian noise at ``snr_db`` per resource element relative to port 0's mean pilot power at the
   survey-area centre, the reference of ``[channel] snr_db``.
3. **Receive.** ``opencsi-ue-offline`` runs srsue's chain (cell sync, MIB, ``srsran_ue_dl`` with
   ``srsran_chest_dl`` at srsue's defaults) and writes ``ce.txt``/``else.txt``/``info.txt`` through the
   patch; they are read back with this project's parser.
4. **Model.** ``lte.estimate`` of the same channel (same port offsets, SNR, no EVM floor, no faults).

Both estimates and the truth are compared per subframe after removing what no fingerprint keeps (a common
complex gain and a common delay of the four ports, :func:`align`): srsRAN's error against the truth,
lte.py's error against the truth (the noise model), and the noiseless model against srsRAN's noiseless
estimate (the deterministic part: smoothing, band edges, port averaging).
"""

from __future__ import annotations

import dataclasses
import logging
import subprocess
from pathlib import Path

import numpy as np

from opencsi.formats.srsfiles import assemble_csi, parse_ce, parse_else, parse_info
from opencsi.hardware.srsran.build import Build
from opencsi.twin.channel import lte

log = logging.getLogger(__name__)

#: 100 PRB: srsRAN's FFT size and subframe length at 23.04 Msps (srsran_symbol_sz, SRSRAN_SF_LEN_PRB)
FFT_SIZE = 1536
SF_LEN = 23040
#: cyclic prefix lengths at 1536 points: 160 and 144 samples of 2048 scaled (TS 36.211 Table 6.12-1)
CP_FIRST, CP_OTHER = 120, 108
SYMBOLS_PER_SLOT = 7


def symbol_starts() -> np.ndarray:
    """``[14]`` first sample (after the cyclic prefix) of each OFDM symbol of a subframe."""
    starts, pos = [], 0
    for _slot in range(2):
        for s in range(SYMBOLS_PER_SLOT):
            pos += CP_FIRST if s == 0 else CP_OTHER
            starts.append(pos)
            pos += FFT_SIZE
    return np.array(starts)


def subcarrier_bins() -> np.ndarray:
    """``[1200]`` FFT bins (numpy order) of subcarriers ``k = -600..-1, 1..600`` (TS 36.211 §6.12)."""
    k = np.concatenate([np.arange(-600, 0), np.arange(1, 601)])
    return k % FFT_SIZE


def apply_channel(tx: np.ndarray, h: np.ndarray, delay_s: np.ndarray) -> np.ndarray:
    """Sum over ports of each port's signal through its channel, per OFDM symbol in frequency.

    Args:
        tx: ``[T, P, 23040]`` complex64 transmitted subframes.
        h: ``[P, 1200]`` complex channel of each port at subcarriers ``-600..600`` (no DC).
        delay_s: ``[T]`` timing offset of each subframe (applied as ``exp(-j 2 pi f tau)``).

    Returns:
        ``[T * 23040]`` complex64 received samples (one antenna), cyclic prefixes rebuilt.
    """
    T, P, _ = tx.shape
    bins = subcarrier_bins()
    f_hz = lte.subcarrier_offsets_hz()
    out = np.zeros((T, SF_LEN), dtype=np.complex64)
    starts = symbol_starts()
    ramp = np.exp(-2j * np.pi * f_hz[None, :] * delay_s[:, None])  # [T, 1200]
    for i, s in enumerate(starts):
        cp = CP_FIRST if i % SYMBOLS_PER_SLOT == 0 else CP_OTHER
        X = np.fft.fft(tx[:, :, s : s + FFT_SIZE], axis=-1)  # [T, P, N]
        Y = np.zeros((T, FFT_SIZE), dtype=np.complex128)
        Y[:, bins] = np.einsum("tpk,pk->tk", X[:, :, bins], h) * ramp
        y = np.fft.ifft(Y, axis=-1)
        out[:, s : s + FFT_SIZE] = y
        out[:, s - cp : s] = y[:, FFT_SIZE - cp :]
    return out.reshape(-1)


def pilot_re_power(tx: np.ndarray) -> float:
    """Mean ``|X|^2`` of port 0's CRS resource elements in numpy's FFT of symbol 0 (a constant-modulus
    QPSK sequence: TS 36.211 §6.10.1.1), over the transmitted subframes."""
    s0 = symbol_starts()[0]
    X = np.fft.fft(tx[:, 0, s0 : s0 + FFT_SIZE], axis=-1)[:, subcarrier_bins()]
    p = np.abs(X) ** 2
    return float(np.mean(p[p > 0.25 * p.max()]))


def align(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``ref`` with the common complex gain and delay that best match ``est``, per subframe.

    ``est, ref [T, 4, K]`` on the pilot comb (uniform in frequency apart from the DC gap, which the delay
    fit ignores). The delay is the phase slope of ``est conj(ref)`` between neighbouring pilots summed over
    ports; the gain is the least-squares complex scalar over the four ports.
    """
    c = est * np.conj(ref)
    lag = (c[..., 1:] * np.conj(c[..., :-1])).sum(axis=(-2, -1))  # [T]
    slope = np.angle(lag)  # rad per pilot step
    K = est.shape[-1]
    r = ref * np.exp(1j * slope[:, None, None] * np.arange(K))
    a = (est * np.conj(r)).sum(axis=(-2, -1)) / (np.abs(r) ** 2).sum(axis=(-2, -1))
    return r * a[:, None, None]


def nmse_db(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``[4]`` per-port normalised squared error (dB) of ``est`` against ``ref`` aligned to it by
    :func:`align`."""
    r = align(est, ref)
    err = (np.abs(est - r) ** 2).sum(axis=(0, 2))
    return 10 * np.log10(err / (np.abs(r) ** 2).sum(axis=(0, 2)))


def delay_steps(est: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``[T]`` delay (s) of ``est`` against ``ref``, per subframe: the phase slope across the pilots."""
    c = est * np.conj(ref)
    lag = (c[..., 1:] * np.conj(c[..., :-1])).sum(axis=(-2, -1))
    return -np.angle(lag) / (2 * np.pi * 3 * lte.SUBCARRIER_SPACING_HZ)


@dataclasses.dataclass(frozen=True)
class SrsranRun:
    """What srsRAN's UE made of one received file."""

    tti: np.ndarray  # [n] int
    csi: np.ndarray  # [n, 4, 400] complex64
    metrics: np.ndarray  # [n, 21] float32 (else.txt)
    info: np.ndarray  # [m, 5] float32 (info.txt)
    stdout: str


def transmit(build: Build, work: Path, n_subframes: int, *, pci: int, tti0: int = 0) -> np.ndarray:
    """``[n_subframes, 4, 23040]`` complex64: srsRAN's 4-port, 100-PRB idle-cell downlink."""
    out = work / "tx.cf32"
    cmd = [
        str(build.binary("opencsi-enbtx")),
        "--out",
        str(out),
        "--pci",
        str(pci),
        "--prb",
        "100",
        "--ports",
        "4",
        "--subframes",
        str(n_subframes),
        "--tti0",
        str(tti0),
    ]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    tx = np.fromfile(out, dtype=np.complex64).reshape(n_subframes, 4, SF_LEN)
    out.unlink()
    return tx


def receive(build: Build, rx: np.ndarray, work: Path, *, pci: int, cfo_ref_mask: int = 1023) -> SrsranRun:
    """Run ``opencsi-ue-offline`` on ``rx`` (one antenna's samples) in ``work``; read its three files."""
    work.mkdir(parents=True, exist_ok=True)
    iq = work / "rx.cf32"
    rx.astype(np.complex64).tofile(iq)
    cmd = [
        str(build.binary("opencsi-ue-offline")),
        "--in",
        str(iq),
        "--pci",
        str(pci),
        "--prb",
        "100",
        "--cfo-ref-mask",
        str(cfo_ref_mask),
    ]
    for name in ("ce.txt", "else.txt", "info.txt"):
        (work / name).unlink(missing_ok=True)
    r = subprocess.run(cmd, cwd=work, capture_output=True, text=True)
    iq.unlink()
    if r.returncode != 0:
        raise RuntimeError(f"opencsi-ue-offline exited {r.returncode}: {r.stdout[-400:]} {r.stderr[-400:]}")
    m = assemble_csi(parse_ce(work / "ce.txt"), 400)
    e = parse_else(work / "else.txt")
    i = parse_info(work / "info.txt")
    return SrsranRun(
        tti=m.tti.astype(np.int64), csi=m.csi(), metrics=e.values, info=i.values, stdout=r.stdout
    )
