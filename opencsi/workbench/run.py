"""One ``opencsi follow`` run as library calls: followers x floors x noise seeds planned as typed tasks,
run on the executors, judged over the seeds, and summed up as ``metrics.json``.

The command (:mod:`opencsi.commands.follow`) parses its arguments into :class:`FollowerChoice` s and
:class:`FloorChoice` s, calls :func:`plan` and :func:`run`, and prints; everything it reports is in the
:class:`FollowRun` this returns. Tasks cross to the process pool or Ray as JSON (:meth:`FollowTask.to_json`,
read by :func:`opencsi.workbench.suite.follow_task`).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NamedTuple

from opencsi.core.atomic import atomic_write_text


class FollowerChoice(NamedTuple):
    """A follower to drive: its label in tables and files, its spec and its parameters (None: the
    config's ``[follower]`` table for the built-in ``pid``'s gains, as ``[follower] kind`` builds it)."""

    label: str
    spec: str
    params: dict[str, Any] | None = None


class FloorChoice(NamedTuple):
    """A floor to drive: its name, the floor file laid over the config (None: the config's own floor)
    and, on the suite, its :class:`~opencsi.workbench.suite.SuiteFloor` (criteria to pass)."""

    name: str
    config: str | None = None
    suite: Any = None


@dataclasses.dataclass(frozen=True)
class FollowTask:
    """One follower over one floor with one noise seed; ``out`` and ``video`` only for the run's first
    seed (the others are judged and counted, not written)."""

    config: str | None
    floor_config: str | None
    follower: str
    params: dict[str, Any] | None
    label: str
    floor: str
    seed: int
    out: str | None
    video: dict[str, Any] | None
    #: how the follower's own time counts: :class:`~opencsi.workbench.drive.StepRules`' fields but the timer
    rules: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class FollowRun:
    """What a run drove: ``results`` of the first seed (trajectories, line metrics, a floor summary each),
    ``all_results`` of every seed, the floors judged over the seeds (suite floors only) and the metrics
    written as ``metrics.json``."""

    seeds: list[int]
    results: list[dict[str, Any]]
    all_results: list[dict[str, Any]]
    over_seeds: dict[tuple[str, str], dict[str, Any]]
    metrics: dict[str, Any]
    #: Ctrl-C stopped the run: what had finished is kept (``metrics["interrupted"]``)
    interrupted: bool = False

    @property
    def verdicts(self) -> dict[tuple[str, str], tuple[bool, list[str]]]:
        """(follower label, floor) -> (passed, why) over the seeds, for the suite's floors."""
        return {k: (v["passed"], v["why"]) for k, v in self.over_seeds.items()}

    @property
    def errors(self) -> list[tuple[str, str]]:
        """(floor, message) of every first-seed floor that ended in a follower's error."""
        return [(r["floor"], err) for r in self.results if (err := r["summary"].get("error"))]


def seeds_from(config: Any, n: int) -> list[int]:
    """``n`` noise seeds from the config's: ``seed .. seed + n - 1``."""
    base = int(config.seed or 0)
    return [base + k for k in range(n)]


def plan(
    config_path: str | None,
    followers: Sequence[FollowerChoice],
    floors: Sequence[FloorChoice],
    seeds: Sequence[int],
    out: Path,
    video: dict[str, Any] | None = None,
    rules: dict[str, Any] | None = None,
) -> list[FollowTask]:
    """Every (seed, follower, floor) task, seeds outermost; trajectories and videos of the first seed;
    ``rules``: how the followers' own time counts (``budget_s``, ``real_loop``, ``limit_s``)."""
    return [
        FollowTask(
            config=config_path,
            floor_config=fl.config,
            follower=fo.spec,
            params=fo.params,
            label=fo.label,
            floor=fl.name,
            seed=seed,
            out=str(out) if seed == seeds[0] else None,
            video=video if seed == seeds[0] else None,
            rules=rules,
        )
        for seed in seeds
        for fo in followers
        for fl in floors
    ]


def run(
    tasks: Sequence[FollowTask],
    floors: Sequence[FloorChoice],
    config: Any,
    *,
    workers: int = 1,
    executor: str = "local",
    address: str | None = None,
    on_result: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
) -> FollowRun:
    """Run the tasks, judge each suite floor over the seeds, sum up the metrics (:class:`FollowRun`)."""
    from opencsi._version import code_version
    from opencsi.config import config_to_dict
    from opencsi.workbench.suite import judge_seeds

    seeds = sorted({t.seed for t in tasks}, key=[t.seed for t in tasks].index)
    all_results, interrupted = _run_keeping(tasks, workers, executor, address, on_result)
    results = [r for r in all_results if r.get("seed") == seeds[0]]
    suite = {f.name: f.suite for f in floors if f.suite is not None}
    by_seed: dict[tuple[str, str], list] = {}
    for r in all_results:
        by_seed.setdefault((r["label"], r["floor"]), []).append((r.get("seed"), r["summary"]))
    over_seeds = {k: judge_seeds(v, suite[k[1]].criteria) for k, v in by_seed.items() if k[1] in suite}
    verdicts = {k: (v["passed"], v["why"]) for k, v in over_seeds.items()}
    driven = floor_configs(floors, tasks[0].config if tasks else None, config)
    one = next(iter(driven.values())) if len(driven) == 1 and not suite else config
    metrics = follow_metrics(results, verdicts, one, config_to_dict, code_version(), bool(suite))
    metrics["floors"] = {
        name: floor_provenance(cfg.floor, fl.config)
        for (name, cfg), fl in zip(driven.items(), floors, strict=True)
    }
    metrics["seeds"] = list(seeds)
    for (label, floor), v in over_seeds.items():
        metrics["followers"][label]["floors"][floor]["seeds"] = v
    add_step_times(metrics, results)
    if interrupted:
        metrics["interrupted"] = True
    return FollowRun(list(seeds), results, all_results, over_seeds, metrics, interrupted)


class _Stop(Exception):
    """A task came back interrupted (Ctrl-C in a worker): stop taking results."""


def _run_keeping(tasks, workers, executor, address, on_result) -> tuple[list[dict[str, Any]], bool]:
    """The tasks' results in task order, and whether Ctrl-C stopped the run: then the results that had
    come back (the interrupted task's with its lines so far) and no others."""
    from opencsi.workbench.suite import run_tasks

    got: list[tuple[int, dict[str, Any]]] = []
    jsons = [t.to_json() for t in tasks]
    order = {id(t): i for i, t in enumerate(jsons)}

    def keep(task: dict[str, Any], result: dict[str, Any]) -> None:
        got.append((order.get(id(task), len(got)), result))
        if on_result is not None:
            on_result(task, result)
        if result.get("interrupted"):
            raise _Stop

    try:
        return run_tasks(jsons, workers=workers, executor=executor, address=address, on_result=keep), False
    except (KeyboardInterrupt, _Stop):
        return [r for _, r in sorted(got, key=lambda x: x[0])], True


def add_step_times(metrics: dict[str, Any], results: list[dict[str, Any]]) -> None:
    """Each follower's own time in ``metrics``: per floor and over its floors, ``step_time_s``
    (:func:`~opencsi.workbench.drive.step_times`) and, in the real-loop mode, ``late_steps``."""
    from opencsi.workbench.drive import step_times

    calls: dict[str, list[float]] = {}
    for r in results:
        entry = metrics["followers"][r["label"]]["floors"][r["floor"]]
        entry["step_time_s"] = step_times(r.get("step_s", []), r.get("budget_s", 0.0))
        entry["late_steps"] = r.get("late_steps", 0)
        calls.setdefault(r["label"], []).extend(r.get("step_s", []))
    for label, f in metrics["followers"].items():
        budget = next((r.get("budget_s", 0.0) for r in results if r["label"] == label), 0.0)
        f["step_time_s"] = step_times(calls.get(label, []), budget)
        f["summary"]["late_steps"] = sum(v.get("late_steps", 0) for v in f["floors"].values())


def floor_configs(floors: Sequence[FloorChoice], config_path: str | None, config: Any) -> dict[str, Any]:
    """Per floor, the config it was driven with: ``config`` with the floor's file laid over it (as each
    task lays it, :func:`opencsi.workbench.suite.lay_floor`), the seed kept."""
    from opencsi.workbench.suite import lay_floor

    return {
        fl.name: dataclasses.replace(lay_floor(config_path, fl.config), seed=config.seed)
        if fl.config
        else config
        for fl in floors
    }


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def floor_provenance(floor: Any, floor_file: str | None) -> dict[str, Any]:
    """What a driven floor was: its file (None: the config's own floor), its lines' names and, on a painted
    floor, the image's path, SHA-256, pixel size and placement (``origin_m``, ``rotation_deg``) and
    whether its lines were traced from it."""
    out: dict[str, Any] = {
        "file": str(Path(floor_file).resolve()) if floor_file else None,
        "lines": [ln.name for ln in floor.lines],
        "tape_width_m": floor.tape_width_m,
    }
    if floor.image:
        out.update(
            image=str(Path(floor.image).resolve()),
            image_sha256=file_sha256(floor.image),
            pixel_m=floor.pixel_m,
            origin_m=list(floor.origin_m),
            rotation_deg=floor.rotation_deg,
            lines_traced=all(ln.name.startswith("painted-") for ln in floor.lines),
        )
    return out


def write_metrics(out: Path, follow_run: FollowRun) -> Path:
    """``out/metrics.json``: the run's metrics (its config, seeds and code version with them)."""
    path = Path(out) / "metrics.json"
    atomic_write_text(path, json.dumps(follow_run.metrics, indent=2))
    return path


def follow_metrics(results, verdicts, config, to_dict, version: str, suite: bool) -> dict[str, Any]:
    """Per follower: its lines' metrics, each floor's summary (and verdict on the suite) and a summary
    over its lines; with the config, seed and code version."""
    followers: dict[str, Any] = {}
    for r in results:
        f = followers.setdefault(r["label"], {"lines": [], "floors": {}})
        for m in r["lines"]:
            f["lines"].append({**m, "floor": r["floor"]} if suite else m)
        entry = {
            "summary": r["summary"],
            "sim_s": r["sim_s"],
            "calibration_s": r.get("calibration_s", 0.0),
            "calibration": r.get("calibration"),
            "wall_s": r["wall_s"],
        }
        if r.get("interrupted"):
            entry["interrupted"] = True
        if (r["label"], r["floor"]) in verdicts:
            ok, why = verdicts[(r["label"], r["floor"])]
            entry.update(passed=ok, why=why)
        f["floors"][r["floor"]] = entry
    for f in followers.values():
        lines = f["lines"]
        ct = [m["cross_track_rms_m"] for m in lines if m["cross_track_rms_m"] is not None]
        mx = [m["cross_track_max_m"] for m in lines if m["cross_track_max_m"] is not None]
        ends = [m["odometry_end_error_m"] for m in lines if m["odometry_end_error_m"] is not None]
        f["summary"] = {
            "completed": all(m["completed"] for m in lines),
            "lines_completed": sum(m["completed"] for m in lines),
            "lines": len(lines),
            # the lines' RMS combined as an RMS over lines (each line weighs the same)
            "cross_track_rms_m": (sum(v * v for v in ct) / len(ct)) ** 0.5 if ct else None,
            "cross_track_max_m": max(mx) if mx else None,
            "lost_line_events": sum(m["lost_line_events"] for m in lines),
            "distance_m": sum(m["distance_m"] for m in lines),
            "duration_s": sum(m["duration_s"] for m in lines),
            "odometry_end_error_m": sum(ends) / len(ends) if ends else None,
        }
        if suite:
            f["summary"]["floors_passed"] = sum(bool(v.get("passed")) for v in f["floors"].values())
            f["summary"]["floors"] = len(f["floors"])
    return {"followers": followers, "config": to_dict(config), "seed": config.seed, "code_version": version}
