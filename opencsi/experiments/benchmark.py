"""A benchmark: every (map, split, seed, method) a task on the sweep executors, and a leaderboard.

Maps are named (``NAME=path``: a features file, or a radio map store that is preprocessed first) so a
benchmark can be rerun when a room changes and the two leaderboards compared. Splits:

==============  ============================================================================================
``random-tp``   the paper's random test points (the scale's dispositions)
``holes``       the paper's three 50 x 50 cm holes, pooled
``spacing:CM``  reference points every CM centimetres along the lines (the paper: 2, 5, 10, 50, 100, 200)
``line-out``    one whole line held out (the scale's lines), pooled
``buffer:CM``   training locations within CM centimetres of a test location removed (the scale's
                dispositions)
==============  ============================================================================================

The learning rates, epochs and snapshots per location are those of ``opencsi experiment`` at the same
scale (:mod:`opencsi.experiments.runner`). Results go to ``DIR/results/MAP/TASK.json`` (one per task, with
its config, seed, split hash, code version and wall time); a rerun skips the tasks whose result is there.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

from opencsi.core.atomic import UnreadableFile, atomic_write_json, read_json
from opencsi.core.folderlock import locks_folder
from opencsi.errors import ConfigError, OpenCSIError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SplitChoice:
    """One split of a benchmark: its ``label`` (``spacing:50``), experiment name and protocol."""

    label: str
    experiment: str
    protocol: Any = None
    #: how the command line named it (``NAME[:ARG]``): a plug-in is called in a worker by it
    spec: str | None = None


def parse_split(text: str) -> SplitChoice:
    """``NAME[:ARG]``: a built-in (``random-tp``, ``holes``, ``line-out``, ``spacing:CM``, ``buffer:CM``) or
    a split protocol's spec (:func:`opencsi.registry.make_split`)."""
    from opencsi.registry import make_split

    protocol = make_split(text)
    if protocol.takes_arg and protocol.arg is None:
        raise ConfigError(
            f"--split {text!r}: {protocol.name} needs {protocol.takes_arg}, e.g. {protocol.name}:50"
        )
    return SplitChoice(protocol.label, protocol.name, protocol, text)


def parse_map(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not name.strip() or not path.strip():
        raise ConfigError(f"--map {text!r}: expected NAME=path/to/features_or_map.h5")
    if "/" in name or name.startswith("."):
        raise ConfigError(f"--map {text!r}: the name {name!r} must not contain '/' or start with '.'")
    p = Path(path.strip())
    if not p.exists():
        raise ConfigError(f"--map {text!r}: no such file {p}")
    return name.strip(), p


def features_for_map(name: str, path: Path, out: Path) -> Path:
    """``path`` itself when it is a features file; a radio map store is preprocessed (the paper's
    pipeline) into ``out/maps/NAME.features.h5`` once."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            schema = str(f.attrs.get("schema", ""))
    except OSError as exc:
        raise ConfigError(f"--map {name}={path}: not an HDF5 file ({exc})") from None
    if schema.startswith("opencsi.features"):
        return path
    if not schema.startswith("opencsi.radiomap"):
        raise ConfigError(
            f"--map {name}={path}: neither a features file nor a radio map store (schema {schema!r})"
        )
    target = out / "maps" / f"{name}.features.h5"
    if not _features_of_source(target, path):
        from opencsi.preprocessing import preprocess_store

        target.parent.mkdir(parents=True, exist_ok=True)
        log.info("map %s: preprocessing %s -> %s", name, path, target)
        preprocess_store(path, target)
    return target


def _features_of_source(features: Path, store: Path) -> bool:
    """Whether ``features`` exists and was made from ``store`` as it is now (the SHA-256 its provenance
    records): a store replaced under an existing output folder is preprocessed again, never benchmarked
    on the old store's cached features."""
    if not features.exists():
        return False
    from opencsi.formats._io import sha256_file
    from opencsi.formats.features import FeaturesFile

    try:
        with FeaturesFile(features) as ff:
            recorded = ff.provenance.get("source_sha256")
    except OpenCSIError:
        recorded = None
    if recorded and recorded == sha256_file(store):
        return True
    log.warning(
        "%s: made from another version of %s (or unreadable); preprocessing the store again", features, store
    )
    return False


def _base_config(sc: Any, device: str, max_epochs: int | None) -> Any:
    """The scale's training config (before each split's learning rate) on ``device``."""
    from opencsi.experiments.runner import WEIGHT_DECAY
    from opencsi.localization.train import TrainConfig, robust_config

    train_kw = {
        "weight_decay": WEIGHT_DECAY,
        "max_epochs": max_epochs or sc.max_epochs,
        "patience": sc.patience,
        "device": device,
    }
    # the scale's training mode, as `opencsi experiment` (robust at smoke / medium, the paper's at paper)
    return robust_config(**train_kw) if sc.train_mode == "robust" else TrainConfig(**train_kw)


def _task(
    sp: SplitChoice,
    map_name: str,
    feat: Path,
    fs: Any,
    ps: Any,
    split_path: Path,
    c: Any,
    seed: int,
    **kw: Any,
) -> dict[str, Any]:
    """One task: a (map, split, method, seed) with its training config and its id (``kw``: base, spl,
    budget_s)."""
    from opencsi.experiments.tasks import task_id

    t = {
        "experiment": sp.experiment,
        "map": map_name,
        "benchmark_split": sp.label,
        "features": str(Path(feat).resolve()),
        "features_sha256": fs.sha256,
        "split_path": str(split_path.resolve()),
        "split_name": ps.split.name,
        "split_hash": ps.split.hash,
        "method": c.name,
        "method_spec": c.spec,
        "method_params": dict(c.params),
        "budget_s": kw["budget_s"],
        "seed": seed,
        "train": asdict(replace(kw["base"], lr=ps.lr)),
        "snapshots_per_location": kw["spl"],
        "checkpoint_dir": None,
    }
    t["task_id"] = task_id(t)
    return t


def _map_tasks(
    map_name: str,
    path: Path,
    splits: list[SplitChoice],
    choices: list,
    plan: dict[str, Any],
    *,
    sc: Any,
    seeds: int | None,
    out: Path,
    **kw: Any,
) -> list[dict[str, Any]]:
    """One map's tasks, recording its hashes and splits (or skipped splits) in ``plan`` (``kw``: base,
    spl, budget_s)."""
    from opencsi.experiments.runner import plan_splits, seeds_for
    from opencsi.localization.data import load_features
    from opencsi.localization.seam import is_deterministic

    tasks: list[dict[str, Any]] = []
    feat = features_for_map(map_name, path, out)
    fs = load_features(feat)
    locs = fs.locations()
    plan["maps"][map_name] = {
        "source": str(path),
        "features": str(feat),
        "features_sha256": fs.sha256,
        # the input's content: the features file itself, or the store its features were made from
        "source_sha256": fs.sha256 if Path(feat) == path else fs.provenance.get("source_sha256"),
        "n_locations": len(locs),
        "splits": {},
    }
    for sp in splits:
        planned = plan_splits(sp.protocol, locs, sc, sha=fs.sha256, spec=sp.spec, budget_s=kw["budget_s"])
        if not planned:
            log.warning("map %s: split %s does not fit this map; skipped", map_name, sp.label)
            plan["skipped"].append({"map": map_name, "split": sp.label})
            continue
        n_seeds = seeds_for(sp.protocol, sc, seeds)
        plan["maps"][map_name]["splits"][sp.label] = {p.split.name: p.split.hash for p in planned}
        for ps in planned:
            split_path = ps.split.save(out / "splits" / map_name)
            for c in choices:
                for seed in range(1 if is_deterministic(c.spec) else n_seeds):
                    tasks.append(_task(sp, map_name, feat, fs, ps, split_path, c, seed, **kw))
    del fs
    return tasks


def plan_tasks(
    maps: dict[str, Path],
    splits: list[SplitChoice],
    choices: list,
    *,
    scale: str,
    seeds: int | None,
    out: Path,
    device: str = "cpu",
    max_epochs: int | None = None,
    budget_s: float | None = None,
    snapshots_per_location: int | None = -1,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The tasks of a benchmark and what it rests on (maps' hashes, splits' hashes, skipped splits)."""
    from opencsi.experiments.runner import SCALES

    sc = SCALES[scale]
    spl = sc.snapshots_per_location if snapshots_per_location == -1 else snapshots_per_location
    base = _base_config(sc, device, max_epochs)
    tasks: list[dict[str, Any]] = []
    plan: dict[str, Any] = {"maps": {}, "skipped": []}
    for map_name, path in maps.items():
        tasks += _map_tasks(
            map_name,
            path,
            splits,
            choices,
            plan,
            sc=sc,
            seeds=seeds,
            out=out,
            base=base,
            spl=spl,
            budget_s=budget_s,
        )
    return tasks, plan


def _checked_inputs(maps: dict[str, Any], splits: list[str], choices: list) -> tuple[list[SplitChoice], list]:
    """The distinct splits and the methods with the centroid joined; a ConfigError when one is empty."""
    from opencsi.localization.seam import MethodChoice

    split_choices = list({s.label: s for s in map(parse_split, splits)}.values())
    if not maps or not split_choices or not choices:
        raise ConfigError("a benchmark needs at least one --map, one --split and one --model")
    if not any(c.name == "centroid" for c in choices):
        choices = [MethodChoice("centroid", "centroid", {}), *choices]
    return split_choices, choices


def _result_path(out: Path, t: dict[str, Any]) -> Path:
    """Where a task's result file lies: ``out/results/MAP/TASK.json``."""
    return out / "results" / t["map"] / f"{t['task_id']}.json"


def _order_tasks(
    tasks: list[dict[str, Any]], split_choices: list[SplitChoice], paths: dict[str, Path], choices: list
) -> None:
    """Sort ``tasks`` in place: cell by cell (split, then map), the seeded methods first in a cell."""
    from opencsi.localization.seam import is_deterministic

    split_rank = {s.label: i for i, s in enumerate(split_choices)}
    map_rank = {n: i for i, n in enumerate(paths)}
    # cell by cell (split, then map), and in a cell the seeded methods (the trained networks) before the
    # deterministic ones (the classical methods, seconds each): the longest tasks start first, so the
    # short ones fill the other workers' gaps instead of leaving a long one to finish alone at the end
    seeded = {c.name: not is_deterministic(c.spec) for c in choices}
    tasks.sort(key=lambda t: (split_rank[t["benchmark_split"]], map_rank[t["map"]], not seeded[t["method"]]))


def _run_tasks(
    todo: list[dict[str, Any]], out: Path, **sweep_kw: Any
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Run ``todo`` on the sweep executors, writing each result as it comes; returns (results, failures)."""
    from tqdm import tqdm

    from opencsi.experiments.tasks import sweep_tasks

    bar = tqdm(total=len(todo), desc="benchmark", unit="task", disable=not todo)
    failed: list[dict[str, Any]] = []

    def save(task: dict[str, Any], res: dict[str, Any]) -> None:
        bar.update(1)
        if "error" in res:
            failed.append(res)
            log.error("failed %s/%s: %s", task["map"], task["task_id"], res["error"])
            return
        res["benchmark_split"] = task["benchmark_split"]
        res["map"] = task["map"]
        p = _result_path(out, task)
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(p, res, indent=None)

    done = sweep_tasks(todo, on_result=save, **sweep_kw)
    bar.close()
    return done, failed


def _collect(todo: list[dict[str, Any]], done: list[dict[str, Any]], results: list[dict[str, Any]]) -> None:
    """Append the tasks' successful results to ``results``, each labelled with its split and map."""
    for t, r in zip(todo, done, strict=True):
        if "error" not in r:
            r["benchmark_split"], r["map"] = t["benchmark_split"], t["map"]
            results.append(r)


def _run_counts(
    tasks: list, todo: list, saved: Any, results: list, done: list, failed: list, t0: float
) -> dict[str, Any]:
    """The run record's code version, task and result counts, failures and wall time (s) since ``t0``."""
    from opencsi import code_version

    return {
        "code_version": code_version(),
        "tasks": len(tasks),
        "tasks_run": len(todo),
        "tasks_missing": saved.missing,
        "results_set_aside": saved.set_aside,
        "results_read": len(results) - sum("error" not in r for r in done),
        "results_used": len(results),
        "tasks_failed": [
            {"task_id": f["task_id"], "method": f["method"], "error": f["error"]} for f in failed
        ],
        "wall_s": time.perf_counter() - t0,
    }


def _keep_previous_run(run: dict[str, Any], out: Path) -> None:
    """For ``report_only``: keep the wall time, failures and executor of the run that made the results."""
    prev_path = out / "leaderboard.json"
    if prev_path.exists():
        try:
            prev = read_json(prev_path, "leaderboard").get("run", {})
        except UnreadableFile:
            prev = {}
        for k in ("wall_s", "tasks_failed", "executor", "workers"):
            if k in prev:
                run[k] = prev[k]
        run["report_only"] = True


def _failures(failed: list[dict[str, Any]], todo: list[dict[str, Any]], out: Path) -> Exception:
    """The LocalizerError naming the failed tasks' methods and the first failure."""
    from opencsi.localization.seam import LocalizerError

    names = sorted({f["method"] for f in failed})
    return LocalizerError(
        f"{len(failed)} of {len(todo)} tasks failed ({', '.join(names)}): no result written for them; "
        f"the leaderboard in {out} is from the others. First: {failed[0]['error']}"
    )


@dataclass(frozen=True)
class _Benchmark:
    """A benchmark's options (those of :func:`run_benchmark`; ``out``: its folder) and its steps."""

    maps: dict[str, str | os.PathLike]
    splits: list[str]
    choices: list
    out: Path
    scale: str
    seeds: int | None
    executor: str
    workers: int | None
    address: str | None
    device: str
    max_epochs: int | None
    budget_s: float | None
    snapshots_per_location: int | None
    resume: bool
    plots: bool
    report_only: bool
    reference: str | None
    batch_seeds: bool

    def _plan(self) -> tuple[list[SplitChoice], list, str, list[dict[str, Any]], dict[str, Any]]:
        """The splits, the methods, the reference method, the tasks in running order and the plan."""
        from opencsi.experiments.leaderboard import choose_reference

        split_choices, choices = _checked_inputs(self.maps, self.splits, self.choices)
        ref = choose_reference([c.name for c in choices], self.reference)
        paths = {n: Path(p) for n, p in self.maps.items()}
        tasks, plan = plan_tasks(
            paths,
            split_choices,
            choices,
            scale=self.scale,
            seeds=self.seeds,
            out=self.out,
            device=self.device,
            max_epochs=self.max_epochs,
            budget_s=self.budget_s,
            snapshots_per_location=self.snapshots_per_location,
        )
        if not tasks:
            raise OpenCSIError("no split fits any map; see the warnings above")
        _order_tasks(tasks, split_choices, paths, choices)
        return split_choices, choices, ref, tasks, plan

    def run(self) -> dict[str, Any]:
        """Plan, run and rank, as :func:`run_benchmark` says; returns the leaderboard."""
        from opencsi.experiments.leaderboard import build_leaderboard, write_outputs
        from opencsi.experiments.resume import load_saved

        out = self.out
        out.mkdir(parents=True, exist_ok=True)
        split_choices, choices, ref, tasks, plan = self._plan()
        names = [c.name for c in choices]
        saved = load_saved(
            tasks,
            partial(_result_path, out),
            resume=self.resume,
            run=not self.report_only,
            extra=("map", "benchmark_split"),
        )
        results, todo = saved.results, saved.todo
        log.info(
            "benchmark: %d tasks (%d already done), executor %s",
            len(tasks),
            len(tasks) - len(todo),
            self.executor,
        )
        t0 = time.perf_counter()
        done, failed = _run_tasks(
            todo,
            out,
            batch_seeds=self.batch_seeds,
            executor=self.executor,
            workers=self.workers,
            address=self.address,
        )
        _collect(todo, done, results)
        run = self._record(
            split_choices, choices, _run_counts(tasks, todo, saved, results, done, failed, t0), plan, ref
        )
        if self.report_only:
            _keep_previous_run(run, out)
        board = build_leaderboard(results, run, order=names, reference=ref)
        for w in board["warnings"]:  # each names its map and split, as leaderboard.md shows it
            log.warning("%s", w)
        write_outputs(board, results, out, plots=self.plots)
        if failed:
            raise _failures(failed, todo, out)
        return board

    def _record(
        self,
        split_choices: list[SplitChoice],
        choices: list,
        counts: dict[str, Any],
        plan: dict[str, Any],
        ref: str,
    ) -> dict[str, Any]:
        """The leaderboard's ``run`` record: the options, the counts, the wall time, plan and reference."""
        return {
            "scale": self.scale,
            "seeds": self.seeds,
            "splits": [s.label for s in split_choices],
            "methods": {c.name: {"spec": c.spec, "params": dict(c.params)} for c in choices},
            "executor": self.executor,
            "workers": self.workers,
            "device": self.device,
            "batch_seeds": self.batch_seeds,
            "max_epochs": self.max_epochs,
            "budget_s": self.budget_s,
            **counts,
            "plan": plan,
            "reference": ref,
        }


@locks_folder("out_dir")
def run_benchmark(
    maps: dict[str, str | os.PathLike],
    splits: list[str],
    choices: list,
    out_dir: str | os.PathLike,
    *,
    scale: str = "smoke",
    seeds: int | None = None,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    device: str = "cpu",
    max_epochs: int | None = None,
    budget_s: float | None = None,
    snapshots_per_location: int | None = -1,
    resume: bool = True,
    plots: bool = True,
    report_only: bool = False,
    reference: str | None = None,
    batch_seeds: bool = True,
) -> dict[str, Any]:
    """Plan, run (skipping saved results when ``resume``) and rank; writes ``DIR/leaderboard.{json,md,html}``
    and returns the leaderboard (``report_only``: from the saved results alone, running nothing). Tasks are
    run split by split, map by map, so an interrupted benchmark has whole cells done, and in each cell the
    seeded methods first (the trained networks: the longest tasks start first). Tasks that fail (a
    method over its budget, a wrong shape, NaN) leave no result file; the leaderboard is written from the
    others and a :class:`~opencsi.localization.seam.LocalizerError` names the failures afterwards.
    ``batch_seeds`` trains the seeds of a (map, split, method) cell as one batched program
    (:func:`opencsi.experiments.tasks.sweep_tasks`), each with the result file it would have alone.

    The centroid joins every benchmark (one cheap task a split): it is the reference of each method's
    "learned" verdict. ``reference`` names the Δ column's method (default: paper-cnn when it runs, else
    the first method). ``report_only`` keeps the wall time and failures of the run that made the results
    (from the leaderboard.json already in ``out_dir``)."""
    return _Benchmark(
        maps=maps,
        splits=splits,
        choices=choices,
        out=Path(out_dir),
        scale=scale,
        seeds=seeds,
        executor=executor,
        workers=workers,
        address=address,
        device=device,
        max_epochs=max_epochs,
        budget_s=budget_s,
        snapshots_per_location=snapshots_per_location,
        resume=resume,
        plots=plots,
        report_only=report_only,
        reference=reference,
        batch_seeds=batch_seeds,
    ).run()
