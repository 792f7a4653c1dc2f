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
    x = sub.add_parser("crosscheck", help="srsRAN's estimator beside lte.py's on the twin's 4-port signal")
    x.add_argument("--out", type=Path, default=Path("docs/results/srslte-crosscheck"), help="results folder")
    x.add_argument("--locations", type=int_at_least(1), default=5, help="random locations (default 5)")
    x.add_argument(
        "--subframes", type=int_at_least(40), default=140, help="subframes per location (default 140)"
    )
    x.add_argument("--seed", type=int, default=0, help="the one seed (default 0)")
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
    if args.action == "crosscheck":
        return _crosscheck(args, srsbuild)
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


#: the two runs of the cross-check: srsue's default ``phy.cfo_ref_mask`` and the reference-signal CFO
#: estimate switched off (it misreads 4-port cells: docs/results/srslte-crosscheck/README.md)
VARIANTS = {"srsue-defaults": 1023, "cfo-ref-off": 0}


def _crosscheck(args: argparse.Namespace, srsbuild) -> int:
    from opencsi.config import load_config
    from opencsi.errors import OpenCSIError
    from opencsi.hardware.srsran import xcheck_run as xr
    from opencsi.registry import make_channel

    build = srsbuild.find_build()
    if build is None:
        raise OpenCSIError(f"no srsRAN build for patch {srsbuild.patch_hash()}: {srsbuild.HOW_TO_BUILD}")
    twin = make_channel(load_config(None), args.seed)
    tables, results = [], {}
    for name, mask in VARIANTS.items():
        s = xr.Settings(
            n_locations=args.locations, n_subframes=args.subframes, cfo_ref_mask=mask, seed=args.seed
        )
        print(f"{name}: {args.locations} locations x {len(s.snrs_db)} SNRs ...", flush=True)
        results[name] = xr.run(build, twin, args.out / name, s)
        print(f"  {results[name]['wall_s']:.0f} s")
        tables.append(xr.report_markdown(results[name], f"{name} (phy.cfo_ref_mask = {mask})"))
    (args.out / "tables.md").write_text(
        "<!-- written by `opencsi srsran crosscheck`; edit the program, not this file -->\n\n"
        + "\n".join(tables)
    )
    example = args.out / "cfo-ref-off" / "example.npz"
    if example.exists():
        import numpy as np

        xr.plot_example(dict(np.load(example)), args.out / "amplitude_phase.png")
    print(f"wrote {args.out / 'tables.md'}")
    return 0
