"""``opencsi export map.h5 --format release --out data.h5``: a store (or features file) in another layout."""

from __future__ import annotations

import argparse

from opencsi.commands.argtypes import int_at_least
from opencsi.errors import FormatError

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("source",)
OUTPUTS = ("out",)
FILE_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("source", help="an HDF5 store (opencsi convert/import-release) or a features.h5")
    parser.add_argument(
        "--format",
        choices=["release"],
        required=True,
        help="release: the published OpenCSI data.h5 layout (pandas table, keys X and y)",
    )
    parser.add_argument("--out", required=True, help="file to write")
    parser.add_argument(
        "--layout",
        choices=["interleaved", "blocked"],
        default="interleaved",
        help="order of the 8 floats per row (default A0 P0 A1 P1 ...)",
    )
    parser.add_argument("--chunk-snapshots", type=int_at_least(1), default=20_000)


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    import h5py

    from opencsi.formats import features, release, store

    try:
        with h5py.File(args.source, "r") as f:
            schema = f.attrs.get("schema")
            n_sc = int(f.attrs.get("n_subcarriers", 0))
    except OSError as exc:
        raise FormatError(
            f"{args.source}: not a readable HDF5 file, truncated or of another kind ({exc})"
        ) from exc
    if schema == store.SCHEMA:
        chunks = release.store_chunks(args.source, args.chunk_snapshots)
        points = n_sc
    elif schema == features.SCHEMA:
        chunks = release.features_chunks(args.source, args.chunk_snapshots)
        points = features.N_POINTS
    else:
        raise FormatError(f"{args.source}: neither an OpenCSI store nor a features file (schema {schema!r})")
    n = release.write_release(args.out, chunks, layout=args.layout)
    note = (
        ""
        if points == release.N_POINTS
        else (
            f" (the published file has {release.N_POINTS}; run `opencsi preprocess` first and export the "
            "features file for code that expects 39)"
        )
    )
    print(f"{args.out}: {n} snapshots x {points} points per port in the release layout{note}")
    return 0
