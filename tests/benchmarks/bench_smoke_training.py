"""What the robust training of ``--scale smoke`` costs: the paper CNN on a dense twin map, robust against the
paper's faithful recipe on the same split (the anchor, same run), and the whole smoke random-TP experiment.

    python -m tests.benchmarks.bench_smoke_training [--repeats 3] [--seed 7]

The map: two 0.6 m lines at 1 cm, 20 subframes a stop (the channel twin, no robot), preprocessed by the
paper's pipeline. Printed: median wall seconds of one paper-CNN training in each mode and their ratio, each
mode's median test error against the centroid's, and the wall time of ``opencsi experiment random-tp
--scale smoke`` with every smoke method (target: a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path


def _map(tmp: Path, seed: int) -> Path:
    from opencsi.acquisition.generate import generate_map
    from opencsi.config import LineConfig, load_config
    from opencsi.preprocessing import preprocess_store

    cfg = load_config(None, backend="sim", environ={})
    lines = (LineConfig(((1.4, 1.1), (2.0, 1.1)), "a"), LineConfig(((1.4, 1.8), (2.0, 1.8)), "b"))
    cfg = dataclasses.replace(
        cfg,
        floor=dataclasses.replace(cfg.floor, lines=lines),
        survey=dataclasses.replace(cfg.survey, step_m=0.01, subframes_per_stop=20),
    )
    generate_map(cfg, tmp / "map.h5", seed=seed, progress=False)
    preprocess_store(tmp / "map.h5", tmp / "features.h5", hash_source=False)
    return tmp / "features.h5"


def run(repeats: int = 3, seed: int = 7) -> dict[str, float]:
    import numpy as np

    from opencsi.experiments.runner import RANDOM_TP_LR, SCALES, WEIGHT_DECAY, plan_splits, run_experiment
    from opencsi.experiments.tasks import subsample_rows
    from opencsi.localization.data import load_features
    from opencsi.localization.methods import run_method
    from opencsi.localization.train import TrainConfig, robust_config

    sc = SCALES["smoke"]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        features = _map(tmp, seed)
        fs = load_features(features)
        split = plan_splits("random-tp", fs.locations(), sc)[0].split
        keep = subsample_rows(fs.location_id, fs.snapshot_id, sc.snapshots_per_location)
        loc = fs.location_id[keep]
        tr, va, te = (keep[np.isin(loc, ids)] for ids in (split.train, split.val, split.test))
        kw = {"lr": RANDOM_TP_LR, "weight_decay": WEIGHT_DECAY, "max_epochs": sc.max_epochs}
        modes = {"robust": robust_config(patience=sc.patience, **kw), "faithful": TrainConfig(**kw)}
        out: dict[str, float] = {}
        true = fs.position_m[te]
        centre = fs.position_m[tr].mean(0)
        out["centroid_median_m"] = float(np.median(np.linalg.norm(true - centre, axis=1)))
        for name, cfg in modes.items():
            times, errs = [], []
            for _ in range(repeats):
                t = time.perf_counter()
                mo = run_method("paper-cnn", fs, tr, va, te, 0, cfg)
                times.append(time.perf_counter() - t)
                errs.append(float(np.median(np.linalg.norm(mo.pred_m - true, axis=1))))
            out[f"{name}_s"] = statistics.median(times)
            out[f"{name}_median_m"] = statistics.median(errs)
        t = time.perf_counter()
        run_experiment("random-tp", features, tmp / "exp", scale="smoke", workers=2, plots=False)
        out["experiment_s"] = time.perf_counter() - t
    out["ratio"] = out["robust_s"] / out["faithful_s"]
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--seed", type=int, default=7, help="channel seed of the generated map")
    a = p.parse_args(argv)
    r = run(a.repeats, a.seed)
    print("paper CNN on a 2 x 0.6 m twin map at 1 cm, --scale smoke split (shared CPU: upper bounds)")
    print(
        f"  robust:    {r['robust_s']:7.2f} s, median error {100 * r['robust_median_m']:5.1f} cm "
        f"(centroid {100 * r['centroid_median_m']:.1f} cm)"
    )
    print(
        f"  faithful:  {r['faithful_s']:7.2f} s, median error {100 * r['faithful_median_m']:5.1f} cm (anchor)"
    )
    print(f"  ratio:     {r['ratio']:7.2f} x the faithful recipe's time")
    print(f"  opencsi experiment random-tp --scale smoke, every smoke method: {r['experiment_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
