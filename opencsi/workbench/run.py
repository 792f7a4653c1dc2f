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
    """One follower over one floor with one noise seed; trajectories of every seed (``seed_suffix``: the
    seed in their file names, for all but the run's first), ``video`` only for the first seed."""

    config: str | None
    floor_config: str | None
    follower: str
    params: dict[str, Any] | None
    label: str
    floor: str
    seed: int
    out: str | None
    video: dict[str, Any] | None
    seed_suffix: bool = False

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
) -> list[FollowTask]:
    """Every (seed, follower, floor) task, seeds outermost; trajectories of every seed (a failing seed's
    are what a reader needs), videos of the first."""
    return [
        FollowTask(
            config=config_path,
            floor_config=fl.config,
            follower=fo.spec,
            params=fo.params,
            label=fo.label,
            floor=fl.name,
            seed=seed,
            out=str(out),
            video=video if seed == seeds[0] else None,
            seed_suffix=seed != seeds[0],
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
    from opencsi.workbench.suite import judge_seeds, run_tasks

    seeds = sorted({t.seed for t in tasks}, key=[t.seed for t in tasks].index)
    all_results = run_tasks(
        [t.to_json() for t in tasks], workers=workers, executor=executor, address=address, on_result=on_result
    )
    results = [r for r in all_results if r.get("seed") == seeds[0]]
    suite = {f.name: f.suite for f in floors if f.suite is not None}
    by_seed: dict[tuple[str, str], list] = {}
    for r in all_results:
        by_seed.setdefault((r["label"], r["floor"]), []).append((r.get("seed"), r["summary"]))
    over_seeds = {k: judge_seeds(v, suite[k[1]].criteria) for k, v in by_seed.items() if k[1] in suite}
    verdicts = {k: (v["passed"], v["why"]) for k, v in over_seeds.items()}
    metrics = follow_metrics(results, verdicts, config, config_to_dict, code_version(), bool(suite))
    metrics["seeds"] = list(seeds)
    for (label, floor), v in over_seeds.items():
        metrics["followers"][label]["floors"][floor]["seeds"] = v
    for r in all_results:  # every seed's numbers, not only the first's
        entry = metrics["followers"][r["label"]]["floors"][r["floor"]]
        entry.setdefault("per_seed", []).append(
            {"seed": r.get("seed"), "summary": r["summary"], "lines": r["lines"]}
        )
    return FollowRun(list(seeds), results, all_results, over_seeds, metrics)


def write_metrics(out: Path, follow_run: FollowRun) -> Path:
    """``out/metrics.json``: the run's metrics (its config, seeds and code version with them)."""
    path = Path(out) / "metrics.json"
    path.write_text(json.dumps(follow_run.metrics, indent=2))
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
            "wall_s": r["wall_s"],
        }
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
