"""``opencsi preprocess map.h5 --out features.h5``: the paper's pipeline, store -> features [N, 2, 39, 4]."""

from __future__ import annotations

import argparse
import sys

from opencsi.commands.argtypes import finite_float, float_in, int_at_least, int_in
from opencsi.preprocessing import STEP_NAMES, PipelineConfig, preprocess_store

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("store",)
OUTPUTS = ("out", "report_json")
FILE_OUTPUTS = ("out", "report_json")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = PipelineConfig()
    parser.add_argument("store", help="HDF5 store (opencsi convert or import-release)")
    parser.add_argument("--out", required=True, help="features file to write (features.h5)")
    parser.add_argument(
        "--skip",
        action="append",
        default=[],
        choices=list(STEP_NAMES),
        metavar="STEP",
        help=f"turn a step off (repeatable); steps: {', '.join(STEP_NAMES)}",
    )
    parser.add_argument(
        "--third-offset", type=int_in(0, 2), default=d.third_offset, help="every_third: first kept"
    )
    parser.add_argument("--repair-max-fraction", type=float_in(ge=0.0, le=1.0), default=d.repair_max_fraction)
    parser.add_argument(
        "--valid-rel",
        type=float_in(ge=0.0, le=1.0),
        default=d.valid_rel,
        help="drop_reduced: valid when amplitude > this x the largest (default 0.1)",
    )
    parser.add_argument("--min-valid-fraction", type=float_in(ge=0.0, le=1.0), default=d.min_valid_fraction)
    parser.add_argument("--max-jump-rad", type=finite_float(gt=0.0), default=d.max_jump_rad)
    parser.add_argument("--ma-window", type=int_at_least(1), default=d.ma_window)
    parser.add_argument("--keep-every", type=int_at_least(1), default=d.keep_every)
    parser.add_argument(
        "--align-ports",
        action="store_true",
        help="shift each port by 2 pi multiples so its mean phase is nearest 0 (not in the "
        "paper: removes the 2 pi ambiguity between ports that unwrapping leaves)",
    )
    parser.add_argument(
        "--chunk-rows", type=int_at_least(1), default=4096, help="snapshots per batch (memory bound)"
    )
    parser.add_argument("--no-hash", action="store_true", help="skip the SHA-256 of the store")
    parser.add_argument("--report-json", default=None, help="also write the drop report to this file")
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    try:
        cfg = PipelineConfig(
            steps=tuple(s for s in STEP_NAMES if s not in args.skip),
            third_offset=args.third_offset,
            repair_max_fraction=args.repair_max_fraction,
            valid_rel=args.valid_rel,
            min_valid_fraction=args.min_valid_fraction,
            max_jump_rad=args.max_jump_rad,
            ma_window=args.ma_window,
            keep_every=args.keep_every,
            align_ports=args.align_ports,
        )
    except ValueError as exc:
        print(f"opencsi preprocess: error: {exc}", file=sys.stderr)
        return 2
    # the library loads when the command runs: the parser imports every command module
    from opencsi.core.progress import progress_bar

    with progress_bar("preprocess", "snap", enabled=not args.no_progress) as bar:
        rep = preprocess_store(
            args.store,
            args.out,
            cfg,
            chunk_rows=args.chunk_rows,
            hash_source=not args.no_hash,
            progress=bar.to,
        )
    print(f"{args.out}:")
    for line in rep.lines():
        print(f"  {line}")
    if args.report_json:
        from opencsi.core.atomic import atomic_write_json

        atomic_write_json(args.report_json, rep.as_dict())
    return 0
