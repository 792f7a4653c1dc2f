"""``opencsi follow tune``: Optuna over a follower's parameters, scored on a floor or the suite.

Each trial drives the follower with the trial's parameters over every floor (one task per floor, so the
trials of a batch and their floors run in parallel on the process pool, or on Ray). The sampler is
Optuna's TPE, seeded; trials are asked in batches of ``workers`` and told in order, so a seed gives the
same search for the same number of workers.

The objective is a metric of :func:`opencsi.workbench.drive.summarize`, averaged over the floors; a floor
whose lines are not all completed adds ``INCOMPLETE_PENALTY`` to it (a follower that leaves the tape is
worse than any that follows it). ``distance_m`` and ``lines_completed`` are maximised, the rest
minimised.

With ``seeds`` > 1 every trial drives each floor once per noise seed (``seed``, ``seed + 1``, ...): the
search optimises the mean of the per-seed objectives and records the worst. The best parameters are then
re-scored on ``holdout_seeds`` seeds the search never saw (the next ones), since a value tuned on one
draw of noise overfits it; ``best.toml`` records both scores and, for suite floors, how many held-out
seeds each floor passed (:func:`opencsi.workbench.suite.judge_seeds`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any

from opencsi.core.atomic import atomic_write_text
from opencsi.errors import ConfigError, DependencyNotInstalled

log = logging.getLogger(__name__)

OBJECTIVES = (
    "cross_track_rms_m",
    "cross_track_max_m",
    "lost_line_events",
    "odometry_end_error_m",
    "duration_s",
    "distance_m",
    "lines_completed",
)
MAXIMISE = ("distance_m", "lines_completed")
#: added to the objective for each floor not completed (in the objective's units: 1 m of cross-track is
#: far beyond any follower that stays on the tape)
INCOMPLETE_PENALTY = 1.0


def parse_param(text: str) -> tuple[str, float, float, str]:
    """``NAME=LOW:HIGH[:int|:log]`` -> ``(name, low, high, kind)``; kind ``float``, ``int`` or ``log``."""
    try:
        name, rng = text.split("=", 1)
        parts = rng.split(":")
        lo, hi = float(parts[0]), float(parts[1])
        kind = parts[2] if len(parts) > 2 else "float"
        if len(parts) > 3 or kind not in ("float", "int", "log"):
            raise ValueError
    except (ValueError, IndexError):
        raise ConfigError(
            f"--param {text!r}: expected NAME=LOW:HIGH, NAME=LOW:HIGH:int or NAME=LOW:HIGH:log"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or (kind == "log" and lo <= 0):
        raise ConfigError(f"--param {text!r}: needs LOW < HIGH (and LOW > 0 for :log)")
    return name.strip(), lo, hi, kind


def score(results: list[dict[str, Any]], objective: str) -> float:
    """The objective over a trial's floor results (see the module's rule)."""
    vals = []
    for r in results:
        s = r["summary"]
        v = s.get(objective)
        v = float("inf") if v is None else float(v)
        if objective in MAXIMISE:
            vals.append(v)
        else:
            vals.append(v + (0.0 if s.get("completed") and not s.get("error") else INCOMPLETE_PENALTY))
    return sum(vals) / len(vals)


def tune(
    *,
    config: str | None,
    spec: str,
    base_params: dict[str, Any],
    space: list[tuple[str, float, float, str]],
    floors: list[tuple[str, str | None]],
    trials: int,
    objective: str,
    seed: int,
    workers: int,
    executor: str,
    address: str | None,
    out: Path,
    on_trial: Callable[[int, float], None] | None = None,
    seeds: int = 1,
    holdout_seeds: int = 0,
    criteria: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Run the search; write ``out/best.toml`` (a ``[follower]`` snippet), ``out/trials.json`` and
    ``out/search.png``; return ``{"best_params", "best_value", "best_worst", "trials": [...],
    "holdout": {...} or None}`` (``criteria``: floor name -> suite pass criteria, for the held-out pass
    counts)."""
    try:
        import optuna
    except ImportError:
        raise DependencyNotInstalled(
            "opencsi follow tune needs Optuna: pip install 'opencsi-twin[gym]'"
        ) from None
    from opencsi.workbench.suite import run_tasks

    if objective not in OBJECTIVES:
        raise ConfigError(f"--objective {objective!r}: known: {', '.join(OBJECTIVES)}")
    if seeds < 1 or holdout_seeds < 0:
        raise ConfigError(f"--seeds must be >= 1 and --holdout-seeds >= 0, got {seeds} and {holdout_seeds}")
    train_seeds = [seed + k for k in range(seeds)]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="maximize" if objective in MAXIMISE else "minimize",
        sampler=optuna.samplers.TPESampler(seed=seed),
    )
    history: list[dict[str, Any]] = []
    batch = max(1, workers)
    with contextlib.ExitStack() as stack:
        if executor == "ray":  # one Ray for every batch: a local one takes seconds to start
            from opencsi.core.executors import ray_session

            stack.enter_context(ray_session(address, workers))
        while len(history) < trials:
            asked = [study.ask() for _ in range(min(batch, trials - len(history)))]
            tasks, params_of = [], []
            for t in asked:
                p = dict(base_params)
                for name, lo, hi, kind in space:
                    if kind == "int":
                        p[name] = t.suggest_int(name, int(math.ceil(lo)), int(math.floor(hi)))
                    else:
                        p[name] = t.suggest_float(name, lo, hi, log=kind == "log")
                params_of.append(p)
                tasks += _tasks(config, spec, p, floors, train_seeds)
            results = run_tasks(tasks, workers=workers, executor=executor, address=address)
            per_trial = len(floors) * len(train_seeds)
            for k, t in enumerate(asked):
                mine = results[k * per_trial : (k + 1) * per_trial]
                value, worst, per_seed = seed_scores(mine, objective)
                study.tell(t, value)
                history.append(
                    {
                        "trial": t.number,
                        "params": {n: params_of[k][n] for n, *_ in space},
                        "value": value,
                        "worst": worst,
                        "per_seed": per_seed,
                        "floors": {r["floor"]: r["summary"] for r in mine if r.get("seed") == train_seeds[0]},
                    }
                )
                if on_trial:
                    on_trial(t.number, value)
        best = study.best_trial
        best_params = {**base_params, **best.params}
        best_worst = next(h["worst"] for h in history if h["trial"] == best.number)
        holdout = None
        if holdout_seeds:
            held = [seed + seeds + k for k in range(holdout_seeds)]
            res = run_tasks(
                _tasks(config, spec, best_params, floors, held),
                workers=workers,
                executor=executor,
                address=address,
            )
            h_mean, h_worst, h_per = seed_scores(res, objective)
            holdout = {"seeds": held, "value": h_mean, "worst": h_worst, "per_seed": h_per, "floors": {}}
            if criteria:
                from opencsi.workbench.suite import judge_seeds

                for name, _ in floors:
                    if name in criteria:
                        runs = [(r.get("seed"), r["summary"]) for r in res if r["floor"] == name]
                        v = judge_seeds(runs, criteria[name])
                        holdout["floors"][name] = {
                            k: v[k] for k in ("passed", "seeds_passed", "seeds", "why")
                        }
    out.mkdir(parents=True, exist_ok=True)
    search = {"seeds": train_seeds, "value": best.value, "worst": best_worst}
    atomic_write_text(
        out / "best.toml",
        snippet(spec, best_params, objective, best.value, seed, len(history), search, holdout),
    )
    atomic_write_text(
        out / "trials.json",
        json.dumps(
            {
                "objective": objective,
                "objective_is": objective_label(objective, len(train_seeds)),
                "seed": seed,
                "seeds": train_seeds,
                "spec": spec,
                "space": space,
                "trials": history,
                "holdout": holdout,
            },
            indent=2,
            default=str,
        ),
    )
    plot_search(history, space, objective, out / "search.png", n_seeds=len(train_seeds))
    return {
        "best_params": best_params,
        "best_value": best.value,
        "best_worst": best_worst,
        "trials": history,
        "holdout": holdout,
    }


def _tasks(config, spec, params, floors, seeds) -> list[dict[str, Any]]:
    """One task per (floor, seed), floors outermost."""
    return [
        {
            "config": config,
            "floor_config": floor_cfg,
            "follower": spec,
            "params": params,
            "label": spec,
            "floor": floor_name,
            "seed": s,
        }
        for floor_name, floor_cfg in floors
        for s in seeds
    ]


def seed_scores(results: list[dict[str, Any]], objective: str) -> tuple[float, float, dict[str, float]]:
    """``(mean, worst, {seed: objective})``: :func:`score` per noise seed over its floors, their mean and
    the worst of them (the largest, or the smallest for a maximised objective)."""
    by: dict[Any, list[dict[str, Any]]] = {}
    for r in results:
        by.setdefault(r.get("seed"), []).append(r)
    per = {str(s): score(rs, objective) for s, rs in by.items()}
    vals = list(per.values())
    worst = min(vals) if objective in MAXIMISE else max(vals)
    return sum(vals) / len(vals), worst, per


def objective_label(objective: str, n_seeds: int) -> str:
    """What the search optimises, in words (the plot's axis, trials.json)."""
    pen = "" if objective in MAXIMISE else f", +{INCOMPLETE_PENALTY:g} per floor not completed"
    over = f"mean over {n_seeds} noise seeds of " if n_seeds > 1 else ""
    return f"{over}the floors' mean {objective}{pen}"


def _toml(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(round(v, 6))
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(str(v))


def _seed_range(seeds: list[int]) -> str:
    return f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}-{seeds[-1]}"


def snippet(
    spec: str,
    params: dict[str, Any],
    objective: str,
    value: float,
    seed: int,
    n: int,
    search: dict[str, Any] | None = None,
    holdout: dict[str, Any] | None = None,
) -> str:
    """The best parameters as a ``[follower]`` table to paste into a config (or pass as ``--follower``);
    comments record the search's score (mean and worst over its seeds) and the held-out seeds' score."""
    lines = [f"# opencsi follow tune: best of {n} trials by {objective} = {value:.6g} (seed {seed})"]
    if search and len(search["seeds"]) > 1:
        lines.append(
            f"# search: {_seed_range(search['seeds'])}: mean {search['value']:.6g}, "
            f"worst {search['worst']:.6g}"
        )
    if holdout:
        lines.append(
            f"# held out: {_seed_range(holdout['seeds'])} (never seen by the search): "
            f"mean {holdout['value']:.6g}, worst {holdout['worst']:.6g}"
        )
        for name, v in holdout.get("floors", {}).items():
            lines.append(f"# held out: {name}: passed {v['seeds_passed']} of {v['seeds']} seeds")
    lines += [
        "[follower]",
        f"kind = {json.dumps(spec)}",
    ]
    lines += [f"{k} = {_toml(v)}" for k, v in params.items()]
    return "\n".join(lines) + "\n"


def plot_search(history: list[dict[str, Any]], space, objective: str, path: Path, n_seeds: int = 1) -> Path:
    """Objective per trial with the best so far (and each trial's worst seed), and the objective against
    each parameter; the axis says what the objective is (:func:`objective_label`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    vals = np.array([h["value"] for h in history], dtype=float)
    fig, axes = plt.subplots(1, 1 + len(space), figsize=(4 * (1 + len(space)), 3.4), squeeze=False)
    ax = axes[0, 0]
    ax.plot(vals, "o", ms=3, label="trial")
    best = np.minimum.accumulate(vals) if objective not in MAXIMISE else np.maximum.accumulate(vals)
    ax.plot(best, "-", label="best so far")
    if n_seeds > 1:
        ax.plot([h.get("worst", np.nan) for h in history], "x", ms=3, label="worst seed")
    ax.set_xlabel("trial")
    ax.set_ylabel("\n".join(textwrap.wrap(objective_label(objective, n_seeds), 40)), fontsize=8)
    ax.set_yscale("symlog", linthresh=1e-3)
    ax.legend(fontsize=8)
    for ax, (name, *_rest) in zip(axes[0, 1:], space, strict=True):
        ax.scatter([h["params"][name] for h in history], vals, s=10, c=np.arange(len(vals)), cmap="viridis")
        ax.set_xlabel(name)
        ax.set_yscale("symlog", linthresh=1e-3)
    fig.suptitle(f"Optuna TPE search over {', '.join(n for n, *_ in space)}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
