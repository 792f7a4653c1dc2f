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
    from opencsi.experiments.runner import SCALES, WEIGHT_DECAY, plan_splits, seeds_for
    from opencsi.experiments.tasks import task_id
    from opencsi.localization.data import load_features
    from opencsi.localization.seam import is_deterministic
    from opencsi.localization.train import TrainConfig, robust_config

    sc = SCALES[scale]
    spl = sc.snapshots_per_location if snapshots_per_location == -1 else snapshots_per_location
    train_kw = {
        "weight_decay": WEIGHT_DECAY,
        "max_epochs": max_epochs or sc.max_epochs,
        "patience": sc.patience,
        "device": device,
    }
    # the scale's training mode, as `opencsi experiment` (robust at smoke / medium, the paper's at paper)
    base = robust_config(**train_kw) if sc.train_mode == "robust" else TrainConfig(**train_kw)
    tasks: list[dict[str, Any]] = []
    plan: dict[str, Any] = {"maps": {}, "skipped": []}
    for map_name, path in maps.items():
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
            planned = plan_splits(sp.protocol, locs, sc, sha=fs.sha256, spec=sp.spec, budget_s=budget_s)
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
                            "budget_s": budget_s,
                            "seed": seed,
                            "train": asdict(replace(base, lr=ps.lr)),
                            "snapshots_per_location": spl,
                            "checkpoint_dir": None,
                        }
                        t["task_id"] = task_id(t)
                        tasks.append(t)
        del fs
    return tasks, plan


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
    from tqdm import tqdm

    from opencsi import code_version
    from opencsi.experiments.leaderboard import build_leaderboard, choose_reference, write_outputs
    from opencsi.experiments.resume import load_saved
    from opencsi.experiments.tasks import sweep_tasks
    from opencsi.localization.seam import LocalizerError, MethodChoice, is_deterministic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    split_choices = list({s.label: s for s in map(parse_split, splits)}.values())
    if not maps or not split_choices or not choices:
        raise ConfigError("a benchmark needs at least one --map, one --split and one --model")
    if not any(c.name == "centroid" for c in choices):
        choices = [MethodChoice("centroid", "centroid", {}), *choices]
    names = [c.name for c in choices]
    ref = choose_reference(names, reference)
    paths = {n: Path(p) for n, p in maps.items()}
    tasks, plan = plan_tasks(
        paths,
        split_choices,
        choices,
        scale=scale,
        seeds=seeds,
        out=out,
        device=device,
        max_epochs=max_epochs,
        budget_s=budget_s,
        snapshots_per_location=snapshots_per_location,
    )
    if not tasks:
        raise OpenCSIError("no split fits any map; see the warnings above")

    def result_path(t: dict[str, Any]) -> Path:
        return out / "results" / t["map"] / f"{t['task_id']}.json"

    split_rank = {s.label: i for i, s in enumerate(split_choices)}
    map_rank = {n: i for i, n in enumerate(paths)}
    # cell by cell (split, then map), and in a cell the seeded methods (the trained networks) before the
    # deterministic ones (the classical methods, seconds each): the longest tasks start first, so the
    # short ones fill the other workers' gaps instead of leaving a long one to finish alone at the end
    seeded = {c.name: not is_deterministic(c.spec) for c in choices}
    tasks.sort(key=lambda t: (split_rank[t["benchmark_split"]], map_rank[t["map"]], not seeded[t["method"]]))
    saved = load_saved(
        tasks, result_path, resume=resume, run=not report_only, extra=("map", "benchmark_split")
    )
    results, todo = saved.results, saved.todo
    log.info(
        "benchmark: %d tasks (%d already done), executor %s", len(tasks), len(tasks) - len(todo), executor
    )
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
        p = result_path(task)
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(p, res, indent=None)

    t0 = time.perf_counter()
    done = sweep_tasks(
        todo,
        batch_seeds=batch_seeds,
        executor=executor,
        workers=workers,
        address=address,
        on_result=save,
    )
    bar.close()
    for t, r in zip(todo, done, strict=True):
        if "error" not in r:
            r["benchmark_split"], r["map"] = t["benchmark_split"], t["map"]
            results.append(r)
    run = {
        "scale": scale,
        "seeds": seeds,
        "splits": [s.label for s in split_choices],
        "methods": {c.name: {"spec": c.spec, "params": dict(c.params)} for c in choices},
        "executor": executor,
        "workers": workers,
        "device": device,
        "batch_seeds": batch_seeds,
        "max_epochs": max_epochs,
        "budget_s": budget_s,
        "code_version": code_version(),
        "tasks": len(tasks),
        "tasks_run": len(todo),
        "tasks_missing": saved.missing,
        "results_set_aside": saved.set_aside,
        "tasks_failed": [
            {"task_id": f["task_id"], "method": f["method"], "error": f["error"]} for f in failed
        ],
        "wall_s": time.perf_counter() - t0,
        "plan": plan,
        "reference": ref,
    }
    prev_path = out / "leaderboard.json"
    if report_only and prev_path.exists():
        try:
            prev = read_json(prev_path, "leaderboard").get("run", {})
        except UnreadableFile:
            prev = {}
        for k in ("wall_s", "tasks_run", "tasks_failed", "executor", "workers"):
            if k in prev:
                run[k] = prev[k]
        run["report_only"] = True
    board = build_leaderboard(results, run, order=names, reference=ref)
    for w in board["warnings"]:  # each names its map and split, as leaderboard.md shows it
        log.warning("%s", w)
    write_outputs(board, results, out, plots=plots)
    if failed:
        names = sorted({f["method"] for f in failed})
        raise LocalizerError(
            f"{len(failed)} of {len(todo)} tasks failed ({', '.join(names)}): no result written for them; "
            f"the leaderboard in {out} is from the others. First: {failed[0]['error']}"
        )
    return board
