"""``opencsi import-release data.h5 --out map.h5``: the published OpenCSI data into an HDF5 store."""

from __future__ import annotations

import argparse

from opencsi.commands.argtypes import int_at_least

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("data_h5",)
OUTPUTS = ("out",)
FILE_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("data_h5", help="the published data.h5 (pandas HDFStore, keys X and y)")
    parser.add_argument("--out", required=True, help="the HDF5 store to write")
    parser.add_argument(
        "--layout",
        choices=["auto", "interleaved", "blocked"],
        default="auto",
        help="order of the 8 floats: A0 P0 A1 P1 ... (interleaved) or A0..A3 P0..P3 "
        "(blocked); auto decides from the signs of the data",
    )
    parser.add_argument(
        "--chunk-snapshots",
        type=int_at_least(1),
        default=20_000,
        help="snapshots read at a time (memory ~ 2.2 kB each; default 20000)",
    )
    parser.add_argument("--compression", choices=["gzip", "lzf", "none"], default="gzip")
    parser.add_argument("--no-hash", action="store_true", help="skip the SHA-256 of the source")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.core.progress import progress_bar
    from opencsi.formats.release import import_release

    with progress_bar("import", "snap", enabled=not args.no_progress) as bar:
        rep = import_release(
            args.data_h5,
            args.out,
            layout=args.layout,
            chunk_snapshots=args.chunk_snapshots,
            compression=None if args.compression == "none" else args.compression,
            hash_source=not args.no_hash,
            progress=bar.to,
        )
    print(
        f"{args.out}: {rep.n_snapshots} snapshots of {rep.n_fingerprints} fingerprints, {rep.n_points} "
        f"points per port ({rep.layout} amplitude/phase)"
    )
    for d in rep.differences:
        print(f"  differs from the published data.h5: {d}")
    for p in rep.problems[:10]:
        print(f"  problem: {p}")
    if len(rep.problems) > 10:
        print(f"  ... {len(rep.problems) - 10} more problem(s): the provenance of {args.out} lists all")
    return 0
