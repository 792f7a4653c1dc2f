"""Seeds trained as one: per-model training throughput of K batched networks against K separate runs.

    OMP_NUM_THREADS=1 python -m tests.benchmarks.bench_ensemble [--ks 1,5,10,30] [--epochs 1]
        [--groups coarse,random-tp] [--device cpu|cuda] [--separate-runs 2]

Two groups, each the paper's CNN and recipe (faithful mode, batch 512) on inputs of the features' shape:

- ``coarse``: a coarse-spacing split of the paper layout at 24 subframes a stop: 1060 training rows and
  23,500 validation rows (spacing 50 cm: 88 training locations; the validation set is most of the map),
  so most of a lone fit is its validation pass;
- ``random-tp``: the random-TP proportions (90 / 5 / 5 % of the locations): 4000 training rows and 220
  validation rows (a tenth of the 24-subframe map's training set, to keep the benchmark minutes long;
  the rate per sample does not depend on the number of batches an epoch).

A model's throughput is its training samples per second of wall time, validation included:
``epochs * n_train / (wall / K)`` for K members trained together by :func:`~opencsi.localization.train.
fit_group`, ``epochs * n_train / wall`` for one :func:`~opencsi.localization.train.fit` (K separate runs
go one after another, so their per-model rate is one run's: the median of ``--separate-runs`` lone fits
timed just before each batched one, in the same run). Patience is above the epochs, so every model
trains every epoch. Targets at K = 10: >= 1.5x per model on CPU for the coarse group, >= 5x on a GPU
against one model at a time there. On CPU, with both groups measured at K = 10, it also prints an
estimate of the paper protocol's CPU and wall hours on 2 cores (:func:`print_estimate`). Rates are given
per second of wall time and per second of the process's CPU time: on a shared machine the second is the
steadier (another job's share of the core is not counted), the first is what a quiet machine would see.
"""

from __future__ import annotations

import argparse
import statistics
import time

GROUPS = {
    # name: (training rows, validation rows)
    "coarse": (1060, 23_500),
    "random-tp": (4000, 220),
}


#: the paper layout (assets/configs/paper.toml): 8 lines of 501 stops at 1 cm
PAPER_LINES, PAPER_STOPS = 8, 501
#: rows a location after preprocessing: 47,846 of 4008 locations at 24 subframes a stop (measured here),
#: 726,827 at 366 (README "Paper scale")
ROWS_PER_LOCATION = {24: 47_846 / 4008, 366: 726_827 / 4008}
#: epochs a fit runs, assumed from a batched paper-scale run of spacing 100 cm on the 24-subframe map
#: (paper CNN 22-35, random-input 11-24); inv-cnn taken as the paper CNN
EPOCHS = {"paper-cnn": 30, "inv-cnn": 30, "random-input": 17}


def protocol_models(rows_per_location: float) -> list[tuple[str, int, float, float, float]]:
    """The paper protocol's network fits per split kind: (name, fits of one method, training rows, validation
    rows, test rows) a fit; random TP and holes 3 x 10, spacing 2 cm 2 x 30, 5 ... 200 cm 3 x 30
    (:mod:`opencsi.experiments.runner`, scale ``paper``; location counts as :mod:`opencsi.experiments.
    splits` draws them on the paper layout)."""
    n = PAPER_LINES * PAPER_STOPS
    r = rows_per_location
    rest = n - round(0.9 * n)
    out = [("random-tp", 30, (n - rest) * r, rest // 2 * r, (rest - rest // 2) * r)]
    out.append(("holes", 30, (n - 2 * 51) * r, 51 * r, 51 * r))
    for cm, disp in ((2, 2), (5, 3), (10, 3), (50, 3), (100, 3), (200, 3)):
        rp = PAPER_LINES * -(-PAPER_STOPS // cm)
        tp = n - rp
        out.append((f"spacing {cm} cm", disp * 30, rp * r, tp // 2 * r, (tp - tp // 2) * r))
    return out


def protocol_cpu_s(us_train: float, us_val: float, rows_per_location: float) -> dict[str, float]:
    """CPU seconds of the protocol's network fits per split kind, a fit costing ``epochs * (training rows
    * us_train + validation rows * us_val) + test rows * us_val`` microseconds."""
    out = {}
    for name, fits, tr, va, te in protocol_models(rows_per_location):
        out[name] = (
            sum(fits * (e * (tr * us_train + va * us_val) + te * us_val) for e in EPOCHS.values()) / 1e6
        )
    return out


def cost_per_row(coarse_rate: float, rtp_rate: float) -> tuple[float, float]:
    """Microseconds a training sample and a validation row cost, from the per-model rates (training samples
    per second, validation included) of the two groups: ``n_train / rate = n_train * a + n_val * b``."""
    import numpy as np

    (ct, cv), (rt, rv) = GROUPS["coarse"], GROUPS["random-tp"]
    a, b = np.linalg.solve(np.array([[ct, cv], [rt, rv]], float), [ct / coarse_rate, rt / rtp_rate])
    return float(a * 1e6), float(b * 1e6)


def print_estimate(rows: list[dict], k: int = 10, workers: int = 2) -> None:
    """The protocol's CPU hours and wall hours on ``workers`` cores, from the CPU-time rates at ``k``."""
    at = {(r["group"], r["k"]): r for r in rows}
    if ("coarse", k) not in at or ("random-tp", k) not in at:
        return
    print(f"  estimate of the paper protocol from the CPU-time rates at K = {k} (epochs {EPOCHS}):")
    for mode in ("batched", "separate"):
        a, b = cost_per_row(at["coarse", k][f"{mode}_cpu"], at["random-tp", k][f"{mode}_cpu"])
        for sub, rpl in ROWS_PER_LOCATION.items():
            cpu = protocol_cpu_s(a, b, rpl)
            total = sum(cpu.values())
            print(
                f"    {mode:8} {sub:3d} subframes: {a:.0f} us a training sample, {b:.1f} us a validation "
                f"row -> {total / 3600:.1f} CPU-h, {total / workers / 3600:.1f} h on {workers} cores"
            )


def _data(n_train: int, n_val: int, seed: int = 0):
    import numpy as np

    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n_train + n_val, 2, 39, 4)).astype(np.float32)
    y = rng.standard_normal((n_train + n_val, 2)).astype(np.float32)
    return x[:n_train], y[:n_train], x[n_train:], y[n_train:]


def _sync(device: str) -> None:
    if device == "cuda":
        import torch

        torch.cuda.synchronize()


def _clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _rates(samples: float, t0: tuple[float, float]) -> tuple[float, float]:
    """Samples per second of wall time and of this process's CPU time since ``t0``."""
    w, c = _clocks()
    return samples / (w - t0[0]), samples / max(c - t0[1], 1e-9)


def separate_rate(data, cfg, runs: int) -> tuple[float, float]:
    """Median per-model samples/s (wall, CPU) of ``runs`` lone fits (seeds 0, 1, ...)."""
    import torch

    from opencsi.localization.models import PaperCNN
    from opencsi.localization.train import fit

    rates = []
    for s in range(runs):
        torch.manual_seed(s)
        model = PaperCNN(2)
        _sync(cfg.device)
        t = _clocks()
        fit(model, *data, cfg, s)
        _sync(cfg.device)
        rates.append(_rates(cfg.max_epochs * len(data[0]), t))
    return statistics.median(r[0] for r in rates), statistics.median(r[1] for r in rates)


def batched_rate(data, cfg, k: int) -> tuple[float, float]:
    """Per-model samples/s (wall, CPU) of K members trained together."""
    from opencsi.localization.models import PaperCNN
    from opencsi.localization.train import fit_group, seeded_networks

    seeds = list(range(k))
    models, gens = seeded_networks(lambda: PaperCNN(2), seeds, cfg.device)
    _sync(cfg.device)
    t = _clocks()
    fit_group(models, *data, cfg, seeds, gens)
    _sync(cfg.device)
    return _rates(k * cfg.max_epochs * len(data[0]), t)


def run(
    ks: list[int], epochs: int, groups: list[str], device: str, separate_runs: int
) -> list[dict[str, float | str]]:
    from tqdm import tqdm

    from opencsi.localization.train import TrainConfig

    cfg = TrainConfig(lr=1e-4, weight_decay=1e-3, max_epochs=epochs, patience=epochs + 1, device=device)
    rows = []
    bar = tqdm(total=len(groups) * len(ks) * 2, desc="bench_ensemble", unit="fit", leave=False)
    for g in groups:
        n_train, n_val = GROUPS[g]
        data = _data(n_train, n_val)
        for k in ks:
            # lone fits timed next to each batched one: the machine's load drifts over minutes
            sep = separate_rate(data, cfg, separate_runs)
            bar.update(1)
            b = batched_rate(data, cfg, k)
            bar.update(1)
            rows.append(
                {
                    "group": g,
                    "k": k,
                    "separate": sep[0],
                    "batched": b[0],
                    "ratio": b[0] / sep[0],
                    "separate_cpu": sep[1],
                    "batched_cpu": b[1],
                    "ratio_cpu": b[1] / sep[1],
                }
            )
    bar.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    import torch

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ks", default="1,5,10,30", help="group sizes, comma-separated")
    p.add_argument("--epochs", type=int, default=1)
    p.add_argument("--groups", default=",".join(GROUPS), help=f"of {', '.join(GROUPS)}")
    p.add_argument("--device", default=None, help="cpu or cuda (default: cpu, and cuda too when present)")
    p.add_argument("--separate-runs", type=int, default=2, help="lone fits timed for each separate rate")
    a = p.parse_args(argv)
    ks = [int(v) for v in a.ks.split(",") if v]
    groups = [g for g in a.groups.split(",") if g]
    unknown = sorted(set(groups) - set(GROUPS))
    if unknown:
        p.error(f"--groups: unknown {unknown}; known: {', '.join(GROUPS)}")
    devices = [a.device] if a.device else ["cpu", *(["cuda"] if torch.cuda.is_available() else [])]
    for dev in devices:
        rows = run(ks, a.epochs, groups, dev, a.separate_runs)
        print(
            f"seeds trained as one, paper CNN, batch 512, {a.epochs} epochs, device {dev}, "
            f"{torch.get_num_threads()} torch threads (shared machine: other jobs may be running)"
        )
        print(
            f"  {'group':10} {'K':>3} {'separate/model':>15} {'batched/model':>14} {'ratio':>6}"
            f" | {'per CPU s: separate':>20} {'batched':>8} {'ratio':>6}  (training samples/s)"
        )
        for r in rows:
            print(
                f"  {r['group']:10} {r['k']:3d} {r['separate']:15.0f} {r['batched']:14.0f} {r['ratio']:5.2f}x"
                f" | {r['separate_cpu']:20.0f} {r['batched_cpu']:8.0f} {r['ratio_cpu']:5.2f}x"
            )
        for g in groups:
            n_train, n_val = GROUPS[g]
            print(f"  {g}: {n_train} training, {n_val} validation rows")
        if dev == "cpu":
            print_estimate(rows)
        target = 5.0 if dev == "cuda" else 1.5
        at10 = [r for r in rows if r["k"] == 10 and r["group"] == "coarse"]
        if at10:
            print(
                f"  coarse group at K = 10: {at10[0]['ratio']:.2f}x per model in wall time, "
                f"{at10[0]['ratio_cpu']:.2f}x in CPU time (target >= {target:g}x on {dev})"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
