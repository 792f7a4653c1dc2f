"""``opencsi follow``: the line-follower workbench.

``opencsi follow --config F --out DIR [--follower SPEC ...] [--floor NAME|FILE ...] [--suite] [--video]
[--gui]`` drives every line of the floor (the config's, each ``--floor``, or every floor of the built-in
suite with ``--suite``) with each follower, no radio needed, and writes ``DIR/metrics.json``,
``DIR/trajectories/FOLLOWER_FLOOR_LINE.csv``, ``DIR/report.html`` / ``report.md`` and, with ``--video``,
``DIR/FOLLOWER_FLOOR_LINE.mp4``.

``--floor`` means what it means to ``opencsi survey``: a built-in floor by name (``paper``, ``curve``, every
suite floor such as ``s-bend``) or a TOML file, whose ``[floor]`` replaces the config's and whose
``[survey]`` keys win; with ``--suite`` it picks suite floors (scored by their criteria).

``opencsi follow tune --config F --out DIR --param kp=20:120 --param kd=0:10 --trials N
[--objective cross_track_rms_m] [--suite]`` searches a follower's parameters with Optuna and writes the
best as a ``[follower]`` snippet (``DIR/best.toml``) and a plot of the search.

A follower is a spec (``pid``, ``original``, ``package.module:Name``, ``path/to/file.py:Name``), a TOML
file with a ``[follower]`` table (such as ``best.toml``) or a trained policy's Stable-Baselines3 model
file (``policy.zip``, :mod:`opencsi.workbench.policy`); without ``--follower``, the config's. With
``--suite`` the floors come from the suite and everything else (robot, survey loop, the default follower)
from ``--config``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from opencsi.commands.argtypes import finite_float, int_at_least
from opencsi.workbench.run import FloorChoice, FollowerChoice

EXIT_FOLLOWER = 2
#: Ctrl-C (128 + SIGINT, as a shell reports it)
EXIT_INTERRUPTED = 130


#: the arguments that name the command's inputs and outputs (argparse dests): an output that is, or
#: lies inside, an input is refused before any work (:func:`opencsi.commands.outputs.check_outputs`), as
#: is a file output that is a folder, a folder output that is a file, or one that cannot be written
INPUTS = ("config", "follower", "suite_index")
OUTPUTS = ("out",)
DIR_OUTPUTS = ("out",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", nargs="?", choices=["tune"], help="tune: search a follower's parameters")
    parser.add_argument(
        "--config", default=None, metavar="FILE", help="a TOML config (floor, robot, follower)"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="the folder to write")
    parser.add_argument(
        "--follower",
        action="append",
        default=None,
        metavar="SPEC",
        help="a follower spec, a TOML file with a [follower] table, or a trained policy's .zip "
        "(Stable-Baselines3; repeat; default: the config's)",
    )
    parser.add_argument("--suite", action="store_true", help="drive the floor suite (assets/floors/suite/)")
    parser.add_argument(
        "--suite-index", default=None, metavar="FILE", help="another suite index than the built-in"
    )
    parser.add_argument(
        "--floor",
        action="append",
        default=None,
        metavar="NAME|FILE",
        help="a built-in floor (" + _floor_names() + ") or a TOML file, as for `opencsi survey`: its [floor] "
        "and [survey] win (repeat); with --suite: only these suite floors",
    )
    parser.add_argument(
        "--seed", type=int_at_least(0), default=None, help="the run's seed (default: the config's)"
    )
    parser.add_argument(
        "--seeds",
        type=int_at_least(1),
        default=1,
        metavar="N",
        help="noise seeds SEED..SEED+N-1: a suite floor passes when it passes on every one; tune optimises "
        "the mean over them (default 1)",
    )
    parser.add_argument(
        "--holdout-seeds",
        type=int_at_least(0),
        default=None,
        metavar="H",
        help="tune: re-score the best on H seeds the search never saw (default 5 with --seeds > 1, else 0)",
    )
    parser.add_argument("--workers", type=int_at_least(1), default=1, help="parallel processes (default 1)")
    parser.add_argument("--executor", choices=["local", "ray"], default="local", help="process pool or Ray")
    parser.add_argument("--address", default=None, help="Ray cluster address (--executor ray)")
    parser.add_argument("--video", action="store_true", help="write DIR/FOLLOWER_FLOOR_LINE.mp4")
    parser.add_argument("--video-size", default="320x240", metavar="WxH", help="video frame size (320x240)")
    parser.add_argument(
        "--video-fps", type=finite_float(gt=0.0), default=10.0, help="frames per simulated second (10)"
    )
    parser.add_argument(
        "--video-renderer",
        choices=["raster", "tinyrenderer"],
        default="raster",
        help="raster (fast, top-down from the floor raster) or PyBullet's TinyRenderer",
    )
    parser.add_argument("--camera", choices=["top", "chase"], default="top", help="TinyRenderer camera")
    parser.add_argument("--gui", action="store_true", help="PyBullet's GUI in real time (needs a display)")
    parser.add_argument(
        "--gui-speed", type=float, default=1.0, metavar="X", help="--gui at X times real time (1)"
    )
    _add_time_arguments(parser)
    parser.add_argument("--no-report", action="store_true", help="metrics and trajectories only")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_tune_arguments(parser)


def _add_time_arguments(parser: argparse.ArgumentParser) -> None:
    """How a follower's own time counts (:class:`opencsi.workbench.drive.StepRules`)."""
    parser.add_argument(
        "--step-budget-s",
        type=finite_float(gt=0.0),
        default=None,
        metavar="S",
        help="what one follower call may take (default: the control period, [survey] loop_period_s)",
    )
    parser.add_argument(
        "--real-loop",
        action="store_true",
        help="a call over the budget holds the previous wheel targets for the periods it overran, as the "
        "robot's loop would (default: the simulation waits for the follower)",
    )
    parser.add_argument(
        "--step-limit-s",
        type=finite_float(gt=0.0),
        default=5.0,
        metavar="S",
        help="a follower call longer than this stops the run with an error (5)",
    )


def _add_tune_arguments(parser: argparse.ArgumentParser) -> None:
    tune = parser.add_argument_group("tune")
    tune.add_argument(
        "--param",
        action="append",
        default=None,
        metavar="NAME=LOW:HIGH",
        help="a parameter's search range (NAME=LOW:HIGH[:int|:log]); repeat",
    )
    tune.add_argument("--trials", type=int_at_least(1), default=20, help="Optuna trials (20)")
    tune.add_argument(
        "--objective", default="cross_track_rms_m", help="metric to minimise (cross_track_rms_m)"
    )


def _floor_names() -> str:
    from opencsi.core.paths import builtin_names

    try:
        return ", ".join(builtin_names("floor"))
    except FileNotFoundError:  # a package without its assets: the error comes when one is used
        return "none installed"


def _followers(args: argparse.Namespace, config) -> list[FollowerChoice]:
    """(label, spec, params or None) per --follower, resolved and built once here (bad specs exit 2 before
    anything drives)."""
    import tomllib

    from opencsi.errors import ConfigError
    from opencsi.parts import plugins
    from opencsi.registry import build_follower

    out = []
    for text in args.follower or [None]:
        if text is None:
            label, spec, params = config.follower.kind, config.follower.kind, dict(config.follower.params)
        elif text.endswith(".toml"):
            p = Path(text)
            try:
                table = tomllib.loads(p.read_text(encoding="utf-8")).get("follower")
            except (OSError, tomllib.TOMLDecodeError) as exc:
                raise ConfigError(f"--follower {text}: cannot read a [follower] table: {exc}") from None
            if not isinstance(table, dict) or "kind" not in table:
                raise ConfigError(f"--follower {text}: has no [follower] table with a kind")
            spec = str(table.pop("kind"))
            if plugins.is_path_spec(spec):
                file, _, name = spec.rpartition(":")
                if not Path(file).is_absolute() and (p.parent / file).exists():
                    spec = f"{(p.parent / file).resolve()}:{name}"
            label, params = p.stem, table
        elif text.endswith(".zip"):  # a trained policy (a Stable-Baselines3 model file)
            spec, label = "opencsi.workbench.policy:PolicyFollower", Path(text).stem
            params = {"path": str(Path(text).resolve())}
        else:
            spec, params, label = text, None, text
            if plugins.is_path_spec(spec):
                file, _, name = spec.rpartition(":")
                if Path(file).exists():
                    spec = f"{Path(file).resolve()}:{name}"
        build_follower(config, spec, params)  # imports and checks the parameters
        out.append(FollowerChoice(label, spec, params))
    labels = [lab for lab, *_ in out]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"--follower: the same follower twice ({', '.join(labels)})")
    return out


def _floors(args: argparse.Namespace) -> list[FloorChoice]:
    """(name, floor config path or None for the config's own floor, suite floor or None)."""
    from opencsi.core.paths import resolve
    from opencsi.errors import ConfigError
    from opencsi.workbench.suite import SUITE_INDEX, load_suite

    if not args.suite:
        if not args.floor:
            return [FloorChoice(Path(args.config).stem if args.config else "default", None, None)]
        paths = []
        for spec in args.floor:
            path = resolve("floor", spec)  # a name that is not built in: the error lists the built-ins
            if not path.is_file():
                raise ConfigError(f"--floor {spec}: no such file")
            paths.append((spec, path))
        files = [p.resolve() for _, p in paths]
        if len(set(files)) != len(files):
            raise ConfigError(f"--floor: the same floor twice ({', '.join(str(s) for s, _ in paths)})")
        return [FloorChoice(n, str(p), None) for n, (_, p) in zip(_floor_labels(paths), paths, strict=True)]
    floors = load_suite(args.suite_index or SUITE_INDEX)
    if args.floor:
        known = {f.name for f in floors}
        bad = [n for n in args.floor if n not in known]
        if bad:
            raise ConfigError(f"--floor {bad[0]!r}: not in the suite; known: {', '.join(sorted(known))}")
        floors = [f for f in floors if f.name in args.floor]
    return [FloorChoice(f.name, str(f.path), f) for f in floors]


def _floor_labels(paths: list[tuple[str, Path]]) -> list[str]:
    """Each --floor's name in tables and files: a built-in's name, a file's stem, or where two files share
    a stem (``a/track.toml``, ``b/track.toml``) their folder and stem (``a-track``, ``b-track``)."""
    from opencsi.core.paths import is_name

    stems = [str(spec) if is_name(spec) else p.stem for spec, p in paths]
    return [
        f"{p.resolve().parent.name}-{stem}" if stems.count(stem) > 1 and not is_name(spec) else stem
        for stem, (spec, p) in zip(stems, paths, strict=True)
    ]


def _video(args: argparse.Namespace) -> dict[str, Any] | None:
    from opencsi.errors import ConfigError

    if not args.video:
        return None
    try:
        w, h = (int(v) for v in args.video_size.lower().split("x"))
    except ValueError:
        raise ConfigError(f"--video-size {args.video_size!r}: expected WIDTHxHEIGHT, e.g. 320x240") from None
    return {
        "width": w,
        "height": h,
        "fps": args.video_fps,
        "camera": args.camera,
        "renderer": args.video_renderer,
    }


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from opencsi.config import load_config
    from opencsi.errors import ConfigError

    config = load_config(args.config)
    if args.seed is not None:
        import dataclasses

        config = dataclasses.replace(config, seed=args.seed)
    followers = _followers(args, config)
    floors = _floors(args)
    out = Path(args.out)
    if args.workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {args.workers}")
    if args.action == "tune":
        return _tune(args, config, followers, floors, out)
    if args.gui:
        from opencsi.workbench.gui import run_gui

        return run_gui(config, followers, floors, args)
    video = _video(args)
    seeds = _seeds(args, config)
    from opencsi.workbench import run as follow_run

    rules = {"budget_s": args.step_budget_s, "real_loop": args.real_loop, "limit_s": args.step_limit_s}
    tasks = follow_run.plan(args.config, followers, floors, seeds, out, video, rules)
    out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=len(tasks), unit="floor", desc="follow", disable=args.no_progress, file=sys.stderr)
    done = follow_run.run(
        tasks,
        floors,
        config,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        on_result=lambda t, r: bar.update(1),
    )
    bar.close()
    follow_run.write_metrics(out, done)
    results, verdicts, over_seeds = done.results, done.verdicts, done.over_seeds
    suite = {f.name: f for _, _, f in floors if f is not None}
    if suite:
        _print_suite(results, verdicts, list(suite), over_seeds if len(seeds) > 1 else None)
    else:
        _print_lines(results)
    _print_calibration(results)
    _print_step_times(done.metrics, args.real_loop)
    if not args.no_report:
        print(f"report: {_write_report(args, out, done, floors, followers, config)}")
    return _finish(done, len(tasks), out)


def _write_report(args, out: Path, done, floors, followers, config) -> Path:
    """``out/report.html`` and ``report.md`` of a run, its provenance the metrics' (config, floors)."""
    from opencsi._version import code_version
    from opencsi.workbench import report
    from opencsi.workbench.suite import lay_floor

    floor_cfgs = {fname: (lay_floor(args.config, fc) if fc else config).floor for fname, fc, _ in floors}
    prov = {
        "config_file": args.config,
        "config": done.metrics["config"],
        "floors": done.metrics["floors"],
        "seed": config.seed,
        "code_version": code_version(),
        "followers": {lab: {"spec": s, "params": p} for lab, s, p in followers},
    }
    sensor_x = config.robot.ground_sensor_x_m
    _, html_path = report.write(out, done.results, floor_cfgs, sensor_x, done.verdicts, prov)
    return html_path


def _finish(done, n_tasks: int, out: Path) -> int:
    """The exit code, with what went wrong on stderr: Ctrl-C, or a follower's error per floor."""
    if done.interrupted:
        print(
            f"opencsi follow: interrupted; kept what had finished ({len(done.all_results)} of {n_tasks} "
            f"follower-floor runs, the last one's lines so far) in {out}",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    errors = done.errors
    for floor, err in errors:
        print(
            f"opencsi follow: error on floor {floor!r}: {err} (trajectory so far in {out / 'trajectories'})",
            file=sys.stderr,
        )
    return EXIT_FOLLOWER if errors else 0


def _fmt(v: Any) -> str:
    return "-" if v is None else f"{1000 * v:.1f}"


def _seeds(args: argparse.Namespace, config) -> list[int]:
    from opencsi.errors import ConfigError

    if args.seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {args.seeds}")
    from opencsi.workbench.run import seeds_from

    return seeds_from(config, args.seeds)


def _print_suite(results, verdicts, floor_names: list[str], over_seeds=None) -> None:
    labels = list(dict.fromkeys(r["label"] for r in results))
    by = {(r["label"], r["floor"]): r for r in results}
    w = max(len(n) for n in floor_names) + 2
    cw = max(22, *(len(lab) + 2 for lab in labels))
    print("floor".ljust(w) + "".join(lab.ljust(cw) for lab in labels))
    for fl in floor_names:
        row = fl.ljust(w)
        for lab in labels:
            r = by.get((lab, fl))
            if r is None:
                row += "".ljust(cw)
                continue
            ok = verdicts[(lab, fl)][0]
            s = r["summary"]
            cell = f"{'pass' if ok else 'FAIL'} {_fmt(s.get('cross_track_rms_m'))}"
            if over_seeds:
                v = over_seeds[(lab, fl)]
                counts = f"{v['seeds_passed']}/{v['seeds']}"
                cell = f"{'pass' if ok else 'FAIL'} {counts} {_fmt(s.get('cross_track_rms_m'))}"
            row += f"{cell}/{_fmt(s.get('cross_track_max_m'))} mm".ljust(cw)
        print(row)
    passed = []
    for lab in labels:
        n = sum(verdicts[(lab, fl)][0] for fl in floor_names if (lab, fl) in verdicts)
        passed.append(f"{n} / {len(floor_names)}".ljust(cw))
    print("passed".ljust(w) + "".join(passed))
    print("(cross-track RMS / max of the point between the ground sensors, mm)")
    if over_seeds:
        n = next(iter(over_seeds.values()))["seeds"]
        print(f"(k/{n}: seeds passed; a floor passes when it passes on every seed; RMS / max: the first)")


def _print_lines(results) -> None:
    print(f"{'follower':24s}{'line':16s}{'done':6s}{'RMS mm':>8s}{'max mm':>8s}{'lost':>6s}{'dist m':>8s}")
    for r in results:
        for m in r["lines"]:
            print(
                f"{r['label'][:23]:24s}{m['line'][:15]:16s}{('yes' if m['completed'] else 'no'):6s}"
                f"{_fmt(m['cross_track_rms_m']):>8s}{_fmt(m['cross_track_max_m']):>8s}"
                f"{m['lost_line_events']:>6d}{m['distance_m']:>8.2f}"
            )
            if not m["completed"] and m.get("ended") and not m.get("error"):
                print(f"  {m['ended']}")


def _print_calibration(results) -> None:
    """Each floor's start-up calibration (its first follower's: they share it), with a warning under
    :data:`~opencsi.workbench.drive.LOW_CONTRAST`."""
    from opencsi.workbench.drive import LOW_CONTRAST

    seen = set()
    for r in results:
        cal = r.get("calibration")
        if not cal or r["floor"] in seen:
            continue
        seen.add(r["floor"])
        sides = ", ".join(
            f"{side} white {w:.0f} black {b:.0f} contrast {c:.2f}"
            for side, w, b, c in zip(
                ("left", "right"), cal["white"], cal["black"], cal["contrast"], strict=True
            )
        )
        print(f"calibration on {r['floor']}: {sides}")
        if cal["low_contrast"]:
            print(
                f"  warning: the tape's contrast under the {' and '.join(cal['low_contrast'])} sensor(s) is "
                f"below {LOW_CONTRAST} (black tape on white gives about 0.9): a follower tuned on black tape "
                "may lose it"
            )


def _print_step_times(metrics, real_loop: bool) -> None:
    """Each follower's own time per call: median, p99, max against its budget."""
    for label, f in metrics["followers"].items():
        t = f.get("step_time_s") or {}
        if not t.get("calls"):
            continue
        line = (
            f"{label}: {t['calls']} calls, median {1000 * t['median_s']:.3f} ms, p99 {1000 * t['p99_s']:.3f} "
            f"ms, max {1000 * t['max_s']:.1f} ms a call (budget {1000 * t['budget_s']:g} ms"
        )
        if t["over_budget"]:
            line += f"; {t['over_budget']} over it"
        if real_loop:
            line += f"; {f['summary'].get('late_steps', 0)} late on the robot's loop)"
        elif t["p99_s"] > t["budget_s"]:
            line += "; too slow for the robot's loop: --real-loop scores it as that loop would)"
        else:
            line += ")"
        print(line)


def _tune(args, config, followers, floors, out: Path) -> int:
    from tqdm import tqdm

    from opencsi.errors import ConfigError
    from opencsi.workbench.tune import parse_param, tune

    if not args.param:
        raise ConfigError("follow tune: give at least one --param NAME=LOW:HIGH")
    if len(followers) != 1:
        raise ConfigError("follow tune: tunes one follower; give at most one --follower")
    label, spec, params = followers[0]
    space = [parse_param(p) for p in args.param]
    from opencsi.registry import build_follower

    base = dict(params or {})
    probe = {**base, **{n: (lo if k != "int" else int(lo)) for n, lo, _, k in space}}
    build_follower(config, spec, probe)  # every tuned name is a parameter of the follower
    if args.trials < 1:
        raise ConfigError(f"--trials must be >= 1, got {args.trials}")
    seeds = _seeds(args, config)
    holdout = args.holdout_seeds if args.holdout_seeds is not None else (5 if len(seeds) > 1 else 0)
    bar = tqdm(total=args.trials, unit="trial", desc="tune", disable=args.no_progress, file=sys.stderr)
    res = tune(
        config=args.config,
        spec=spec,
        base_params=base,
        space=space,
        floors=[(n, fc) for n, fc, _ in floors],
        trials=args.trials,
        objective=args.objective,
        seed=config.seed,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        out=out,
        on_trial=lambda i, v: bar.update(1),
        seeds=len(seeds),
        holdout_seeds=holdout,
        criteria={f.name: f.criteria for _, _, f in floors if f is not None},
    )
    bar.close()
    print(
        f"best {args.objective} = {res['best_value']:.6g} with "
        + ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in res["best_params"].items()
        )
    )
    if len(seeds) > 1:
        print(f"  mean over seeds {seeds[0]}-{seeds[-1]}; worst seed {res['best_worst']:.6g}")
    h = res.get("holdout")
    if h:
        print(
            f"held-out seeds {h['seeds'][0]}-{h['seeds'][-1]}: mean {h['value']:.6g}, worst {h['worst']:.6g}"
        )
        for name, v in h["floors"].items():
            print(f"  {name}: passed {v['seeds_passed']} of {v['seeds']} held-out seeds")
    print(f"wrote {out / 'best.toml'} and {out / 'search.png'}")
    return 0
