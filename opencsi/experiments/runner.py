"""The five experiments: their splits, the paper's hyper-parameters, scales, and one function to run one.

Learning rates and weight decay are the paper's (reference.md §1.4) where it gives them: random TP lr 1e-2;
holes lr 1e-3, 1e-5, 1e-2 (one per hole); spacing 2, 5, 10, 50, 100, 200 cm lr 1e-2, 1e-2, 1e-4, 1e-4,
1e-4, 1e-4; weight decay 1e-3 throughout. Line-out and buffer are not in the paper; they take the random-TP
values (the buffer at 0 m *is* a random-TP-like split). The project's own networks use their own lr
(:mod:`opencsi.localization.methods`), the same in every experiment.

Scales:

- ``paper``: the paper's seeds and dispositions (random TP 3 x 10, holes 3 x 10, spacing 3 (2 at 2 cm)
  x 30), every snapshot, up to 100 epochs with patience 10; line-out every line x 10 seeds; buffer 3
  dispositions x 10 seeds at 0, 2, 5, 10, 25, 50, 100 cm.
- ``medium``: what 2 cores do on a paper-size map in 10-20 min per experiment: 10 snapshots per location,
  2 seeds, 1 disposition (3 holes, 3 lines), up to 30 epochs, patience 5, every method.
  On a shared machine add ``--seeds 1 --epochs 15`` (about 9 min for holes on the twin map here).
- ``smoke``: CI and checking a set-up: 5 snapshots per location, 1 seed, 1 disposition, up to 30 epochs,
  patience 4, a reduced set of spacings / buffers / lines, fewer methods.

``paper`` trains as the paper does (:func:`~opencsi.localization.train.TrainConfig`, mode ``faithful``).
``medium`` and ``smoke`` keep the paper's lr and weight decay but train in the ``robust`` mode
(:func:`~opencsi.localization.train.robust_config`: batches small enough for 16 steps an epoch, never
under 32; one epoch of lr warm-up; a restart at half the lr after a divergent epoch, twice at most; no stop
before 10 epochs; patience at least a quarter of the epochs; the validation loss smoothed by an
exponential moving average of weight 0.5), and their random-TP split keeps at least 20 test and 20
validation locations (:data:`MIN_TEST_LOCATIONS`): a map under 100 locations is refused for them. Every
summary carries a "learned" verdict per method (:mod:`opencsi.experiments.verdict`).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from opencsi.core.atomic import atomic_write_json, atomic_write_text
from opencsi.core.folderlock import locks_folder
from opencsi.experiments import ALL_METHODS
from opencsi.experiments import splits as S
from opencsi.experiments.resume import load_saved

log = logging.getLogger(__name__)

WEIGHT_DECAY = 1e-3
#: the paper's learning rates (their split protocols choose them: :mod:`opencsi.experiments.splits`)
RANDOM_TP_LR, HOLE_LRS, SPACING_LRS = S.RANDOM_TP_LR, S.HOLE_LRS, S.SPACING_LRS
BUFFERS_M = (0.0, 0.02, 0.05, 0.10, 0.25, 0.50, 1.00)
#: medium runs every method: inv-cnn (the paper's network on phase/timing-invariant features) is the one that
#: beat the paper's CNN on random TP and line-out of the twin map with paired intervals
MEDIUM_METHODS = ALL_METHODS
#: random TP at smoke / medium scale: at least 20 test and 20 validation locations, and a map too small to
#: train on 60 % of its locations after that is refused (100 locations; two 0.6 m lines at 1 cm hold 122)
MIN_TEST_LOCATIONS = 20
MIN_VAL_LOCATIONS = 20
MIN_TRAIN_SHARE = S.MIN_TRAIN_SHARE
SMOKE_METHODS = ("centroid", "random-input", "paper-cnn", "knn", "inv-mlp", "large-scale", "gated-knn")


@dataclass(frozen=True)
class Scale:
    """Sizes of one experiment run (see the module docstring)."""

    name: str
    seeds: int
    dispositions: int
    spacing_dispositions: int
    snapshots_per_location: int | None
    max_epochs: int
    patience: int
    spacings_m: tuple[float, ...]
    buffers_m: tuple[float, ...]
    n_lines_out: int | None
    methods: tuple[str, ...]
    spacing_seeds: int | None = None
    #: ``faithful`` (the paper's training recipe) or ``robust`` (:mod:`opencsi.localization.train`)
    train_mode: str = "faithful"
    #: random TP keeps at least this many test / validation locations (0: the paper's 5 % each)
    min_test_locations: int = 0
    min_val_locations: int = 0


SCALES: dict[str, Scale] = {
    "paper": Scale(
        "paper",
        seeds=10,
        dispositions=3,
        spacing_dispositions=3,
        snapshots_per_location=None,
        max_epochs=100,
        patience=10,
        spacings_m=tuple(SPACING_LRS),
        buffers_m=BUFFERS_M,
        n_lines_out=None,
        methods=ALL_METHODS,
        spacing_seeds=30,
    ),
    "medium": Scale(
        "medium",
        seeds=2,
        dispositions=1,
        spacing_dispositions=1,
        snapshots_per_location=10,
        max_epochs=30,
        patience=5,
        spacings_m=tuple(SPACING_LRS),
        buffers_m=(0.0, 0.05, 0.25, 0.5),
        n_lines_out=3,
        methods=MEDIUM_METHODS,
        train_mode="robust",
        min_test_locations=MIN_TEST_LOCATIONS,
        min_val_locations=MIN_VAL_LOCATIONS,
    ),
    "smoke": Scale(
        "smoke",
        seeds=1,
        dispositions=1,
        spacing_dispositions=1,
        snapshots_per_location=5,
        max_epochs=30,
        patience=4,
        spacings_m=(0.02, 0.10, 0.50),
        buffers_m=(0.0, 0.10),
        n_lines_out=1,
        methods=SMOKE_METHODS,
        train_mode="robust",
        min_test_locations=MIN_TEST_LOCATIONS,
        min_val_locations=MIN_VAL_LOCATIONS,
    ),
}


@dataclass(frozen=True)
class PlannedSplit:
    split: S.Split
    lr: float


def plan_splits(
    experiment: Any,
    locs,
    scale: Scale,
    sha: str = "",
    *,
    spec: str | None = None,
    budget_s: float | None = None,
) -> list[PlannedSplit]:
    """The splits of an experiment (a split spec, ``NAME[:ARG]``, or a protocol) at a scale, each with
    the lr its protocol gives it, checked at the seam; a plug-in protocol is called in a sandboxed worker
    (:func:`opencsi.experiments.isolation.protocol_splits`; ``spec``: how the run named a protocol given
    built, ``budget_s`` its time limit)."""
    from opencsi.experiments.isolation import protocol_splits

    protocol = split_protocol(experiment)
    if spec is None and isinstance(experiment, str):
        spec = experiment
    got = protocol_splits(protocol, locs, scale, sha, spec=spec, budget_s=budget_s)
    return [PlannedSplit(sp, lr) for sp, lr in got]


def split_protocol(experiment: Any) -> S.SplitProtocol:
    """``experiment`` as a :class:`~opencsi.experiments.splits.SplitProtocol` (built by the registry from
    a spec)."""
    if isinstance(experiment, S.SplitProtocol):
        return experiment
    from opencsi.registry import make_split

    return make_split(str(experiment))


def seeds_for(experiment: Any, scale: Scale, seeds: int | None) -> int:
    """How many seeds a trained method runs per split: ``seeds`` when given, else the protocol's."""
    return seeds if seeds is not None else split_protocol(experiment).seeds(scale)


@locks_folder("out_dir")
def run_experiment(
    experiment: str,
    features: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    scale: str = "smoke",
    methods: tuple[str, ...] | None = None,
    method_params: dict[str, dict[str, Any]] | None = None,
    budget_s: float | None = None,
    seeds: int | None = None,
    executor: str = "local",
    workers: int | None = None,
    address: str | None = None,
    device: str = "cpu",
    precision: str = "fp32",
    batch_seeds: bool = True,
    snapshots_per_location: int | None = -1,
    max_epochs: int | None = None,
    lr: float | None = None,
    weight_decay: float | None = None,
    checkpoints: bool = True,
    plots: bool = True,
    resume: bool = True,
) -> dict[str, Any]:
    """Plan, run and summarise one experiment; writes ``out_dir/{splits,results,checkpoints,plots}``,
    ``out_dir/summary.json`` + ``summary.md`` and the per-location table ``errors.csv``
    (:mod:`opencsi.experiments.tables`). Returns the summary.

    ``snapshots_per_location=-1`` takes the scale's value; ``None`` keeps every snapshot. ``lr`` overrides
    the paper's lr of every split (for the paper's methods). ``precision``: the networks' arithmetic
    (``fp32``, ``tf32``, ``bf16``: :class:`~opencsi.localization.device.TrainDevice`). ``methods`` are
    localizer specs, optionally ``NAME=SPEC`` (:func:`opencsi.localization.seam.parse_method`);
    ``method_params`` maps a name to its constructor's parameters; ``budget_s`` bounds each task's fit +
    predict. A method that fails leaves no result file; the others are saved and the run raises a
    :class:`~opencsi.localization.seam.LocalizerError` naming the failures. ``batch_seeds`` trains the
    seeds of a (split, method) as one batched program (:func:`opencsi.experiments.tasks.sweep_tasks`),
    each with the result file it would have alone; ``False`` trains every task alone.
    """
    sc = SCALES[scale]
    protocol = split_protocol(experiment)
    choices = _choose_methods(methods or sc.methods, method_params)
    run = _Run(
        experiment=protocol.label,
        scale=scale,
        sc=sc,
        features=features,
        out=Path(out_dir),
        methods=tuple(c.name for c in choices),
        n_seeds=seeds_for(protocol, sc, seeds),
        spl=sc.snapshots_per_location if snapshots_per_location == -1 else snapshots_per_location,
        executor=executor,
        device=device,
        precision=precision,
        batch_seeds=batch_seeds,
    )
    fs = _plan(run, protocol, experiment if isinstance(experiment, str) else None, budget_s)
    base = _train_base(run, weight_decay, max_epochs)
    _build_tasks(run, choices, fs.sha256, base, lr, budget_s, checkpoints)
    del fs
    return _execute(run, resume, workers, address, plots)


@dataclass
class _Run:
    """The shared state of one :func:`run_experiment` call: what it runs, where, and the tasks it planned."""

    experiment: str
    scale: str
    sc: Scale
    features: str | os.PathLike
    out: Path
    methods: tuple[str, ...]
    n_seeds: int
    spl: int | None
    executor: str
    device: str
    precision: str
    batch_seeds: bool
    planned: list[PlannedSplit] = field(default_factory=list)
    tasks: list[dict[str, Any]] = field(default_factory=list)


def _choose_methods(methods: tuple[str, ...], method_params: dict[str, dict[str, Any]] | None) -> list[Any]:
    """The run's methods as checked :class:`~opencsi.localization.seam.MethodChoice` (centroid added)."""
    from opencsi.localization.seam import MethodChoice, check_method, parse_method

    texts = list(methods)
    if not any(parse_method(t)[0] == "centroid" for t in texts):
        texts.insert(0, "centroid")  # the reference of every "did it learn" verdict (one cheap task a split)
    choices = []
    for text in texts:
        name, spec = parse_method(text)
        choices.append(MethodChoice(name, spec, dict((method_params or {}).get(name, {}))))
        check_method(choices[-1])
    return choices


def _plan(run: _Run, protocol: S.SplitProtocol, split_text: str | None, budget_s: float | None) -> Any:
    """Make the output folders, load the features and plan the splits into ``run``; returns the features."""
    from opencsi.localization.data import load_features

    for sub in ("splits", "results"):
        (run.out / sub).mkdir(parents=True, exist_ok=True)
    fs = load_features(run.features)
    locs = fs.locations()
    run.planned = plan_splits(protocol, locs, run.sc, sha=fs.sha256, spec=split_text, budget_s=budget_s)
    if not run.planned:
        from opencsi.errors import OpenCSIError

        raise OpenCSIError(
            f"experiment {run.experiment}: no split fits this map ({len(locs)} locations, "
            f"{int(locs.line.max()) + 1} lines); see the warnings above"
        )
    return fs


def _train_base(run: _Run, weight_decay: float | None, max_epochs: int | None) -> Any:
    """The training config every task starts from: the scale's mode, the paper's weight decay unless given."""
    from opencsi.localization.train import TrainConfig, robust_config

    train_kw = {
        "weight_decay": WEIGHT_DECAY if weight_decay is None else weight_decay,
        "max_epochs": max_epochs or run.sc.max_epochs,
        "patience": run.sc.patience,
        "device": run.device,
        "precision": run.precision,
    }
    return robust_config(**train_kw) if run.sc.train_mode == "robust" else TrainConfig(**train_kw)


def _build_tasks(
    run: _Run,
    choices: list[Any],
    features_sha256: str,
    base: Any,
    lr: float | None,
    budget_s: float | None,
    checkpoints: bool,
) -> None:
    """Save every planned split and append one task per (split, method, seed) to ``run.tasks``."""
    from opencsi.experiments.tasks import task_id
    from opencsi.localization.seam import is_deterministic

    out = run.out
    for ps in run.planned:
        path = ps.split.save(out / "splits")
        for choice in choices:
            m = choice.name
            for seed in range(1 if is_deterministic(choice.spec) else run.n_seeds):
                cfg = replace(base, lr=ps.lr if lr is None else lr)
                t = {
                    "experiment": run.experiment,
                    "features": str(Path(run.features).resolve()),
                    "features_sha256": features_sha256,
                    "split_path": str(path.resolve()),
                    "split_name": ps.split.name,
                    "split_hash": ps.split.hash,
                    "method": m,
                    "method_spec": choice.spec,
                    "method_params": dict(choice.params),
                    "budget_s": budget_s,
                    "seed": seed,
                    "train": asdict(cfg),
                    "snapshots_per_location": run.spl,
                    "checkpoint_dir": str((out / "checkpoints").resolve()) if checkpoints else None,
                }
                t["task_id"] = task_id(t)
                run.tasks.append(t)


def _execute(
    run: _Run, resume: bool, workers: int | None, address: str | None, plots: bool
) -> dict[str, Any]:
    """Pin the seed groups, take the saved results, run the rest, write the outputs; returns the summary."""
    from opencsi.experiments.tasks import pin_groups, tasks_to_run

    if run.batch_seeds:
        pin_groups(run.tasks)  # on a GPU a task's id names the group it trains in
    saved = load_saved(run.tasks, lambda t: run.out / "results" / f"{t['task_id']}.json", resume=resume)
    todo = tasks_to_run(run.tasks, {r["task_id"] for r in saved.results})  # a pinned group retrains whole
    rerun = {t["task_id"] for t in todo}
    results: list[dict[str, Any]] = [r for r in saved.results if r["task_id"] not in rerun]
    log.info(
        "%s: %d splits, %d tasks (%d already done), executor %s",
        run.experiment,
        len(run.planned),
        len(run.tasks),
        len(run.tasks) - len(todo),
        run.executor,
    )
    t0 = time.perf_counter()
    results += _sweep(run, todo, workers, address)
    return _write_outputs(run, results, t0, plots)


def _sweep(
    run: _Run, todo: list[dict[str, Any]], workers: int | None, address: str | None
) -> list[dict[str, Any]]:
    """Run the tasks to do, saving each result as it comes; raise naming the failures, if any."""
    from opencsi.experiments.tasks import sweep_tasks
    from opencsi.localization.seam import LocalizerError

    out = run.out

    def save(task: dict[str, Any], res: dict[str, Any]) -> None:
        if "error" in res:
            log.error("failed %s: %s", task["task_id"], res["error"])
            return
        atomic_write_json(out / "results" / f"{task['task_id']}.json", res, indent=None)
        log.info("done %s (%.1f s)", task["task_id"], res["time_s"])

    done = sweep_tasks(
        todo,
        batch_seeds=run.batch_seeds,
        executor=run.executor,
        workers=workers,
        address=address,
        on_result=save,
    )
    failed = [r for r in done if "error" in r]
    if failed:
        names = sorted({r["method"] for r in failed})
        raise LocalizerError(
            f"{len(failed)} of {len(done)} tasks failed ({', '.join(names)}); no result written for "
            f"them, the others are in {out / 'results'}. First: {failed[0]['error']}"
        )
    return done


def _write_outputs(run: _Run, results: list[dict[str, Any]], t0: float, plots: bool) -> dict[str, Any]:
    """Summarise the results and write ``summary.json``, ``summary.md``, ``errors.csv`` and the plots."""
    from opencsi import code_version
    from opencsi.experiments.report import summarize_experiment, write_markdown

    out, features = run.out, run.features
    summary = summarize_experiment(results, run.experiment)
    summary["run"] = {
        "experiment": run.experiment,
        "scale": run.scale,
        "methods": list(run.methods),
        "seeds": run.n_seeds,
        "snapshots_per_location": run.spl,
        "executor": run.executor,
        "device": run.device,
        "precision": run.precision,
        "batch_seeds": run.batch_seeds,
        "features": str(features),
        "features_sha256": results[0]["features_sha256"],
        "code_version": code_version(),
        "wall_s": time.perf_counter() - t0,
        "tasks": len(run.tasks),
        "task_ids": [t["task_id"] for t in run.tasks],
        "splits": {p.split.name: p.split.hash for p in run.planned},
    }
    for w in summary.get("warnings", []):
        log.warning("%s", w)
    atomic_write_json(out / "summary.json", summary)
    atomic_write_text(out / "summary.md", write_markdown(summary))
    from opencsi.experiments.tables import write_errors

    write_errors(results, out, map_name=Path(features).stem)
    if plots:
        from opencsi.plots.localization import plot_experiment

        plot_experiment(results, summary, out / "plots")
    return summary
