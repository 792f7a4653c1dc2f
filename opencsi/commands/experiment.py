"""``opencsi experiment SPLIT[:ARG] --features F --out DIR ...``: one split protocol (random-tp, holes,
spacing, line-out, buffer, or a plugin's) run over methods and seeds."""

from __future__ import annotations

import argparse

from opencsi.commands.argtypes import finite_float, int_at_least
from opencsi.experiments import ALL_METHODS as METHOD_NAMES
from opencsi.experiments import EXPERIMENTS as EXPERIMENT_NAMES


def add_method_arguments(parser: argparse.ArgumentParser) -> None:
    """``--model``, ``--model-param``, ``--localizer-config``, ``--budget-s`` and ``--no-batch-seeds``
    (experiment, benchmark)."""
    parser.add_argument(
        "--model",
        "--models",
        dest="models",
        action="append",
        metavar="[NAME=]SPEC",
        help="method to run (repeatable; default: the scale's list): a built-in "
        f"({', '.join(METHOD_NAMES)}), an installed plugin, package.module:Name or path/to/file.py:Name, "
        "optionally named NAME=SPEC",
    )
    parser.add_argument(
        "--model-param",
        dest="model_params",
        action="append",
        default=[],
        metavar="NAME.key=value",
        help="a parameter of a method's constructor (repeatable; value as TOML: 3, 1e-3, [1, 3], true)",
    )
    parser.add_argument(
        "--localizer-config",
        default=None,
        metavar="FILE.toml",
        help="[localizer.NAME] tables: kind = the spec (default NAME), other keys its parameters",
    )
    parser.add_argument(
        "--budget-s",
        type=finite_float(gt=0.0),
        default=None,
        help="wall-time budget per task for fit + predict, seconds; a method over it fails, naming itself",
    )
    parser.add_argument(
        "--no-batch-seeds",
        action="store_true",
        help="train every seed alone (default: the seeds of a split and network train as one batched "
        "program, each member as it would alone, with its own result file)",
    )


def method_choices(args: argparse.Namespace, default: tuple[str, ...] | None = None):
    """The run's :class:`~opencsi.localization.seam.MethodChoice` list, or ``None`` for the scale's."""
    # the library loads when the command runs: the parser imports every command module
    from opencsi.localization.seam import choose_methods

    models = list(dict.fromkeys(args.models or ()))
    if not models and not args.model_params and not args.localizer_config:
        return None
    if not models:
        # the library loads when the command runs: the parser imports every command module
        from opencsi.localization.seam import localizer_tables

        tables = list(localizer_tables(args.localizer_config)) if args.localizer_config else []
        models = list(dict.fromkeys([*(default or ()), *tables]))
    return choose_methods(models, args.model_params, args.localizer_config)


def add_precision_argument(parser: argparse.ArgumentParser) -> None:
    """``--precision`` (experiment, protocol)."""
    parser.add_argument(
        "--precision",
        choices=("fp32", "tf32", "bf16"),
        default="fp32",
        help="the networks' arithmetic: fp32 (the paper's, default), tf32 (TF32 products on CUDA), bf16 "
        "(bfloat16 autocast; loss and optimiser in fp32)",
    )


#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("features", "localizer_config")
OUTPUTS = ("out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "experiment",
        metavar="SPLIT[:ARG]",
        help=f"the split protocol: a built-in ({', '.join(EXPERIMENT_NAMES)}; spacing:CM and buffer:CM "
        "run one value), an installed plugin, package.module:Name or path/to/file.py:Name",
    )
    parser.add_argument("--features", required=True, help="features.h5 (from `opencsi preprocess`)")
    parser.add_argument("--out", required=True, help="output folder (splits/, results/, plots/, summary.*)")
    add_method_arguments(parser)
    parser.add_argument(
        "--seeds", type=int_at_least(1), default=None, help="seeds per split (default: the scale's)"
    )
    parser.add_argument(
        "--scale",
        choices=("paper", "medium", "smoke"),
        default="smoke",
        help="seeds, dispositions, epochs and snapshots as the paper, reduced, or for CI",
    )
    parser.add_argument(
        "--snapshots-per-location",
        type=int_at_least(0),
        default=-1,
        help="snapshots kept per location, evenly spaced (default: the scale's; 0 = all)",
    )
    parser.add_argument(
        "--epochs", type=int_at_least(1), default=None, help="maximum epochs (default: the scale's)"
    )
    parser.add_argument(
        "--lr",
        type=finite_float(gt=0.0),
        default=None,
        help="learning rate of the paper's networks (default: the paper's per experiment)",
    )
    parser.add_argument(
        "--weight-decay", type=finite_float(ge=0.0), default=None, help="Adam weight decay (default 1e-3)"
    )
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or a Ray cluster",
    )
    parser.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    parser.add_argument(
        "--workers", type=int_at_least(1), default=None, help="parallel workers (default: CPU count)"
    )
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="torch device")
    add_precision_argument(parser)
    parser.add_argument("--no-checkpoints", action="store_true", help="do not save network checkpoints")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--fresh", action="store_true", help="ignore results already in --out")


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.experiments.report import write_markdown
    from opencsi.experiments.runner import SCALES, run_experiment

    spl = args.snapshots_per_location
    choices = method_choices(args, SCALES[args.scale].methods)
    summary = run_experiment(
        args.experiment,
        args.features,
        args.out,
        scale=args.scale,
        methods=tuple(f"{c.name}={c.spec}" for c in choices) if choices else None,
        method_params={c.name: dict(c.params) for c in choices} if choices else None,
        budget_s=args.budget_s,
        seeds=args.seeds,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        device=args.device,
        precision=args.precision,
        batch_seeds=not args.no_batch_seeds,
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
