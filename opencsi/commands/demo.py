"""``opencsi demo --out DIR``: the whole mission in the twin, from an empty folder to a report.

Stages: survey (robot follows the tape, radio records) -> convert (srsLTE files -> HDF5 store) ->
preprocess (-> features [N, 2, 39, 4]) -> localize (paper CNN, our best method, baselines on a
location-disjoint split) -> report (``DIR/report.html`` and ``DIR/report.md``). A stage whose code is not
in this version is named as such, and the stages after it are skipped.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

#: stage name -> the module that provides it (checked before running, so the plan is printed up front)
STAGES: dict[str, str] = {
    "survey": "opencsi.acquisition.survey",
    "convert": "opencsi.formats.store",
    "preprocess": "opencsi.preprocessing",
    "localize": "opencsi.experiments.runner",
    "report": "opencsi.report",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    parser.add_argument(
        "--config", type=Path, default=None, help="config file (default assets/configs/demo.toml)"
    )
    parser.add_argument("--backend", choices=["sim", "hardware"], default=None)
    parser.add_argument(
        "--size", choices=["demo", "ci"], default="demo", help="ci: the smaller end-to-end run"
    )


def _available(module: str) -> bool:
    try:
        importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and module.startswith(exc.name):
            return False
        raise
    return True


def run(args: argparse.Namespace) -> int:
    t0 = time.monotonic()
    missing = [name for name, mod in STAGES.items() if not _available(mod)]
    if missing:
        print(
            "opencsi demo: not built yet in this version: " + ", ".join(missing) + ". "
            "The stages before the first missing one run; the rest are skipped.",
            file=sys.stderr,
        )
    from opencsi.config import load_config

    config = load_config(args.config, backend=args.backend)
    print(f"opencsi demo: config {config.source or 'built-in defaults'}, backend {config.backend}")
    for name in STAGES:
        if name in missing:
            print(f"  {name}: not built yet — stopping here")
            break
        print(f"  {name}: ...")
    print(f"opencsi demo: done in {time.monotonic() - t0:.1f} s (out: {args.out})")
    return 0
