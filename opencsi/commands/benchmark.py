"""``opencsi benchmark --map NAME=F ... --model M ... --split S ... --out DIR`` and
``opencsi benchmark compare A/leaderboard.json B/leaderboard.json``."""

from __future__ import annotations

import argparse
from pathlib import Path

from opencsi.commands.argtypes import int_at_least
from opencsi.commands.experiment import add_method_arguments, method_choices
from opencsi.errors import ConfigError

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("maps", "compare", "localizer_config")
OUTPUTS = ("out", "compare_out")
FILE_OUTPUTS = ("compare_out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "compare",
        nargs="*",
        metavar="compare A B",
        help="compare two leaderboards: compare A/leaderboard.json B/leaderboard.json",
    )
    parser.add_argument(
        "--map",
        dest="maps",
        action="append",
        default=[],
        metavar="NAME=FILE",
        help="a named map: a features file or a radio map store (preprocessed first); repeatable",
    )
    parser.add_argument(
        "--split",
        dest="splits",
        action="append",
        default=[],
        metavar="SPLIT",
        help="random-tp, holes, spacing:CM, line-out, buffer:CM (repeatable)",
    )
    add_method_arguments(parser)
    parser.add_argument(
        "--seeds", type=int_at_least(1), default=None, help="seeds per split (default: the scale's)"
    )
    parser.add_argument(
        "--scale", choices=("paper", "medium", "smoke"), default="smoke", help="as `experiment`"
    )
    parser.add_argument(
        "--out", default=None, help="output folder (results/, splits/, plots/, leaderboard.*)"
    )
    parser.add_argument(
        "--epochs", type=int_at_least(1), default=None, help="maximum epochs (default: the scale's)"
    )
    parser.add_argument(
        "--snapshots-per-location",
        type=int_at_least(0),
        default=-1,
        help="as `experiment` (default: the scale's; 0 = all)",
    )
    parser.add_argument("--executor", choices=("local", "ray"), default="local", help="local pool or Ray")
    parser.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    parser.add_argument(
        "--workers", type=int_at_least(1), default=None, help="parallel workers (default: CPU count)"
    )
    parser.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="torch device")
    parser.add_argument(
        "--resume", action="store_true", default=True, help="skip tasks already done (default)"
    )
    parser.add_argument("--fresh", action="store_true", help="ignore results already in --out")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument(
        "--report-only", action="store_true", help="write the leaderboard from the results saved so far"
    )
    parser.add_argument(
        "--reference",
        default=None,
        metavar="NAME",
        help="the method the Δ column compares against (default: paper-cnn when it runs, else the first)",
    )
    parser.add_argument("--compare-out", default=None, help="with compare: also write the table to this file")


def _compare(args: argparse.Namespace) -> int:
    """``benchmark compare A B``: print (and with --compare-out write) the two leaderboards' table."""
    if args.compare[0] != "compare" or len(args.compare) != 3:
        raise ConfigError(f"expected `benchmark compare A B`, got {' '.join(args.compare)!r}")
    # the library loads when the command runs: the parser imports every command module
    from opencsi.experiments.leaderboard import compare, load_leaderboard
    from opencsi.experiments.tables import read_errors

    a, b = args.compare[1:]

    def errors_beside(board_path: str):
        p = Path(board_path).parent / "errors.csv"
        return read_errors(p) if p.exists() else None

    text = compare(load_leaderboard(a), load_leaderboard(b), a, b, errors_beside(a), errors_beside(b))
    print(text)
    if args.compare_out:
        from opencsi.core.atomic import atomic_write_text

        atomic_write_text(args.compare_out, text)
    return 0


def _choices(args: argparse.Namespace) -> list:
    """The methods the benchmark runs: those named on the command line, else the default choice."""
    # the library loads when the command runs: the parser imports every command module
    from opencsi.experiments import ALL_METHODS

    choices = method_choices(args, ALL_METHODS)
    if choices is None:
        # the library loads when the command runs: the parser imports every command module
        from opencsi.localization.seam import choose_methods

        choices = choose_methods(list(ALL_METHODS))
    return choices


def run(args: argparse.Namespace) -> int:
    """Compare two leaderboards, or run the benchmark into --out and print its leaderboard."""
    if args.compare:
        return _compare(args)
    if not args.out:
        raise ConfigError("--out DIR is required")
    # the library loads when the command runs: the parser imports every command module
    from opencsi.experiments.benchmark import parse_map, run_benchmark
    from opencsi.experiments.leaderboard import write_markdown

    maps = dict(parse_map(m) for m in args.maps)
    if len(maps) != len(args.maps):
        raise ConfigError("--map: two maps have the same name")
    choices = _choices(args)
    spl = args.snapshots_per_location
    board = run_benchmark(
        maps,
        args.splits or ["random-tp"],
        choices,
        args.out,
        scale=args.scale,
        seeds=args.seeds,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        device=args.device,
        max_epochs=args.epochs,
        budget_s=args.budget_s,
        snapshots_per_location=None if spl == 0 else spl,
        resume=not args.fresh,
        plots=not args.no_plots,
        report_only=args.report_only,
        reference=args.reference,
        batch_seeds=not args.no_batch_seeds,
    )
    print(write_markdown(board))
    print(f"leaderboard in {args.out}/leaderboard.{{json,md,html,csv}}, per-location errors in errors.csv")
    return 0
