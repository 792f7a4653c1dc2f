"""Training throughput of the paper's CNN (samples/s at batch 512) beside the machine's matmul rate.

    python -m tests.benchmarks.bench_training [--steps 30] [--threads N] [--matmul-n 2048]

Both are measured in the same run with the same torch thread count: the matmul rate (float32 n x n
products, median of repeats) is the anchor; the FLOP count of a training step (12.13 MFLOP per sample,
:func:`opencsi.localization.models.paper_cnn_flops`) turns it into the samples/s the machine allows, and
the benchmark prints the measured training rate as a percentage of that (target >= 40 %). The figure is
noisy on a shared machine: medians of repeated steps.
"""

from __future__ import annotations

import argparse
import statistics
import time


def matmul_gflops(n: int, repeats: int) -> float:
    import torch

    a = torch.randn(n, n)
    b = torch.randn(n, n)
    a @ b
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        a @ b
        times.append(time.perf_counter() - t)
    return 2.0 * n**3 / statistics.median(times) / 1e9


def training_samples_per_s(steps: int, batch: int, warmup: int = 3) -> float:
    import torch

    from opencsi.localization.models import PaperCNN, paper_loss

    torch.manual_seed(0)
    model = PaperCNN().train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3, weight_decay=1e-3)
    x = torch.randn(batch, 2, 39, 4)
    y = torch.randn(batch, 2)
    times = []
    for i in range(warmup + steps):
        t = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        paper_loss(model(x), y).backward()
        opt.step()
        if i >= warmup:
            times.append(time.perf_counter() - t)
    return batch / statistics.median(times)


def run(
    steps: int = 30, batch: int = 512, matmul_n: int = 2048, threads: int | None = None
) -> dict[str, float]:
    import torch

    from opencsi.localization.models import paper_cnn_flops

    if threads:
        torch.set_num_threads(threads)
    flops = paper_cnn_flops()["train"]
    mm1 = matmul_gflops(matmul_n, max(3, steps // 3))
    sps = training_samples_per_s(steps, batch)
    mm2 = matmul_gflops(matmul_n, max(3, steps // 3))
    mm = statistics.median([mm1, mm2])
    allowed = mm * 1e9 / flops
    return {
        "threads": torch.get_num_threads(),
        "batch": batch,
        "samples_per_s": sps,
        "train_gflops": sps * flops / 1e9,
        "matmul_gflops": mm,
        "allowed_samples_per_s": allowed,
        "percent_of_allowed": 100.0 * sps / allowed,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--batch", type=int, default=512)
    p.add_argument("--matmul-n", type=int, default=2048)
    p.add_argument("--threads", type=int, default=None)
    a = p.parse_args(argv)
    r = run(a.steps, a.batch, a.matmul_n, a.threads)
    print(
        f"paper CNN training, batch {r['batch']}, {r['threads']} torch threads "
        "(shared CPU: other jobs may be running)"
    )
    print(
        f"  training:  {r['samples_per_s']:9.0f} samples/s = {r['train_gflops']:7.1f} GFLOP/s "
        "(12.13 MFLOP/sample)"
    )
    print(
        f"  matmul:    {r['matmul_gflops']:9.1f} GFLOP/s (float32 {a.matmul_n}^2, same run) -> allows "
        f"{r['allowed_samples_per_s']:.0f} samples/s"
    )
    print(f"  ratio:     {r['percent_of_allowed']:9.1f} % of what the FLOP count allows (target >= 40 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
