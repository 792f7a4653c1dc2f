"""``opencsi plot INPUT --out DIR [--location ID]``: the figures of a radio map folder, a store or a
features file (survey, raw CSI, the preprocessing's stages, amplitude maps), as PNG files in DIR."""

from __future__ import annotations

import argparse

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("input",)
OUTPUTS = ("out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "input", help="a radio map folder (opencsi survey), a store (convert) or a features file (preprocess)"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the figures")
    parser.add_argument(
        "--location",
        type=int,
        default=None,
        help="the location to draw one stop of (default: the middle one)",
    )


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.plots.inputs import figures_of, kind_of

    kind = kind_of(args.input)
    figs = figures_of(args.input, args.out, location=args.location)
    print(f"{args.input} ({kind}): {len(figs)} figures in {args.out}")
    for path, caption in figs:
        print(f"  {path}: {caption}")
    return 0
