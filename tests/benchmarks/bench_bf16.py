"""bf16 autocast against fp32 training of the paper's CNN: CPU time per training sample and accuracy,
paired (same seeds, same splits), on one coarse and one dense split of a features file.

    OMP_NUM_THREADS=1 python -m tests.benchmarks.bench_bf16 --features paper/features.h5 \\
        [--seeds 3] [--epochs 10] [--snapshots-per-location 1]

The splits are the paper's spacing split at 100 cm (coarse: few training locations, most of the map to
validate on) and at 2 cm (dense: half the map trains), disposition 0, at the paper's lr (1e-4 and 1e-2),
the faithful recipe (batch 512, patience 10), ``--epochs`` at most. Each (split, seed) trains once in
fp32 and once in bf16 (:class:`~opencsi.localization.device.TrainDevice`: bf16 products, fp32 weights,
loss and reductions), one after the other in this process. Speed: the process' CPU seconds of a fit
over its training samples (validation included), the median over seeds; the ratio fp32 / bf16 (> 1:
bf16 faster). Accuracy: the per-test-location errors averaged over seeds, their median with its
bootstrap interval over locations, and the paired difference bf16 - fp32 (:mod:`opencsi.core.stats`).
The option is worth offering when bf16 is >= 1.3x faster and each median lies inside the other's
interval on both splits.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

SPLITS = {"coarse": 1.00, "dense": 0.02}
#: the adoption rule: at least this speed-up, and each median inside the other's interval
MIN_SPEEDUP = 1.3


def _tasks(features: str, folder: Path, seeds: int, epochs: int, spl: int | None) -> list[dict]:
    """One paper-cnn task per (split, precision, seed), as the experiment runner builds them."""
    from opencsi.experiments import splits as S
    from opencsi.experiments.tasks import task_id
    from opencsi.localization.data import load_features
    from opencsi.localization.train import TrainConfig

    fs = load_features(features)
    locs = fs.locations()
    tasks = []
    for name, spacing_m in SPLITS.items():
        sp = S.spacing(locs, spacing_m, 0, sha=fs.sha256)
        path = sp.save(folder)
        lr = S.SPACING_LRS[spacing_m]
        for prec in ("fp32", "bf16"):
            cfg = TrainConfig(lr=lr, max_epochs=epochs, patience=10, precision=prec)
            for seed in range(seeds):
                t = {
                    "experiment": "spacing",
                    "features": str(Path(features).resolve()),
                    "features_sha256": fs.sha256,
                    "split_path": str(path),
                    "split_name": sp.name,
                    "split_hash": sp.hash,
                    "method": "paper-cnn",
                    "seed": seed,
                    "train": asdict(cfg),
                    "snapshots_per_location": spl,
                    "checkpoint_dir": None,
                    "bench_split": name,
                }
                t["task_id"] = task_id(t)
                tasks.append(t)
    return tasks


def _run(task: dict) -> dict:
    from opencsi.experiments.tasks import run_task

    t0 = time.process_time()
    r = run_task(task)
    cpu_s = time.process_time() - t0
    r["us_per_sample"] = 1e6 * cpu_s / max(1, r["history"]["samples_seen"])
    return r


def compare(fp32: list[dict], bf16: list[dict]) -> dict:
    """Speed ratio and paired accuracy of two lists of results (the same seeds, in order)."""
    from opencsi.core import stats

    us32 = statistics.median(r["us_per_sample"] for r in fp32)
    us16 = statistics.median(r["us_per_sample"] for r in bf16)
    ids = np.asarray(fp32[0]["test"]["location_id"])
    e32 = np.mean([r["test"]["error_m"] for r in fp32], axis=0)
    e16 = np.mean([r["test"]["error_m"] for r in bf16], axis=0)
    d = stats.design(ids)
    ci32, ci16 = stats.median_ci(e32, d), stats.median_ci(e16, d)
    m32, m16 = float(np.median(e32)), float(np.median(e16))
    inside = ci32[0] <= m16 <= ci32[1] and ci16[0] <= m32 <= ci16[1]
    return {
        "us_fp32": us32,
        "us_bf16": us16,
        "speedup": us32 / us16,
        "median_fp32_m": m32,
        "median_bf16_m": m16,
        "ci_fp32_m": ci32,
        "ci_bf16_m": ci16,
        "inside": inside,
        "paired": stats.paired(e16, e32, d),
        "epochs": ([r["history"]["epochs"] for r in fp32], [r["history"]["epochs"] for r in bf16]),
    }


def _print(name: str, c: dict) -> None:
    p = c["paired"]
    print(
        f"{name:6s}  fp32 {c['us_fp32']:6.1f} us/sample  bf16 {c['us_bf16']:6.1f}  "
        f"ratio {c['speedup']:.2f}x  "
        f"| median fp32 {100 * c['median_fp32_m']:.1f} cm [{100 * c['ci_fp32_m'][0]:.1f}, "
        f"{100 * c['ci_fp32_m'][1]:.1f}]  bf16 {100 * c['median_bf16_m']:.1f} cm "
        f"[{100 * c['ci_bf16_m'][0]:.1f}, {100 * c['ci_bf16_m'][1]:.1f}]  each inside the other's: "
        f"{c['inside']}  | bf16 - fp32 {100 * p['diff_median_m']:+.1f} cm [{100 * p['ci_low_m']:+.1f}, "
        f"{100 * p['ci_high_m']:+.1f}]  epochs fp32 {c['epochs'][0]} bf16 {c['epochs'][1]}"
    )


def main(argv: list[str] | None = None) -> int:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--features", required=True)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--snapshots-per-location", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        tasks = _tasks(args.features, Path(tmp), args.seeds, args.epochs, args.snapshots_per_location or None)
        # fp32 and bf16 of one seed back to back, so a shared machine's load falls on both alike
        order = sorted(tasks, key=lambda t: (t["bench_split"], t["seed"], t["train"]["precision"]))
        results = {t["task_id"]: _run(t) for t in order}
    ok = True
    for name in SPLITS:
        by = {
            p: [
                results[t["task_id"]]
                for t in tasks
                if t["bench_split"] == name and t["train"]["precision"] == p
            ]
            for p in ("fp32", "bf16")
        }
        c = compare(by["fp32"], by["bf16"])
        _print(name, c)
        ok &= c["speedup"] >= MIN_SPEEDUP and c["inside"]
    print(f"adopt bf16 as an option (>= {MIN_SPEEDUP}x faster, medians inside each other's intervals): {ok}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
