"""``opencsi generate --config FILE --out map.h5``: a synthetic radio map from the channel twin, no robot.

Several configs (rooms) or seeds make several maps, one task each, run by the local process pool or, with
``--executor ray [--address ...]``, on a Ray cluster; ``--out`` is then a folder.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from opencsi.commands.argtypes import int_at_least
from opencsi.config import load_config

#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("config", "room")
OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        type=Path,
        action="append",
        default=None,
        help="config file (repeat for several rooms; default: the built-in sim config)",
    )
    parser.add_argument("--out", type=Path, required=True, help="map.h5, or a folder for several maps")
    parser.add_argument(
        "--seeds",
        type=int_at_least(1),
        default=1,
        help="maps per config with channel seeds 0..N-1 "
        "offset by [channel] seed (default 1: the config's seed)",
    )
    parser.add_argument(
        "--subframes",
        type=int_at_least(1),
        default=None,
        help="subframes per location (default [survey] subframes_per_stop)",
    )
    parser.add_argument(
        "--room",
        default=None,
        help="a room of the library (opencsi rooms) or a room .toml; overrides [channel] room and uses the "
        "room's own Dots",
    )
    parser.add_argument(
        "--chunk-locations", type=int_at_least(1), default=8, help="locations generated at a time"
    )
    parser.add_argument("--executor", choices=["local", "ray"], default="local")
    parser.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    parser.add_argument(
        "--workers", type=int_at_least(1), default=None, help="parallel maps (default: the CPUs)"
    )


def run(args: argparse.Namespace) -> int:
    # the library loads when the command runs: the parser imports every command module
    from opencsi.acquisition.generate import generate_map, run_generate_task, with_room

    configs = args.config or [None]
    if args.room is not None:
        # the library loads when the command runs: the parser imports every command module
        from opencsi.twin.channel.geometry import load_room

        load_room(args.room)  # a bad room is an error before anything starts
    tasks = []
    for cfg_path in configs:
        base_seed = load_config(cfg_path, backend="sim").channel.seed  # validates every file up front
        for k in range(args.seeds):
            stem = Path(cfg_path).stem if cfg_path else "sim"
            tasks.append(
                {
                    "config": str(cfg_path) if cfg_path else None,
                    "seed": base_seed + k,
                    "n_subframes": args.subframes,
                    "chunk_locations": args.chunk_locations,
                    "room": args.room,
                    "name": f"{stem}{'-' + Path(args.room).stem if args.room else ''}-seed{base_seed + k}",
                }
            )
    if len(tasks) == 1 and args.out.suffix == ".h5":
        t = tasks[0]
        label = _channel_plugin(t["config"])
        if label is not None:  # a user's channel model: in a worker of its own (opencsi.core.sandbox)
            from opencsi.core.sandbox import limit_for, run_isolated

            job = {**t, "out": str(args.out)}
            job.pop("name")
            print(
                json.dumps(
                    run_isolated(run_generate_task, job, label=label, limit_s=limit_for(None)), indent=2
                )
            )
            return 0
        summary = generate_map(
            with_room(load_config(t["config"], backend="sim"), t["room"]),
            args.out,
            seed=t["seed"],
            n_subframes=t["n_subframes"],
            chunk_locations=t["chunk_locations"],
        )
        print(json.dumps(summary, indent=2))
        return 0
    # the library loads when the command runs: the parser imports every command module
    from opencsi.core.executors import run_sweep

    args.out.mkdir(parents=True, exist_ok=True)
    for t in tasks:
        t["out"] = str(args.out / f"{t.pop('name')}.h5")

    def crashed(task: dict, exc: BaseException) -> dict:
        return {"error": f"{task['out']}: {type(exc).__name__}: {exc}"}

    def done(task: dict, res: dict) -> None:
        if "error" not in res:
            print(f"wrote {res['path']} ({res['locations']} locations)")

    results = run_sweep(
        tasks,
        executor=args.executor,
        workers=args.workers,
        address=args.address,
        fn=run_generate_task,
        on_result=done,
        on_crash=crashed,
    )
    print(json.dumps(results, indent=2))
    failed = [r["error"] for r in results if "error" in r]
    if failed:
        from opencsi.errors import OpenCSIError

        raise OpenCSIError(
            f"{len(failed)} of {len(results)} maps failed, the others are written; first: {failed[0]}"
        )
    return 0


def _channel_plugin(config_path: str | None) -> str | None:
    """``channel plug-in SPEC`` when the config's ``[channel] model`` is a user's, else None."""
    from opencsi.config import load_config
    from opencsi.parts import plugins

    spec = str(load_config(config_path, backend="sim").channel.model)
    return None if plugins.is_builtin("channel", spec) else f"channel plug-in {spec!r}"
