"""The cross-check experiment: locations x SNRs through srsRAN and lte.py, tables and a figure.

``opencsi srsran crosscheck --out DIR`` calls :func:`run`; the method is :mod:`.crosscheck`'s docstring.
Everything random comes from one seed: the locations (``SeedSequence([seed, 10])``), the noise of each
location and SNR (``[seed, 11, location, snr]``) and lte.py's draws (the twin's streams of the seed).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from pathlib import Path

import numpy as np

from opencsi._version import code_version
from opencsi.formats.srsfiles import ELSE_FIELDS
from opencsi.hardware.srsran import crosscheck as xc
from opencsi.hardware.srsran.build import Build
from opencsi.twin.channel import lte

log = logging.getLogger(__name__)

_COL = {n: i for i, n in enumerate(ELSE_FIELDS)}


@dataclasses.dataclass(frozen=True)
class Settings:
    """The experiment's inputs (recorded with the results).

    Attributes:
        snrs_db: SNRs per resource element (relative to port 0 at the survey-area centre); ``inf``: none.
        n_locations: random floor positions in the survey area.
        n_subframes: subframes transmitted per location (the first frame or two go to cell sync and MIB).
        drift_ppm: timing drift of the received signal (a sample clock offset), ppm.
        cfo_hz: carrier frequency offset of the received signal.
        cfo_ref_mask: srsue's ``phy.cfo_ref_mask`` (1023, its default: the reference-signal CFO estimate
            every subframe; 0: none).
        seed: the one seed.
    """

    snrs_db: tuple[float, ...] = (float("inf"), 30.0, 20.0, 10.0)
    n_locations: int = 6
    n_subframes: int = 160
    drift_ppm: float = 2.0
    cfo_hz: float = 150.0
    cfo_ref_mask: int = 1023
    seed: int = 0


def _lte_estimate(twin, h_pilot: np.ndarray, snr_db: float, T: int, index: int, drift_ppm: float):
    """lte.py's ``[T, 4, 400]`` estimate of one location (no EVM floor, no faults; ``inf``: no noise)."""
    params = dataclasses.replace(
        twin.params,
        evm_floor_db=300.0,
        reduced_crs_fraction=0.0,
        gain_step_rate=0.0,
        timing_drift_ppm=drift_ppm,
    )
    snr = 300.0 if np.isinf(snr_db) else snr_db
    sigma = lte.noise_sigma(h_pilot[None], twin.p_ref, snr, params)
    # the received signal drifts by +drift_ppm: the model's clock the same (the twin's sign is drawn)
    hardware = dataclasses.replace(twin.hardware, drift_s_per_s=drift_ppm * 1e-6)
    draws = lte.Draws.draw(*twin.recording_streams(index)[:2], T, params, hardware)
    csi, metrics = lte.estimate(h_pilot[None], sigma, [draws], hardware, params)
    return csi[0], metrics[0]


def _location(build: Build, twin, tx, p_pilot_re, pos, li: int, s: Settings, work: Path) -> list[dict]:
    """Every SNR at one location: srsRAN's and lte.py's estimates and their errors."""
    pos1 = pos[None]
    h_full = twin.full_channel(pos1)[0]  # [4, 1200]
    port = twin.hardware.port_gain * np.exp(1j * twin.hardware.port_phase_rad)
    h_eff = h_full * port[:, None]
    T = tx.shape[0]
    t_s = np.arange(T) * lte.SUBFRAME_S
    delay_s = 0.3 * lte.SAMPLE_PERIOD_S + s.drift_ppm * 1e-6 * t_s
    rx_clean = xc.apply_channel(tx, h_eff, delay_s)
    n = np.arange(rx_clean.shape[0])
    rx_clean *= np.exp(2j * np.pi * s.cfo_hz * n / lte.SAMPLE_RATE_HZ).astype(np.complex64)
    pil = lte.pilot_indices(twin.cfg.pci)
    truth = h_eff[:, pil]  # [4, 400]
    rows, noiseless = [], {}
    for si, snr in enumerate(s.snrs_db):
        rng = np.random.default_rng(np.random.SeedSequence([s.seed, 11, li, si]))
        rx = rx_clean.copy()
        if np.isfinite(snr):
            var = twin.p_ref * p_pilot_re * 10 ** (-snr / 10) / xc.FFT_SIZE
            g = rng.standard_normal((rx.shape[0], 2), dtype=np.float32).view(np.complex64)[:, 0]
            rx += np.float32(np.sqrt(var / 2)) * g
        run = xc.receive(build, rx, work / f"loc{li}-snr{si}", pci=twin.cfg.pci, cfo_ref_mask=s.cfo_ref_mask)
        csi_lte, m_lte = _lte_estimate(
            twin, twin.pilot_channel(pos1)[0], snr, len(run.tti), 1000 + li, s.drift_ppm
        )
        ref = np.broadcast_to(truth, run.csi.shape)
        row = _measures(run, csi_lte, m_lte, ref, snr, li)
        if np.isinf(snr):
            noiseless = {"srs": run.csi, "lte": csi_lte}
        else:
            n = min(len(run.tti), len(noiseless["lte"]))
            row["model_vs_srsran_db"] = xc.nmse_db(run.csi[:n], noiseless["lte"][:n]).tolist()
        if li == 0 and snr == 20.0:
            _save_example(work, run, csi_lte, truth)
        rows.append(row)
    inf_row = next(r for r in rows if r["snr_db"] is None)
    inf_row["model_vs_srsran_db"] = xc.nmse_db(
        noiseless["srs"], noiseless["lte"][: len(noiseless["srs"])]
    ).tolist()
    return rows


def _measures(run: xc.SrsranRun, csi_lte, m_lte, ref, snr: float, li: int) -> dict:
    """Errors and else.txt fields of one run (``[4]`` lists per port)."""
    steps_srs = xc.delay_steps(run.csi, ref) / lte.SAMPLE_PERIOD_S
    jumps = np.abs(np.diff(steps_srs))
    steps_lte = xc.delay_steps(csi_lte, np.broadcast_to(ref[0], csi_lte.shape)) / lte.SAMPLE_PERIOD_S
    jumps_lte = np.abs(np.diff(steps_lte))
    m = run.metrics
    rsrp_rel = m[:, _COL["RSRP_DBM_0"] : _COL["RSRP_DBM_3"] + 1] - m[:, [_COL["RSRP_DBM_0"]]]
    rsrp_rel_lte = m_lte[:, _COL["RSRP_DBM_0"] : _COL["RSRP_DBM_3"] + 1] - m_lte[:, [_COL["RSRP_DBM_0"]]]
    return {
        "location": li,
        "snr_db": None if np.isinf(snr) else snr,
        "n_subframes": int(len(run.tti)),
        "ports_in_mib": int(np.median(run.info[:, 2])),
        "srsran_vs_truth_db": xc.nmse_db(run.csi, ref).tolist(),
        "lte_vs_truth_db": xc.nmse_db(csi_lte, np.broadcast_to(ref[0], csi_lte.shape)).tolist(),
        "delay_jumps": int((jumps > 0.5).sum()),
        "delay_jump_samples": float(np.median(jumps[jumps > 0.5])) if (jumps > 0.5).any() else 0.0,
        "delay_residual_span_samples": float(np.ptp(steps_srs)),
        "delay_jumps_lte": int((jumps_lte > 0.5).sum()),
        "delay_jump_samples_lte": float(np.median(jumps_lte[jumps_lte > 0.5]))
        if (jumps_lte > 0.5).any()
        else 0.0,
        "snr_reported_srsran_db": float(np.median(m[:, _COL["SNR_DB"]])),
        "snr_reported_lte_db": float(np.median(m_lte[:, _COL["SNR_DB"]])),
        "snr_port_srsran_db": np.median(m[:, _COL["SNR_DB_0"] : _COL["SNR_DB_3"] + 1], axis=0).tolist(),
        "snr_port_lte_db": np.median(m_lte[:, _COL["SNR_DB_0"] : _COL["SNR_DB_3"] + 1], axis=0).tolist(),
        "rsrp_rel_srsran_db": np.median(rsrp_rel, axis=0).tolist(),
        "rsrp_rel_lte_db": np.median(rsrp_rel_lte, axis=0).tolist(),
        "rsrq_srsran_db": float(np.median(m[:, _COL["RSRQ_DB"]])),
        "rsrq_lte_db": float(np.median(m_lte[:, _COL["RSRQ_DB"]])),
        "cfo_srsran": float(np.median(m[:, _COL["CFO"]])),
        "sync_error_nan": bool(np.isnan(m[:, _COL["SYNC_ERROR"]]).all()),
    }


def _save_example(work: Path, run: xc.SrsranRun, csi_lte, truth) -> None:
    """Keep one subframe of location 0 at 20 dB for the figure (srsRAN, lte.py, truth, aligned)."""
    i = len(run.tti) // 2
    est = run.csi[i : i + 1]
    np.savez(
        work / "example.npz",
        srsran=est[0],
        lte=xc.align(est, csi_lte[i : i + 1])[0],
        truth=xc.align(est, truth[None])[0],
    )


def run(build: Build, twin, out_dir: Path, settings: Settings = Settings(), work: Path | None = None) -> dict:
    """Run the experiment on ``twin`` (a :class:`~opencsi.twin.channel.twin.ChannelTwin` of seed
    ``settings.seed``); write ``results.json`` in ``out_dir``; return it."""
    import tempfile

    out_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(np.random.SeedSequence([settings.seed, 10]))
    lo, hi = twin.room.survey_min_m, twin.room.survey_max_m
    positions = lo + rng.random((settings.n_locations, 2)) * (hi - lo)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=work) as tmp:
        tmp = Path(tmp)
        tx = xc.transmit(build, tmp, settings.n_subframes, pci=twin.cfg.pci)
        p_pilot_re = xc.pilot_re_power(tx)
        rows = []
        for li, pos in enumerate(positions):
            rows += _location(build, twin, tx, p_pilot_re, pos, li, settings, tmp)
            log.info("location %d of %d done", li + 1, settings.n_locations)
        example = dict(np.load(tmp / "example.npz")) if (tmp / "example.npz").exists() else None
    result = {
        "settings": {
            **dataclasses.asdict(settings),
            "snrs_db": [None if np.isinf(x) else x for x in settings.snrs_db],
        },
        "positions_m": positions.tolist(),
        "code_version": code_version(),
        "srsran": {"tag": build.stamp.get("tag"), "patch_sha256": build.stamp.get("patch_sha256")},
        "wall_s": round(time.perf_counter() - t0, 1),
        "rows": rows,
    }
    (out_dir / "results.json").write_text(json.dumps(result, indent=1) + "\n")
    if example is not None:
        np.savez(out_dir / "example.npz", **example)
    return result


# ------------------------------------------------------------------------------------------ report

#: the per-port measures of a row, with their table headings
MEASURES = (
    ("srsran_vs_truth_db", "srsRAN vs truth"),
    ("lte_vs_truth_db", "lte.py vs truth"),
    ("model_vs_srsran_db", "lte.py vs srsRAN"),
)


def goal_rows(result: dict) -> list[dict]:
    """Per SNR: medians over locations (with intervals, :func:`opencsi.core.stats.median_ci`) of each
    measure and port, and the goal's pass over locations x ports (``lte.py vs srsRAN <= srsRAN vs truth``,
    :func:`opencsi.core.stats.pass_count`)."""
    from opencsi.core import stats

    out = []
    snrs = [r["snr_db"] for r in result["rows"] if r["location"] == 0]
    for snr in snrs:
        rows = [r for r in result["rows"] if r["snr_db"] == snr]
        d = stats.design([r["location"] for r in rows])
        entry = {"snr_db": snr}
        for key, _ in MEASURES:
            v = np.array([r[key] for r in rows])  # [locations, 4]
            entry[key] = [(float(np.median(v[:, p])), stats.median_ci(v[:, p], d)) for p in range(4)]
        ok = [
            a <= b
            for r in rows
            for a, b in zip(r["model_vs_srsran_db"], r["srsran_vs_truth_db"], strict=True)
        ]
        entry["goal"] = stats.pass_count(ok)
        out.append(entry)
    return out


def _fmt_snr(snr) -> str:
    return "none (no noise)" if snr is None else f"{snr:g} dB"


def report_markdown(result: dict, title: str) -> str:
    """The tables of one result: medians per SNR and port, the goal's pass, timing and else.txt fields."""
    lines = [
        f"### {title}",
        "",
        "Median over locations (95 % interval), NMSE in dB per port 0 / 1 / 2 / 3:",
        "",
    ]
    lines += [
        "| SNR | measure | port 0 | port 1 | port 2 | port 3 | goal passed |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in goal_rows(result):
        for i, (key, name) in enumerate(MEASURES):
            cells = [f"{m:.1f} ({lo:.1f}, {hi:.1f})" for m, (lo, hi) in g[key]]
            goal = f"{g['goal']['passed']}/{g['goal']['runs']}" if i == 2 else ""
            lines.append(
                f"| {_fmt_snr(g['snr_db']) if i == 0 else ''} | {name} | "
                + " | ".join(cells)
                + f" | {goal} |"
            )
    lines += [
        "",
        "Per location (NMSE dB, ports 0-3; srsRAN vs truth / lte.py vs truth / lte.py vs srsRAN), timing "
        "corrections and else.txt fields (medians over the subframes):",
        "",
    ]
    lines += [
        "| loc | SNR | srsRAN vs truth | lte.py vs truth | lte.py vs srsRAN "
        "| jumps srsRAN / lte.py (samples) | SNR_DB srsRAN / lte.py | RSRP_p - RSRP_0 srsRAN | same, lte.py "
        "| RSRQ srsRAN / lte.py | CFO |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [_location_line(r) for r in result["rows"]]
    return "\n".join(lines) + "\n"


def _f(v) -> str:
    return " ".join(f"{x:.1f}" for x in v)


def _location_line(r: dict) -> str:
    jumps = (
        f"{r['delay_jumps']} ({r['delay_jump_samples']:.2f}) / "
        f"{r.get('delay_jumps_lte', 0)} ({r.get('delay_jump_samples_lte', 0):.2f})"
    )
    cells = [
        str(r["location"]),
        _fmt_snr(r["snr_db"]),
        _f(r["srsran_vs_truth_db"]),
        _f(r["lte_vs_truth_db"]),
        _f(r["model_vs_srsran_db"]),
        jumps,
        f"{r['snr_reported_srsran_db']:.1f} / {r['snr_reported_lte_db']:.1f}",
        _f(r["rsrp_rel_srsran_db"]),
        _f(r["rsrp_rel_lte_db"]),
        f"{r['rsrq_srsran_db']:.1f} / {r['rsrq_lte_db']:.1f}",
        f"{r['cfo_srsran']:.4f}",
    ]
    return "| " + " | ".join(cells) + " |"


def plot_example(example: dict, out: Path) -> None:
    """Amplitude (dB) and phase across the 400 pilots of one subframe: truth, srsRAN, lte.py (aligned)."""
    import matplotlib

    matplotlib.use("Agg")  # no display: a file
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(14, 5.5), sharex=True)
    m = np.arange(example["srsran"].shape[-1])
    for p in range(4):
        for key, style in (("truth", "k-"), ("srsran", "C0-"), ("lte", "C1--")):
            h = example[key][p]
            axes[0, p].plot(m, 20 * np.log10(np.abs(h) + 1e-12), style, lw=1, label=key)
            axes[1, p].plot(m, np.angle(h), style, lw=1)
        axes[0, p].set_title(f"port {p}")
        axes[1, p].set_xlabel("pilot (every 3rd subcarrier)")
    axes[0, 0].set_ylabel("amplitude (dB)")
    axes[1, 0].set_ylabel("phase (rad)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
