"""``opencsi protocol --features F --out DIR``: the paper's whole localization protocol in one resumable
run (random TP, holes, spacing 2 ... 200 cm at the paper's models a disposition), one results file."""

from __future__ import annotations

import argparse

from opencsi.commands.argtypes import int_at_least
from opencsi.commands.experiment import add_precision_argument

INPUTS = ("features",)
OUTPUTS = ("out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from opencsi.experiments.protocol import EXPERIMENTS, METHODS, REDUCED_METHODS, REDUCED_MODELS

    parser.add_argument("--features", required=True, help="features.h5 (from `opencsi preprocess`)")
    parser.add_argument(
        "--out", required=True, help="output folder: one folder per experiment and protocol.npz"
    )
    parser.add_argument(
        "--reduced",
        action="store_true",
        help=f"{REDUCED_MODELS} models a disposition and the methods {', '.join(REDUCED_METHODS)} "
        "(labelled so in the results)",
    )
    parser.add_argument(
        "--models-per-disposition",
        type=int_at_least(1),
        default=None,
        help="models (seeds) per disposition instead of the paper's 10 (30 for spacing)",
    )
    parser.add_argument(
        "--model",
        dest="models",
        action="append",
        default=None,
        metavar="NAME",
        help=f"method (repeatable; default {', '.join(METHODS)})",
    )
    parser.add_argument(
        "--experiment",
        dest="experiments",
        action="append",
        default=None,
        choices=EXPERIMENTS,
        help="run only these experiments (repeatable; default all, in order)",
    )
    parser.add_argument(
        "--snapshots-per-location",
        type=int_at_least(0),
        default=0,
        help="snapshots kept per location (default 0 = all, as the paper)",
    )
    parser.add_argument(
        "--epochs", type=int_at_least(1), default=None, help="maximum epochs (default the paper's 100)"
    )
    parser.add_argument(
        "--reduction",
        dest="reductions",
        action="append",
        default=[],
        metavar="TEXT",
        help="a further reduction to record in the results' label (repeatable)",
    )
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="torch device")
    add_precision_argument(parser)
    parser.add_argument(
        "--workers", type=int_at_least(1), default=None, help="parallel workers (default: CPU count)"
    )


def run(args: argparse.Namespace) -> int:
    from opencsi.experiments.protocol import (
        EXPERIMENTS,
        METHODS,
        REDUCED_METHODS,
        REDUCED_MODELS,
        ProtocolPlan,
        run_protocol,
    )

    n = args.models_per_disposition or (REDUCED_MODELS if args.reduced else None)
    methods = tuple(args.models or (REDUCED_METHODS if args.reduced else METHODS))
    plan = ProtocolPlan(
        features=args.features,
        out=args.out,
        methods=methods,
        models_per_disposition=n,
        snapshots_per_location=args.snapshots_per_location or None,
        max_epochs=args.epochs,
        device=args.device,
        precision=args.precision,
        workers=args.workers,
        experiments=tuple(args.experiments or EXPERIMENTS),
        reductions=tuple(args.reductions),
    )
    meta = run_protocol(plan)
    print(f"{meta['label']}: {meta['models']} models, results in {args.out}/protocol.npz")
    return 0
