"""``opencsi experiment random-tp|holes|spacing|line-out|buffer --features F --out DIR ...``"""

from __future__ import annotations

import argparse

from opencsi.experiments import ALL_METHODS as METHOD_NAMES
from opencsi.experiments import EXPERIMENTS as EXPERIMENT_NAMES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("experiment", choices=EXPERIMENT_NAMES, help="which experiment")
    parser.add_argument("--features", required=True, help="features.h5 (from `opencsi preprocess`)")
    parser.add_argument("--out", required=True, help="output folder (splits/, results/, plots/, summary.*)")
    parser.add_argument(
        "--model",
        "--models",
        dest="models",
        action="append",
        choices=METHOD_NAMES,
        help="method to run (repeatable; default: the scale's list)",
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds per split (default: the scale's)")
    parser.add_argument(
        "--scale",
        choices=("paper", "medium", "smoke"),
        default="smoke",
        help="seeds, dispositions, epochs and snapshots as the paper, reduced, or for CI",
    )
    parser.add_argument(
        "--snapshots-per-location",
        type=int,
        default=-1,
        help="snapshots kept per location, evenly spaced (default: the scale's; 0 = all)",
    )
    parser.add_argument("--epochs", type=int, default=None, help="maximum epochs (default: the scale's)")
    parser.add_argument(
        "--lr",
        type=float,
        default=None,
        help="learning rate of the paper's networks (default: the paper's per experiment)",
    )
    parser.add_argument("--weight-decay", type=float, default=None, help="Adam weight decay (default 1e-3)")
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or a Ray cluster",
    )
    parser.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    parser.add_argument("--workers", type=int, default=None, help="parallel workers (default: CPU count)")
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="torch device")
    parser.add_argument("--no-checkpoints", action="store_true", help="do not save network checkpoints")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--fresh", action="store_true", help="ignore results already in --out")


def run(args: argparse.Namespace) -> int:
    from opencsi.experiments.report import write_markdown
    from opencsi.experiments.runner import run_experiment

    spl = args.snapshots_per_location
    summary = run_experiment(
        args.experiment,
        args.features,
        args.out,
        scale=args.scale,
        methods=tuple(dict.fromkeys(args.models)) if args.models else None,
        seeds=args.seeds,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        device=args.device,
        snapshots_per_location=None if spl == 0 else spl,
        max_epochs=args.epochs,
        lr=args.lr,
        weight_decay=args.weight_decay,
        checkpoints=not args.no_checkpoints,
        plots=not args.no_plots,
        resume=not args.fresh,
    )
    print(write_markdown(summary))
    print(f"results in {args.out}")
    return 0
