"""``opencsi rooms``: the rooms of the library with their measured statistics.

The statistics (delay spread, K-factor per port, fingerprint correlation at 1/2/5/10 cm, band-power range
and small-scale spread per port, centroid baseline on the paper grid: :mod:`opencsi.twin.channel.stats`) are
measured by ``opencsi rooms --measure [NAME ...]`` (about 20 s a room on one core with the image-source
engine; ``--model sionna-rt`` measures them with Sionna RT, about 55x slower per path, so with fewer
positions) and kept beside each room as ``stats.json``, one entry per engine, each with the hash of the room
file it was measured on, and in its README between the ``<!-- stats -->`` markers (one engine: a table per
port; two: the engines side by side). Listing reads them and says when a room changed since.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import tomllib
from pathlib import Path

from opencsi._version import code_version
from opencsi.commands.argtypes import int_at_least
from opencsi.config import ChannelConfig
from opencsi.errors import ConfigError
from opencsi.registry import make_channel_model

STATS_FILE = "stats.json"
#: the built-in engines a room's statistics are measured with, in the README's column order
ENGINES = ("image-source", "sionna-rt")
#: ``(random positions, points per patch)`` by engine: Sionna RT traces about 55x slower per path than the
#: image-source engine on the CPU (docs/extending.md, "Channel model")
DEFAULT_COUNTS = {"image-source": (200, 12), "sionna-rt": (50, 4)}
MARK_BEGIN, MARK_END = "<!-- stats -->", "<!-- /stats -->"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("names", nargs="*", help="rooms to show or measure (default: all of the library)")
    parser.add_argument("--measure", action="store_true", help="measure the statistics and store them")
    parser.add_argument(
        "--model",
        default="image-source",
        choices=ENGINES,
        help="the channel engine measured (default image-source); the other engine's stored statistics stay",
    )
    parser.add_argument(
        "--positions",
        type=int_at_least(1),
        default=None,
        help="random positions measured (default 200; sionna-rt 50)",
    )
    parser.add_argument(
        "--per-patch",
        type=int_at_least(1),
        default=None,
        help="points per 50 cm patch for the band-power statistics (default 12; sionna-rt 4)",
    )
    parser.add_argument("--json", action="store_true", help="print the statistics as JSON")


def room_hash(room_file: Path) -> str:
    """A hash of what a room is, not how its file is written: the parsed TOML (comments and layout do not
    count) and, for a mesh room, the scene's bytes."""

    doc = tomllib.loads(room_file.read_text(encoding="utf-8"))
    h = hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode())
    mesh = doc.get("mesh")
    if isinstance(mesh, str) and (room_file.parent / mesh).is_file():
        h.update((room_file.parent / mesh).read_bytes())
    return h.hexdigest()[:16]


def measure(name: str, positions: int, model: str = "image-source", per_patch: int = 12) -> dict:
    """Measure one library room's statistics with a channel engine (default ``[channel]`` otherwise)."""

    # the library loads when the command runs: the parser imports every command module
    from opencsi.twin.channel.geometry import room_path
    from opencsi.twin.channel.stats import room_statistics
    from opencsi.twin.channel.twin import ChannelTwin

    cfg = dataclasses.replace(ChannelConfig(), room=name, model=model)
    twin = ChannelTwin(cfg, model=make_channel_model(cfg))
    stats = room_statistics(twin, n_positions=positions, per_patch=per_patch)
    stats["engine"] = model
    stats["room_hash"] = room_hash(room_path(name))
    stats["code_version"] = code_version()
    return stats


def read_stats(path: Path) -> dict[str, dict]:
    """A room's stored statistics by engine (``{}`` without a file); a file of one engine's statistics
    (before engines were keys) is the image-source engine's."""
    if not path.is_file():
        return {}
    doc = json.loads(path.read_text(encoding="utf-8"))
    if "engines" not in doc:
        return {"image-source": dict(doc, engine="image-source")}
    return {e: doc["engines"][e] for e in ENGINES if e in doc["engines"]} | {
        e: v for e, v in doc["engines"].items() if e not in ENGINES
    }


def write_stats(path: Path, room: str, by_engine: dict[str, dict]) -> None:
    doc = {"room": room, "engines": by_engine}
    path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")


def write_readme_stats(readme: Path, by_engine: dict[str, dict]) -> None:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.twin.channel.stats import format_engines, format_statistics

    first = next(iter(by_engine.values()))
    how = "; ".join(
        f"{e}: `opencsi rooms --measure {st['room']}"
        + ("" if e == "image-source" else f" --model {e}")
        + f"`, {st['positions']} random positions, {st.get('per_patch', 12)} points per patch, "
        f"code {st['code_version']}"
        for e, st in by_engine.items()
    )
    if len(by_engine) == 1:
        table = format_statistics(first)
        how = f"model {first['model']}, " + how
    else:
        table = format_engines(by_engine)
    block = f"{MARK_BEGIN}\n*Measured with {how}:*\n\n{table}\n{MARK_END}"
    text = readme.read_text(encoding="utf-8") if readme.is_file() else f"# Room `{first['room']}`\n\n"
    if MARK_BEGIN in text and MARK_END in text:
        head, rest = text.split(MARK_BEGIN, 1)
        text = head + block + rest.split(MARK_END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n## Measured statistics\n\n" + block + "\n"
    readme.write_text(text, encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.twin.channel.geometry import ROOMS, library_rooms, load_room, room_path

    names = args.names or library_rooms()
    for n in names:
        if n not in library_rooms():
            raise ConfigError(f"rooms: no room {n!r} in {ROOMS}; rooms: {', '.join(library_rooms())}")
    table = {}
    for name in names:
        folder = ROOMS / name
        by_engine = read_stats(folder / STATS_FILE)
        if args.measure:
            positions, per_patch = DEFAULT_COUNTS[args.model]
            by_engine[args.model] = measure(
                name,
                args.positions or positions,
                model=args.model,
                per_patch=args.per_patch or per_patch,
            )
            by_engine = {e: by_engine[e] for e in ENGINES if e in by_engine}
            write_stats(folder / STATS_FILE, name, by_engine)
            write_readme_stats(folder / "README.md", by_engine)
        table[name] = by_engine or None
        if args.json:
            continue
        room = load_room(name)
        print(f"{name}: {room.description or '(no description)'}")
        if not by_engine:
            print("  no statistics yet: opencsi rooms --measure " + name)
            continue
        current = room_hash(room_path(name))
        for engine, stats in by_engine.items():
            if stats.get("room_hash") != current:
                flag = "" if engine == "image-source" else f" --model {engine}"
                print(f"  ({engine} stale: the room changed since; opencsi rooms --measure {name}{flag})")
        if len(by_engine) > 1:
            # the library loads when the command runs: the parser imports every command module
            from opencsi.twin.channel.stats import format_engines

            print("  " + format_engines(by_engine).replace("\n", "\n  "))
            continue
        engine, stats = next(iter(by_engine.items()))
        ds = " / ".join(f"{v:.0f}" for v in stats["delay_spread_ns"])
        k = "-" if stats["k_factor_db"] is None else " / ".join(f"{v:.1f}" for v in stats["k_factor_db"])
        rng = " / ".join(f"{v:.1f}" for v in stats["band_power_range_db"])
        sd = " / ".join(f"{v:.2f}" for v in stats["small_scale_sd_db"])
        rho = "  ".join(f"{d} cm {v:.2f}" for d, v in stats["fingerprint_rho"].items())
        print(f"  {engine}: delay spread {ds} ns, K {k} dB (ports 0-3)")
        print(f"  band-power range {rng} dB, small-scale spread {sd} dB")
        print(f"  fingerprint correlation {rho}; centroid baseline {stats['centroid_median_cm']:.0f} cm")
    if args.json:
        print(json.dumps(table, indent=1))
    return 0
