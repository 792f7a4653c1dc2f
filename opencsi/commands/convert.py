"""``opencsi convert MAPDIR --out map.h5``: a radio map folder (srsLTE files) into one HDF5 store."""

from __future__ import annotations

import argparse

from opencsi.commands.argtypes import float_in, int_in

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("map_dir",)
OUTPUTS = ("out",)
FILE_OUTPUTS = ("out",)
#: the most subcarriers a measurement has: 20 MHz LTE, 100 PRB x 12 (docs/reference.md, the cell)
MAX_SUBCARRIERS = 1200


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("map_dir", help="radio map folder (ce/, else/, info/, locations.json)")
    parser.add_argument("--out", required=True, help="the HDF5 store to write (e.g. map.h5)")
    parser.add_argument(
        "--n-subcarriers",
        type=int_in(1, MAX_SUBCARRIERS),
        default=None,
        help="subcarriers per measurement (default: inferred from the first file)",
    )
    parser.add_argument(
        "--max-repair-fraction",
        type=float_in(ge=0.0, le=1.0),
        default=None,
        help="drop a measurement missing more than this fraction of a port's subcarriers "
        "(default 0.05); fewer are interpolated and flagged",
    )
    parser.add_argument(
        "--compression",
        choices=["gzip", "lzf", "none"],
        default="gzip",
        help="gzip (default, readable by every HDF5 tool), lzf (faster, h5py only), none",
    )
    parser.add_argument("--no-hash", action="store_true", help="do not record SHA-256 of the source files")
    parser.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 when anything was lost: a byte skipped or cut off in any file, a "
        "measurement or record dropped (also by --n-subcarriers), a location or an "
        "else/info file without a valid record",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.core.progress import progress_bar
    from opencsi.formats.convert import convert_folder
    from opencsi.formats.srsfiles import MAX_REPAIR_FRACTION

    with progress_bar("convert", "loc", enabled=not args.no_progress) as bar:
        summary = convert_folder(
            args.map_dir,
            args.out,
            n_subcarriers=args.n_subcarriers,
            max_repair_fraction=MAX_REPAIR_FRACTION
            if args.max_repair_fraction is None
            else args.max_repair_fraction,
            compression=None if args.compression == "none" else args.compression,
            hash_sources=not args.no_hash,
            progress=bar.to,
        )
    for line in summary.lines():
        print(line)
    return 1 if (args.strict and summary.lossy) else 0
