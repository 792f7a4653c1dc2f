"""Tasks per hour of ``opencsi benchmark`` with 2 workers beside 1 worker, the same tasks, the same run.

    python -m tests.benchmarks.bench_benchmark_workers [--points 400] [--epochs 8] [--repeats 1]

A synthetic map (4 lines x ``--points`` stops 1 cm apart, 6 snapshots per stop), splits random-tp and
line-out, every built-in method (the project's and the literature's, as a leaderboard runs them) with 2
seeds; each configuration runs into a fresh folder (no resume) and its wall time includes the process
pool's start. The figure is the ratio of tasks per hour, 2 workers over 1 (target >= 1.8 on 2 free
cores), the median over ``--repeats`` runs of both; on a shared machine it is a lower bound.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path


def run(points: int, epochs: int) -> dict[str, float]:
    from opencsi.experiments import ALL_METHODS
    from opencsi.experiments.benchmark import run_benchmark
    from opencsi.localization.data import save_features
    from opencsi.localization.seam import choose_methods
    from opencsi.localization.synthetic import synthetic_feature_set

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        path = save_features(d / "map.h5", synthetic_feature_set(4, points, 0.01, snapshots=6, seed=0))
        choices = choose_methods(list(ALL_METHODS))
        out: dict[str, float] = {}
        for workers in (1, 2):
            t0 = time.perf_counter()
            board = run_benchmark(
                {"room": path},
                ["random-tp", "line-out"],
                choices,
                d / f"w{workers}",
                scale="smoke",
                seeds=2,
                workers=workers,
                max_epochs=epochs,
                plots=False,
            )
            wall = time.perf_counter() - t0
            out[f"tasks_{workers}"] = board["run"]["tasks_run"]
            out[f"wall_s_{workers}"] = wall
            out[f"tasks_per_hour_{workers}"] = 3600.0 * board["run"]["tasks_run"] / wall
        out["ratio"] = out["tasks_per_hour_2"] / out["tasks_per_hour_1"]
        return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=400)
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--repeats", type=int, default=1)
    a = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    runs = [run(a.points, a.epochs) for _ in range(a.repeats)]
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    print(f"benchmark executor, {med['tasks_1']:.0f} tasks, median of {a.repeats} run(s)")
    print(f"  1 worker:  {med['wall_s_1']:7.1f} s  {med['tasks_per_hour_1']:8.0f} tasks/h")
    print(f"  2 workers: {med['wall_s_2']:7.1f} s  {med['tasks_per_hour_2']:8.0f} tasks/h")
    each = ", ".join(f"{r['ratio']:.2f}" for r in runs)
    print(f"  ratio:     {med['ratio']:7.2f} x (target >= 1.8; each run: {each})")
    return 0 if med["ratio"] >= 1.8 else 1


if __name__ == "__main__":
    raise SystemExit(main())
