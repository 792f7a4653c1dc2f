"""``opencsi srsran``: srsRAN 4G with the CSI-recording patch.

``opencsi srsran build --source DIR`` builds the patched ``srsue`` and ``srsenb`` and the cross-check
programs into a cache keyed by tag and patch (``opencsi.hardware.srsran.build``), prints where they are and
how long it took; a second call does nothing. ``opencsi srsran where`` prints the build found (exit 1 when
there is none).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from opencsi.commands.argtypes import int_at_least


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="build the patched srsue/srsenb and the cross-check programs")
    b.add_argument(
        "--source", required=True, type=Path, help="a srsRAN 4G release_23_11 source folder (read only)"
    )
    b.add_argument(
        "--cache",
        type=Path,
        default=None,
        help="cache root (default $OPENCSI_SRSRAN_CACHE or ~/.cache/opencsi/srsran)",
    )
    b.add_argument("--jobs", type=int_at_least(1), default=2, help="parallel compile jobs (default 2)")
    b.add_argument("--nice", type=int, default=10, help="niceness of the compile (default 10; 0: none)")
    w = sub.add_parser("where", help="print the build this checkout's patch has, if any")
    w.add_argument("--cache", type=Path, default=None, help="cache root (as for build)")
    w.add_argument("--json", action="store_true", help="print build.json")


def run(args: argparse.Namespace) -> int:
    from opencsi.hardware.srsran import build as srsbuild

    if args.action == "where":
        found = srsbuild.find_build(args.cache)
        if found is None:
            print(f"no srsRAN build for patch {srsbuild.patch_hash()}: {srsbuild.HOW_TO_BUILD}")
            return 1
        print(json.dumps(found.stamp, indent=2) if args.json else found.root)
        return 0
    result, did_work = srsbuild.build(
        args.source, cache=args.cache, jobs=args.jobs, nice=args.nice, say=print
    )
    if did_work:
        print(
            f"built in {result.build_s / 60:.1f} min ({result.stamp['jobs']} jobs, "
            f"{result.stamp['cpu_count']} CPUs): {result.root}"
        )
    else:
        print(f"up to date (built in {result.build_s / 60:.1f} min earlier): {result.root}")
    for name, path in result.stamp["binaries"].items():
        print(f"  {name:20s} {path}")
    return 0
