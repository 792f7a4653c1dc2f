"""The ``opencsi`` command line.

Each subcommand lives in its own module under :mod:`opencsi.commands` with two functions:
``add_arguments(parser)`` (light: no heavy imports) and ``run(args) -> int`` (imports what it needs).
The commands parse arguments, call the library and print; the work is the library's.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from opencsi._version import code_version
from opencsi.errors import OpenCSIError

#: name -> (module under opencsi.commands, one-line help). Order is the order of ``--help``.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "config": ("config", "show or check a configuration file"),
    "survey": ("survey", "drive the rig along the taped lines and record a radio map folder"),
    "convert": ("convert", "convert a radio map folder (srsLTE files) into one HDF5 store"),
    "import-release": ("import_release", "import the published OpenCSI data.h5 into an HDF5 store"),
    "export": ("export", "export an HDF5 store, for example in the published release layout"),
    "preprocess": ("preprocess", "run the paper's preprocessing: store -> features [N, 2, 39, 4]"),
    "experiment": (
        "experiment",
        "run a localization experiment on a split protocol (random-tp, holes, spacing, line-out, buffer, "
        "or yours)",
    ),
    "benchmark": ("benchmark", "compare localization methods over named maps, splits and seeds"),
    "generate": ("generate", "generate a synthetic radio map from the channel twin, no robot"),
    "rooms": ("rooms", "list the channel twin's rooms with their measured statistics"),
    "plot": ("plot", "plot CSI, pipeline steps or a survey"),
    "follow": ("follow", "drive, score, film and tune line followers on a floor or the suite"),
    "demo": ("demo", "the whole mission in the twin: survey, convert, preprocess, localize, report"),
}

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="opencsi",
        description="OpenCSI Twin: CSI-based indoor localization, in a digital twin or on the real rig.",
    )
    parser.add_argument("--version", action="version", version=f"opencsi {code_version()}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        mod = importlib.import_module(f"opencsi.commands.{module}")
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
        format="%(levelname)s %(name)s: %(message)s",
    )
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return int(args._module.run(args) or 0)
    except OpenCSIError as exc:
        print(f"opencsi {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"opencsi {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
