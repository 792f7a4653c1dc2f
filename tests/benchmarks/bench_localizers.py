"""Fit + predict time of every built-in localizer beside the paper CNN's, on the paper's layout at medium
scale, so a user knows what a benchmark will cost.

    python -m tests.benchmarks.bench_localizers [--features F.h5] [--epochs 30] [--methods knn,horus,...]

The map: ``--features`` (e.g. ``opencsi generate --config assets/configs/paper.toml`` then ``preprocess``),
default the synthetic spherical-wave map on the OpenCSI paper's grid (8 lines x 500 stops 1 cm apart)
with 10 snapshots per stop (the medium scale's count). One random-TP split (90 % of the locations
train), one seed, every network trained as at the medium scale (up to ``--epochs`` 30, patience 5, early
stopping on validation); a smaller ``--epochs`` makes the anchor cheaper, so the ratios it prints are
upper bounds of the medium scale's. Prints each method's fit and predict seconds and the ratio of its
total to the paper CNN's, measured in the same run; the classical methods (kNN, Horus, weighted kNN, the
GP on a subsample) are expected under 0.1.
"""

from __future__ import annotations

import argparse
import os
import time

CLASSICAL = ("knn", "horus", "wknn", "gp")


def run(
    features: str | None, epochs: int, methods: list[str] | None, snapshots: int = 10, patience: int = 5
) -> dict:
    import numpy as np

    from opencsi.experiments import ALL_METHODS
    from opencsi.experiments.splits import random_tp
    from opencsi.experiments.tasks import subsample_rows
    from opencsi.localization.seam import Snapshots, run_localizer
    from opencsi.localization.train import TrainConfig
    from opencsi.registry import make_localizer

    if features:
        from opencsi.localization.data import load_features

        fs = load_features(features)
    else:
        from opencsi.localization.synthetic import synthetic_feature_set

        fs = synthetic_feature_set(n_lines=8, n_points=500, step_m=0.01, snapshots=snapshots, seed=0)
    keep = subsample_rows(fs.location_id, fs.snapshot_id, snapshots)
    sp = random_tp(fs.locations(), 0)
    loc = fs.location_id[keep]
    tr, va, te = (Snapshots.of(fs, keep[np.isin(loc, ids)]) for ids in (sp.train, sp.val, sp.test))
    cfg = TrainConfig(lr=1e-2, weight_decay=1e-3, max_epochs=epochs, patience=patience)
    order = ["paper-cnn", *[m for m in (methods or ALL_METHODS) if m != "paper-cnn"]]
    out = {}
    for m in order:
        t0 = time.perf_counter()
        f = run_localizer(make_localizer(m, seed=0, train=cfg), m, tr, va, te)
        err = np.median(np.linalg.norm(f.pred_m - te.position_m, axis=1))
        epochs = (getattr(f.localizer, "history_", None) or {}).get("epochs")
        out[m] = {
            "fit_s": f.fit_s,
            "predict_s": f.predict_s,
            "total_s": time.perf_counter() - t0,
            "median_m": float(err),
            "epochs": epochs,
        }
        ep = f"  ({epochs} epochs)" if epochs else ""
        print(
            f"  {m:13s} fit {f.fit_s:8.2f} s  predict {f.predict_s:7.3f} s  median {100 * err:6.1f} cm{ep}",
            flush=True,
        )
    ref = out["paper-cnn"]["fit_s"] + out["paper-cnn"]["predict_s"]
    for r in out.values():
        r["ratio_to_paper_cnn"] = (r["fit_s"] + r["predict_s"]) / ref
    return {"rows": {"train": len(tr), "val": len(va), "test": len(te)}, "methods": out}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--features", default=None)
    p.add_argument("--epochs", type=int, default=30, help="maximum epochs (medium scale: 30)")
    p.add_argument("--patience", type=int, default=5, help="early-stopping patience (medium scale: 5)")
    p.add_argument("--snapshots", type=int, default=10)
    p.add_argument("--methods", default=None, help="comma-separated (default: every built-in)")
    a = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
    print(
        f"localizers: fit + predict, networks up to {a.epochs} epochs (patience {a.patience}), "
        f"{torch.get_num_threads()} torch thread(s) (shared CPU: other jobs may be running)",
        flush=True,
    )
    r = run(a.features, a.epochs, a.methods.split(",") if a.methods else None, a.snapshots, a.patience)
    print(f"  rows: {r['rows']}")
    print("  ratio of fit + predict time to the paper CNN's (same run, same epochs cap):")
    bad = []
    for m, v in r["methods"].items():
        mark = ""
        if m in CLASSICAL:
            mark = "  (target < 0.1)" if v["ratio_to_paper_cnn"] < 0.1 else "  (target < 0.1: MISSED)"
            if v["ratio_to_paper_cnn"] >= 0.1:
                bad.append(m)
        print(f"    {m:13s} {v['ratio_to_paper_cnn']:7.3f}{mark}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
