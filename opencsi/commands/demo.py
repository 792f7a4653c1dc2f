"""``opencsi demo --out DIR``: the whole mission in the twin, from an empty folder to a report.

Survey (the robot follows the tape, the radio records) -> convert (srsLTE files -> HDF5 store) ->
preprocess (-> features [N, 2, 39, 4]) -> localize (the paper's CNN, our best method and the baselines on
a location-disjoint split) -> ``DIR/report.html`` and ``DIR/report.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from opencsi.commands.argtypes import int_at_least
from opencsi.config import load_config

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("config", "floor")
OUTPUTS = ("out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    parser.add_argument(
        "--config", default=None, metavar="NAME|FILE", help="a built-in config (sim, paper) or a TOML file"
    )
    parser.add_argument("--floor", default=None, metavar="NAME|FILE", help="a built-in floor or a TOML file")
    parser.add_argument("--backend", choices=["sim"], default=None, help="the demo runs in the twin")
    parser.add_argument(
        "--size", choices=["demo", "ci"], default="demo", help="ci: the smaller end-to-end run"
    )
    parser.add_argument(
        "--workers", type=int_at_least(1), default=None, help="training workers (default: the CPUs)"
    )
    parser.add_argument("--no-progress", action="store_true")


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.mission.demo import run_demo

    config = load_config(args.config, floor=args.floor, backend=args.backend or "sim")
    info = run_demo(config, args.out, size=args.size, progress=not args.no_progress, workers=args.workers)
    print(f"opencsi demo: finished in {info['total_s']:.0f} s")
    for stage, t in info["stage_times_s"].items():
        print(f"  {stage:<11} {t:7.1f} s")
    print(f"report: {Path(info['report']['html']).resolve()}")
    print(f"        {Path(info['report']['md']).resolve()}")
    return 0
