"""The follower floor suite (``assets/floors/suite/``) and the tasks that drive followers over floors.

``suite.toml`` lists each floor (a config file beside it), what it tests and what passing means:
``completed`` (every line driven to its end), ``max_cross_track_rms_m``, ``max_cross_track_max_m`` and
``max_lost_line_events``. A task is one follower over one floor, a JSON-able dict, so that it runs the
same in this process, on a local process pool or on Ray (:func:`run_tasks`).
"""

from __future__ import annotations

import dataclasses
import os
import time
import tomllib
from collections.abc import Callable, Sequence
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from opencsi.core.paths import asset
from opencsi.errors import ConfigError

SUITE_DIR = asset("floors/suite")
SUITE_INDEX = SUITE_DIR / "suite.toml"
#: criteria keys and their meaning
CRITERIA = ("completed", "max_cross_track_rms_m", "max_cross_track_max_m", "max_lost_line_events")


@dataclasses.dataclass(frozen=True)
class SuiteFloor:
    """One floor of the suite: its config file, what it tests, its pass criteria."""

    name: str
    path: Path
    what: str
    criteria: dict[str, Any]


def load_suite(index: Path | str = SUITE_INDEX) -> list[SuiteFloor]:
    """The floors a suite index lists (bad keys are :class:`~opencsi.errors.ConfigError` naming them)."""
    p = Path(index)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such suite index") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    out = []
    for i, f in enumerate(data.get("floor", [])):
        where = f"{p}: floor[{i}]"
        unknown = set(f) - {"name", "file", "what", *CRITERIA}
        if unknown:
            raise ConfigError(
                f"{where}.{sorted(unknown)[0]}: unknown key; known: name, file, what, " + ", ".join(CRITERIA)
            )
        if "file" not in f:
            raise ConfigError(f"{where}.file: missing")
        crit = {k: f[k] for k in CRITERIA if k in f}
        out.append(
            SuiteFloor(
                str(f.get("name", Path(f["file"]).stem)), p.parent / f["file"], str(f.get("what", "")), crit
            )
        )
    if not out:
        raise ConfigError(f"{p}: lists no [[floor]]")
    return out


def lay_floor(config: str | Path | None, floor: str | Path | None):
    """The config (a built-in name, a file, or None: the defaults) with a floor laid over it as
    ``opencsi survey --floor`` lays it: a built-in floor's name or a floor file, whose ``[floor]`` replaces
    the config's and whose ``[survey]`` keys win (:func:`opencsi.config.load_config`); ``floor=None``: the
    config's own floor. The one way the workbench (``follow``, the suite, tuning, the GUI, the Gym
    environment) reads a floor."""
    from opencsi.config import load_config

    return load_config(config, floor=floor, environ={})


def judge(summary: dict[str, Any], criteria: dict[str, Any]) -> tuple[bool, list[str]]:
    """Whether a floor's summary passes its criteria, and the reasons it does not."""
    why = []
    if summary.get("error"):
        why.append("the follower broke its contract")
    if criteria.get("completed", True) and not summary.get("completed"):
        why.append(f"{summary.get('lines_completed', 0)} of {summary.get('lines', 0)} lines completed")
    for key, metric in (
        ("max_cross_track_rms_m", "cross_track_rms_m"),
        ("max_cross_track_max_m", "cross_track_max_m"),
    ):
        v = summary.get(metric)
        if key in criteria and (v is None or v > criteria[key]):
            why.append(f"{metric} {v if v is None else round(v * 1000, 1)} mm > {criteria[key] * 1000:g} mm")
    if (
        "max_lost_line_events" in criteria
        and summary.get("lost_line_events", 0) > criteria["max_lost_line_events"]
    ):
        why.append(f"{summary['lost_line_events']} lost-line events")
    return not why, why


def judge_seeds(
    runs: Sequence[tuple[int | None, dict[str, Any]]], criteria: dict[str, Any], required_share: float = 1.0
) -> dict[str, Any]:
    """A floor judged over noise seeds (``runs``: ``(seed, summary)`` each): it passes when at least
    ``required_share`` of the seeds pass (1.0: every seed; :func:`opencsi.core.stats.pass_count`).
    Returns ``{"passed", "seeds_passed", "seeds", "why", "per_seed": [{"seed", "passed", "why"}]}``; each
    reason names its seed where there are several."""
    from opencsi.core import stats

    per = [(seed, *judge(summary, criteria)) for seed, summary in runs]
    pc = stats.pass_count([ok for _, ok, _ in per], required_share)
    many = len(per) > 1
    why = [f"seed {s}: {w}" if many else w for s, ok, ws in per if not ok for w in ws]
    return {
        "passed": pc["pass"],
        "seeds_passed": pc["passed"],
        "seeds": pc["runs"],
        "why": why,
        "per_seed": [{"seed": s, "passed": ok, "why": ws} for s, ok, ws in per],
    }


def follow_task(task: dict[str, Any]) -> dict[str, Any]:
    """Drive one follower over one floor (a task dict; module-level so that it pickles).

    Task keys: ``config`` (path or None), ``floor_config`` (a floor file laid over the config as
    :func:`lay_floor` does, or None), ``follower`` (spec), ``params`` (dict or None: the config's),
    ``label`` (the follower's name in results), ``seed`` (or None), ``out`` (a folder for trajectories, or
    None), ``floor`` (the floor's name), ``video`` (None or ``{"width", "height", "fps", "camera"}``).
    Returns ``{"label", "floor", "seed", "lines": [metrics...], "summary", "sim_s", "calibration_s",
    "calibration_reused", "calibration", "wall_s", "files", "step_s", "budget_s", "late_steps",
    "interrupted"}``: ``sim_s`` the simulated time of the lines,
    ``calibration_s`` that of the start-up calibration before them (both what a real robot would take),
    ``calibration_reused`` whether this process had made that calibration already (a twin's sweep is the
    same every time: :func:`opencsi.workbench.drive.drive_floor`), so that it was not simulated again.
    """
    from opencsi.registry import build_follower
    from opencsi.twin.world import reuse_clients
    from opencsi.workbench.drive import StepRules, drive_floor, safe_name, write_trajectory

    t0 = time.perf_counter()
    config = lay_floor(task.get("config"), task.get("floor_config"))
    if task.get("seed") is not None:
        config = dataclasses.replace(config, seed=int(task["seed"]))
    spec = task["follower"]
    follower = build_follower(config, spec, task.get("params"))
    label = task.get("label") or spec
    floor_src = task.get("floor_config") or task.get("config")
    floor = task.get("floor") or (Path(floor_src).stem if floor_src else "default")
    out = Path(task["out"]) if task.get("out") else None
    recorder = None
    if task.get("video") and out is not None:
        from opencsi.workbench.video import VideoRecorder

        names = [ln.name for ln in config.floor.lines]
        recorder = VideoRecorder(
            out, f"{safe_name(label)}_{safe_name(floor)}", line_names=names, **task["video"]
        )
    timing: dict[str, Any] = {}
    rules = StepRules(**(task.get("rules") or {}))
    with reuse_clients():  # a worker connects PyBullet once, not once per floor
        runs = drive_floor(config, follower, label, on_step=recorder, timing=timing, rules=rules)
    files = []
    if recorder is not None:
        files += [str(p) for p in recorder.close()]
    if out is not None:
        for r in runs:
            name = f"{safe_name(label)}_{safe_name(floor)}_{safe_name(r.name or str(r.line))}.csv"
            files.append(str(write_trajectory(out / "trajectories" / name, r)))
    return _task_result(task, label, floor, runs, timing, rules, config, files, time.perf_counter() - t0)


def _task_result(task, label, floor, runs, timing, rules, config, files, wall_s: float) -> dict[str, Any]:
    """:func:`follow_task`'s result (see its keys)."""
    from opencsi.workbench.drive import summarize

    return {
        "label": label,
        "floor": floor,
        "seed": task.get("seed"),
        "lines": [r.metrics() for r in runs],
        "summary": summarize(runs),
        "sim_s": float(sum(r.duration_s for r in runs)),
        "calibration_s": timing.get("calibration_s", 0.0),
        "calibration_reused": timing.get("calibration_reused", False),
        "calibration": timing.get("calibration"),
        "wall_s": wall_s,
        "files": files,
        # the follower's own time: every call's seconds (summed up per follower by the run)
        "step_s": [float(v) for r in runs for v in r.step_s],
        "budget_s": config.survey.loop_period_s if rules.budget_s is None else rules.budget_s,
        "late_steps": sum(r.late_steps for r in runs),
        "interrupted": any(r.interrupted for r in runs),
    }


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"


#: modules a forkserver loads once, so that each worker starts as a fork of them (no torch here)
PRELOAD = [
    "opencsi.workbench.suite",
    "opencsi.workbench.drive",
    "opencsi.twin.robot",
    "opencsi.twin.world",
    "cv2",
]
#: :func:`expected_cost` of a floor's setup (its raster, world and calibration) and of each line's, in
#: metres of line driven (about what the same wall time drives at the survey's base speed)
SETUP_COST_M = 0.3
LINE_COST_M = 0.1


def _context():
    """How the pool starts its workers. On Linux a fork of this process: it has the backends imported
    already, so a worker starts in milliseconds instead of a second of imports (a suite drives for a few
    seconds); each worker connects its own PyBullet client (a client is used only by the process that
    made it, :func:`opencsi.twin.world.reuse_clients`). Elsewhere (macOS, where a fork of a process with
    system threads is unsafe) a forkserver with the backends preloaded, else spawn."""
    import multiprocessing
    import sys

    methods = multiprocessing.get_all_start_methods()
    if sys.platform.startswith("linux") and "fork" in methods:
        return get_context("fork")
    if "forkserver" in methods:
        ctx = get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        return ctx
    return get_context("spawn")


def expected_cost(task: dict[str, Any]) -> float:
    """A task's expected run time in metres of line: the total length of the lines of its floor config's
    ``[floor]`` table (read as TOML, not loaded: this runs before any worker starts) plus
    :data:`SETUP_COST_M` and :data:`LINE_COST_M` each; a task whose floor is the config's own or not
    readable so counts :data:`SETUP_COST_M` (the pool starts the longest first)."""
    import math

    total = SETUP_COST_M
    try:
        data = tomllib.loads(Path(task["floor_config"]).read_text(encoding="utf-8"))
        for line in data["floor"]["lines"]:
            pts = line["points"]
            total += LINE_COST_M + sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True))
    except Exception:  # no floor config, or one the task will report on when it runs
        pass
    return total * (3.0 if task.get("video") else 1.0)


def _take(counter) -> int:
    """The next position in the pool's task order (a shared counter: each position is taken once)."""
    with counter.get_lock():
        k = counter.value
        counter.value = k + 1
    return k


def task_groups(tasks: Sequence[dict[str, Any]], costs: Sequence[float], workers: int) -> list[list[int]]:
    """The pool's units of work, longest first: task indices that one worker runs one after another.

    The tasks of one floor (the same ``config`` and ``floor_config``: several followers on it) go together,
    so that the worker that takes them renders the floor once (:meth:`opencsi.twin.floor.Floor.from_config`
    keeps it) and sweeps its start-up calibration once (:func:`opencsi.workbench.drive.drive_floor`
    reuses it); a group is split where it would cost more than a ``2 * workers``-th of the run, so that
    the longest-first order still keeps every worker busy to the end."""
    by_floor: dict[tuple[Any, Any], list[int]] = {}
    for i, t in enumerate(tasks):
        by_floor.setdefault((t.get("config"), t.get("floor_config")), []).append(i)
    cap = sum(costs) / (2 * max(workers, 1))
    groups: list[list[int]] = []
    for members in by_floor.values():
        group: list[int] = []
        group_cost = 0.0
        for i in sorted(members, key=lambda i: -costs[i]):
            if group and group_cost + costs[i] > cap:
                groups.append(group)
                group, group_cost = [], 0.0
            group.append(i)
            group_cost += costs[i]
        groups.append(group)
    return sorted(groups, key=lambda g: -sum(costs[i] for i in g))


def _pool_worker(fn, tasks, groups, counter, done) -> None:
    """A pool process: take the next group of ``groups`` (a shared counter) until none is left, and run
    its tasks."""
    import pickle

    _init_worker()
    while True:
        k = _take(counter)
        if k >= len(groups):
            return
        for i in groups[k]:
            try:
                done.put((i, True, fn(tasks[i])))
            except BaseException as exc:
                try:
                    pickle.dumps(exc)
                except Exception:
                    exc = RuntimeError(f"{type(exc).__name__}: {exc}")
                done.put((i, False, exc))
                return


def run_pool(
    tasks: Sequence[dict[str, Any]],
    workers: int,
    on_result: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
    fn: Callable[[dict[str, Any]], dict[str, Any]] = follow_task,
) -> list[dict[str, Any]]:
    """Run tasks on ``workers`` processes: this one and ``workers - 1`` started ones (:func:`_context`),
    each taking the next group of tasks (:func:`task_groups`: a floor's tasks together) as it finishes
    one, longest expected first (:func:`expected_cost`: the longest-processing-time rule, so that the last
    groups to finish are short ones and no worker waits long on another). Results come back in task
    order; ``on_result(task, result)`` is called in this process as each finishes. A task's error stops
    the run and is raised here."""
    import queue

    n = len(tasks)
    results: list[dict[str, Any] | None] = [None] * n
    groups = task_groups(tasks, [expected_cost(t) for t in tasks], workers)
    ctx = _context()
    counter = ctx.Value("l", 0)
    done = ctx.Queue()
    procs = [
        ctx.Process(target=_pool_worker, args=(fn, list(tasks), groups, counter, done), daemon=True)
        for _ in range(min(workers, len(groups)) - 1)
    ]
    for p in procs:
        p.start()
    left = n

    def _got(item) -> None:
        nonlocal left
        i, ok, value = item
        if not ok:
            raise value
        results[i] = value
        left -= 1
        if on_result:
            on_result(tasks[i], value)

    try:
        while True:  # this process is a worker too
            k = _take(counter)
            if k >= len(groups):
                break
            for i in groups[k]:
                _got((i, True, fn(tasks[i])))
                while True:
                    try:
                        _got(done.get_nowait())
                    except queue.Empty:
                        break
        while left:
            try:
                _got(done.get(timeout=0.5))
            except queue.Empty:
                dead = [p for p in procs if p.exitcode not in (None, 0)]
                if dead or all(p.exitcode is not None for p in procs):
                    raise RuntimeError(
                        f"a follow worker process died (exit code {dead[0].exitcode if dead else 0}) "
                        f"with {left} task(s) unfinished"
                    ) from None
    finally:
        for p in procs:
            p.join(timeout=2.0 if not left else 0.0)
            if p.is_alive():
                p.terminate()
                p.join()
        done.close()
    return results  # type: ignore[return-value]


def run_tasks(
    tasks: Sequence[dict[str, Any]],
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    on_result: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
    fn: Callable[[dict[str, Any]], dict[str, Any]] = follow_task,
) -> list[dict[str, Any]]:
    """Run tasks in this process (``workers=1``), on local processes (:func:`run_pool`: this one and
    forks of it, longest task first) or on Ray (``executor="ray"``, the ``distributed`` extra). Results
    come back in task order."""
    if executor == "ray":
        from opencsi.core.executors import run_ray

        return run_ray(list(tasks), address, workers, on_result, fn=fn)
    if executor != "local":
        raise ConfigError(f"--executor: unknown executor {executor!r}; known: local, ray")
    workers = max(1, workers)
    if workers == 1 or len(tasks) <= 1:
        from opencsi.core.executors import run_local

        return run_local(tasks, 1, on_result, fn=fn)  # in this process, one after another
    return run_pool(tasks, workers, on_result, fn)
