"""The whole mission in the twin: survey -> convert -> preprocess -> localize -> report.

Every stage is the same library code the CLI subcommands run; the demo only chains them, times them and
collects their figures into ``DIR/report.html`` and ``DIR/report.md``. Outputs::

    DIR/map/            the radio map folder (original layout + manifest), DIR/map/survey.png
    DIR/map.h5          the HDF5 store           DIR/features.h5   features [N, 2, 39, 4]
    DIR/localize/random-tp/, DIR/localize/buffer/   experiment results (JSON per task, summary, plots)
    DIR/figures/        CSI and pipeline figures
    DIR/report.html     DIR/report.md            DIR/demo.json (stage times, config, seed, code version)
"""

from __future__ import annotations

import dataclasses
import json
import logging
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from opencsi._version import code_version
from opencsi.acquisition.survey import Survey
from opencsi.config import Config, config_to_dict
from opencsi.core.atomic import atomic_write_text
from opencsi.core.progress import progress_bar
from opencsi.experiments.runner import run_experiment
from opencsi.formats.convert import convert_folder
from opencsi.formats.radiomap import RadioMapFolder
from opencsi.mission.page import build_report
from opencsi.plots import csi as csi_plots
from opencsi.plots import pipeline as pipeline_plots
from opencsi.plots.survey import plot_survey
from opencsi.preprocessing import preprocess_store
from opencsi.registry import make_rig

log = logging.getLogger(__name__)

#: sizes: "demo" is what `make demo` runs (under 10 min on 2 cores); "ci" the end-to-end test's (< 3 min)
SIZES: dict[str, dict[str, Any]] = {
    "demo": {
        "line_m": None,
        "step_m": None,
        "subframes": None,
        "methods": None,
        "buffer_methods": None,
        "epochs": None,
        "snapshots_per_location": None,
    },
    "ci": {
        "line_m": None,
        "step_m": 0.02,
        "subframes": 8,
        "methods": ("centroid", "knn", "paper-cnn"),
        "buffer_methods": ("centroid", "knn"),
        "epochs": 8,
        "snapshots_per_location": 8,
    },
}
#: methods of the demo: the paper's CNN, our best method on honest splits (inv-cnn), kNN, the baselines
DEMO_METHODS = ("centroid", "random-input", "knn", "paper-cnn", "inv-cnn")
#: the honest split (training locations within b of a test location removed) and who runs on it
BUFFER_METHODS = ("centroid", "knn", "paper-cnn", "inv-cnn")


@dataclasses.dataclass
class StageTimes:
    times_s: dict[str, float] = dataclasses.field(default_factory=dict)

    def run(self, name: str, fn: Callable[[], Any]) -> Any:
        print(f"[demo] {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        out = fn()
        self.times_s[name] = time.perf_counter() - t0
        print(f"[demo] {name} done in {self.times_s[name]:.1f} s", file=sys.stderr, flush=True)
        return out


def demo_config(config: Config, size: str) -> Config:
    """The config shrunk to ``size`` (``ci`` shortens the lines; ``demo`` keeps the config as given)."""
    s = SIZES[size]
    if s["line_m"] is not None:
        lines = []
        for line in config.floor.lines:
            (x0, y0), (x1, y1) = line.points[0], line.points[1]
            length = ((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5
            f = min(1.0, s["line_m"] / length)
            lines.append(
                dataclasses.replace(line, points=((x0, y0), (x0 + f * (x1 - x0), y0 + f * (y1 - y0))))
            )
        config = dataclasses.replace(config, floor=dataclasses.replace(config.floor, lines=tuple(lines)))
    survey = config.survey
    if s["step_m"] is not None:
        survey = dataclasses.replace(survey, step_m=s["step_m"])
    if s["subframes"] is not None:
        survey = dataclasses.replace(survey, subframes_per_stop=s["subframes"])
    return dataclasses.replace(config, survey=survey)


def run_demo(
    config: Config,
    out_dir: Path | str,
    *,
    size: str = "demo",
    progress: bool = True,
    workers: int | None = None,
) -> dict[str, Any]:
    """Run the whole mission into ``out_dir``; return the summary written to ``out_dir/demo.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfg = demo_config(config, size)
    stages = StageTimes()
    t_start = time.perf_counter()
    survey_info = stages.run("survey", lambda: _survey_stage(cfg, out / "map", progress))
    convert = stages.run("convert", lambda: convert_folder(out / "map", out / "map.h5"))
    prep = stages.run("preprocess", lambda: preprocess_store(out / "map.h5", out / "features.h5"))
    summary = stages.run("localize", lambda: _localize_stage(out, SIZES[size], workers))
    figures = stages.run("figures", lambda: _figures(out, cfg))
    total_s = time.perf_counter() - t_start
    info = {
        "size": size,
        "config": config_to_dict(cfg),
        "config_source": config.source,
        "seed": cfg.seed,
        "code_version": code_version(),
        "stage_times_s": stages.times_s,
        "total_s": total_s,
        "survey": survey_info,
        "convert": convert.lines(),
        "preprocess": prep.lines(),
    }
    md, html = stages.run("report", lambda: build_report(out, info, summary, figures))
    info["stage_times_s"] = stages.times_s
    info["total_s"] = time.perf_counter() - t_start
    info["report"] = {"html": str(html), "md": str(md)}
    atomic_write_text(out / "demo.json", json.dumps(info, indent=2, default=str))
    return info


def _survey_stage(cfg: Config, map_dir: Path, progress: bool) -> dict[str, Any]:
    """Survey the floor into ``map_dir`` (resuming a folder already there) and draw its figure."""
    with make_rig(cfg) as rig:
        resume = (map_dir / "locations.json").exists()
        s = Survey(rig.robot, rig.radio, rig.clock, cfg, map_dir, resume=resume, code_version=code_version())
        with progress_bar(
            "survey", "stop", total=s.n_planned, initial=len(s.folder.locations()), enabled=progress
        ) as bar:
            s.on_stop = bar.on_stop
            sim_t0 = rig.clock.now()
            result = s.run()
        sim_s = rig.clock.now() - sim_t0
    plot_survey(map_dir, map_dir / "survey.png")
    return {
        "stops": len(s.folder.locations()),
        "simulated_s": sim_s,
        "line_end_error_cm": {k: 100 * v for k, v in result.line_end_error_m.items()},
    }


def _localize_stage(out: Path, sz: dict[str, Any], workers: int | None) -> dict[str, dict[str, Any]]:
    """Run the demo's two experiments (random test points, distance buffer) on its features."""
    runs = {"random-tp": sz["methods"] or DEMO_METHODS, "buffer": sz["buffer_methods"] or BUFFER_METHODS}
    return {
        experiment: run_experiment(
            experiment,
            out / "features.h5",
            out / "localize" / experiment,
            scale="smoke",
            methods=tuple(methods),
            workers=workers,
            snapshots_per_location=sz["snapshots_per_location"] or -1,
            max_epochs=sz["epochs"],
            checkpoints=False,
            plots=True,
            resume=False,
        )
        for experiment, methods in runs.items()
    }


def survey_grid_ids(out: Path) -> list[int]:
    """Location ids of the surveyed map in ``out/map``."""
    return sorted(RadioMapFolder.open(out / "map").locations())


def _figures(out: Path, cfg: Config) -> dict[str, list[tuple[Path, str]]]:
    """CSI and pipeline figures of the surveyed map."""
    figs: dict[str, list[tuple[Path, str]]] = {"csi": [], "pipeline": []}
    fdir = out / "figures"
    fdir.mkdir(exist_ok=True)
    figs["csi"] = csi_plots.demo_figures(out / "map.h5", fdir, cfg)
    mid = len(survey_grid_ids(out)) // 2
    paths = pipeline_plots.plot_store_location(out / "map.h5", mid, fdir)
    figs["pipeline"] = [(p, f"pipeline, {p.stem.split('_')[-1]}: location {mid}") for p in paths]
    return figs
