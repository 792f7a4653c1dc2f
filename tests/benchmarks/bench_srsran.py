"""Benchmark: srsRAN's real receive chain against lte.py's model of it, on the same location, one run.

The real chain is what ``[channel] estimator = "srsran"`` runs per recording: the twin's channel applied
to srsRAN's 4-port signal (``apply_channel``), then ``opencsi-ue-offline`` (srsue's sync, MIB and
``srsran_chest_dl``, the patch writing the three files) and the parser reading them back. The anchor is
``lte.estimate`` of the same location and subframe count. Medians of ``--repeats``, timed in turn;
compare the ratio, not the absolute times. Needs the build (``opencsi srsran build``); prints a skip line
and exits 0 without it.

    python -m tests.benchmarks.bench_srsran [--subframes 200] [--repeats 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def run(subframes: int = 200, repeats: int = 3) -> dict[str, float] | None:
    from opencsi.config import load_config
    from opencsi.hardware.srsran import crosscheck as xc
    from opencsi.hardware.srsran.build import HOW_TO_BUILD, find_build
    from opencsi.registry import make_channel
    from opencsi.twin.channel import lte

    build = find_build()
    if build is None:
        print(f"SKIP bench_srsran: {HOW_TO_BUILD}")
        return None
    twin = make_channel(load_config(None), 0)
    pos = (twin.room.survey_min_m + twin.room.survey_max_m)[None] / 2
    params = dataclasses.replace(twin.params, reduced_crs_fraction=0.0)
    h_full = twin.full_channel(pos)[0]
    h_pilot = twin.pilot_channel(pos)
    ts: dict[str, list[float]] = {"srsran": [], "lte": []}
    with tempfile.TemporaryDirectory() as tmp:
        tx = xc.transmit(build, Path(tmp), subframes + 25, pci=twin.cfg.pci)
        for _ in range(repeats):
            t0 = time.perf_counter()
            rx = xc.apply_channel(tx, h_full, np.zeros(tx.shape[0]))
            r = xc.receive(build, rx, Path(tmp) / "rx", pci=twin.cfg.pci)
            ts["srsran"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            sigma = lte.noise_sigma(h_pilot, twin.p_ref, twin.cfg.snr_db, params)
            draws = [lte.Draws.draw(*twin.recording_streams(0)[:2], subframes, params, twin.hardware)]
            lte.estimate(h_pilot, sigma, draws, twin.hardware, params)
            ts["lte"].append(time.perf_counter() - t0)
    med = {k: statistics.median(v) for k, v in ts.items()}
    return {
        "subframes": subframes,
        "srsran_subframes": len(r.tti),
        "srsran_ms_per_subframe": 1e3 * med["srsran"] / (subframes + 25),
        "lte_ms_per_subframe": 1e3 * med["lte"] / subframes,
        "ratio_srsran_over_lte": (med["srsran"] / (subframes + 25)) / (med["lte"] / subframes),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subframes", type=int, default=200)
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args(argv)
    r = run(a.subframes, a.repeats)
    if r is None:
        return 0
    print(
        f"srsRAN chain {r['srsran_ms_per_subframe']:.2f} ms/subframe, lte.py {r['lte_ms_per_subframe']:.3f} "
        f"ms/subframe: ratio {r['ratio_srsran_over_lte']:.0f}x (medians of {a.repeats}, "
        f"{r['subframes']} subframes, one location)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
