"""``opencsi config show|check [NAME|FILE] [--floor NAME|FILE]``: print the resolved config, or check it.

``show`` starts with where each part came from: a built-in (inside the installed package) or a user file.
"""

from __future__ import annotations

import argparse
import sys

from opencsi.config import dumps_toml, load_config
from opencsi.core.paths import asset, origin, resolve
from opencsi.registry import check_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "action", choices=["show", "check"], help="show: print the resolved config; check: validate"
    )
    parser.add_argument(
        "file",
        nargs="?",
        default=None,
        metavar="NAME|FILE",
        help="a built-in config (sim, paper, hardware) or a TOML file (default: the built-in sim defaults)",
    )
    parser.add_argument("--floor", default=None, metavar="NAME|FILE", help="a built-in floor or a TOML file")
    parser.add_argument("--backend", choices=["sim", "hardware"], default=None, help="override the backend")


def origins(config) -> list[tuple[str, str]]:
    """``(part, where it came from)`` for the config file, the floor, the room and the robot twin's files."""
    default = f"the built-in defaults (spelled out in {origin(asset('configs/sim.toml'))})"
    rows = [("config", origin(config.source) if config.source else default)]
    rows.append(("floor", origin(config.floor_source) if config.floor_source else "the config's [floor]"))
    rows.append(("room", origin(resolve("room", config.channel.room))))
    if config.backend == "sim":
        rows.append(("robot body", origin(asset("thymio/thymio.urdf"))))
        rows.append(("robot params", origin(asset("thymio/twin.toml"))))
    return rows


def run(args: argparse.Namespace) -> int:
    config = load_config(args.file, floor=args.floor, backend=args.backend)
    parts = check_config(config)  # what a run checks before it starts: URL and backend, every part, its keys
    if args.action == "show":
        rows = origins(config)
        width = max(len(part) for part, _ in rows)
        for part, where in rows:
            sys.stdout.write(f"# {part + ':':<{width + 1}} {where}\n")
        sys.stdout.write(dumps_toml(config))
    else:
        print(f"{config.source or 'built-in defaults'}: ok (backend {config.backend}); a run builds:")
        for part in parts:
            print(f"  {part.describe()}")
    return 0
