"""``python -m studies.paper_protocol.estimate``: the wall time of the whole protocol
(``studies/paper_protocol/run_gpu.sh``) from per-sample rates, on this CPU (measured) and on a GPU
(assumed until a GPU has run it).

    python -m studies.paper_protocol.estimate [--subframes 24] [--us-train 0.4 --us-val 0.13]

Work: the protocol's fits (:func:`tests.benchmarks.bench_ensemble.protocol_models`: location counts of
the paper layout, rows a location at the map's subframes a stop, the epochs ``bench_ensemble`` assumes).
Rates: the CPU's 198 us a training sample and 57 us a validation row are ``bench_ensemble``'s (one core,
batched, README "Paper scale"); the GPU's defaults are an assumption: the paper CNN's 12.2 MFLOP a
training sample and 4.1 MFLOP a validation row (:func:`opencsi.localization.models.paper_cnn_flops`) at
about 30 TFLOP/s sustained in fp32, groups of 30 members a step.
"""

from __future__ import annotations

import argparse

from tests.benchmarks.bench_ensemble import EPOCHS, ROWS_PER_LOCATION, protocol_models

#: measured on this project's 2-core machine (tests/benchmarks/bench_ensemble.py, README "Paper scale")
CPU_US_TRAIN, CPU_US_VAL = 198.0, 57.0
#: assumed for one H100 (see the module docstring)
GPU_US_TRAIN, GPU_US_VAL = 0.4, 0.13
#: measured here (README "Paper scale", 2 cores): generate 2 min 20 s at 24 subframes a stop and 4 min
#: 48 s at 366 (a fixed cost a location dominates: the time is taken linear between them); preprocess
#: 42.6 s at 366
GENERATE_S = {24: 140.0, 366: 288.0}
PREPROCESS_S_AT_366 = 42.6


def generate_s(subframes: int) -> float:
    """Seconds to generate the paper layout's map, linear in the subframes through the two measurements."""
    (s0, t0), (s1, t1) = sorted(GENERATE_S.items())
    return t0 + (t1 - t0) * (subframes - s0) / (s1 - s0)


def work(subframes: int) -> tuple[float, float]:
    """(training samples, validation and test rows) of the whole protocol at ``subframes`` a stop."""
    rows = ROWS_PER_LOCATION[24] * subframes / 24
    train = val = 0.0
    for _, fits, tr, va, te in protocol_models(rows):
        for epochs in EPOCHS.values():
            train += fits * epochs * tr
            val += fits * (epochs * va + te)
    return train, val


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subframes", type=int, default=24)
    ap.add_argument("--us-train", type=float, default=GPU_US_TRAIN)
    ap.add_argument("--us-val", type=float, default=GPU_US_VAL)
    args = ap.parse_args(argv)
    train, val = work(args.subframes)
    gen_s = generate_s(args.subframes)
    pre_s = PREPROCESS_S_AT_366 * args.subframes / 366
    gpu_s = (train * args.us_train + val * args.us_val) / 1e6
    cpu_s = (train * CPU_US_TRAIN + val * CPU_US_VAL) / 1e6
    print(f"{args.subframes} subframes a stop: {train:.3g} training samples, {val:.3g} validation rows")
    print(f"generate {gen_s / 60:.1f} min, preprocess {pre_s / 60:.1f} min (measured rates, scaled)")
    print(f"training on a GPU at {args.us_train} / {args.us_val} us (assumed): {gpu_s / 60:.1f} min")
    print(
        f"training on this CPU at {CPU_US_TRAIN} / {CPU_US_VAL} us (measured): {cpu_s / 3600:.1f} CPU-hours"
    )
    print(f"GPU call in all: {(gen_s + pre_s + gpu_s) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
