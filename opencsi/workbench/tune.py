"""``opencsi follow tune``: Optuna over a follower's parameters, scored on a floor or the suite.

Each trial drives the follower with the trial's parameters over every floor (one task per floor, so the
trials of a batch and their floors run in parallel on the process pool, or on Ray). The sampler is
Optuna's TPE, seeded; trials are asked in batches of ``workers`` and told in order, so a seed gives the
same search for the same number of workers.

The objective is a metric of :func:`opencsi.workbench.drive.summarize`, averaged over the floors; a floor
whose lines are not all completed adds ``INCOMPLETE_PENALTY`` to it (a follower that leaves the tape is
worse than any that follows it). ``distance_m`` and ``lines_completed`` are maximised, the rest
minimised.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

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
) -> dict[str, Any]:
    """Run the search; write ``out/best.toml`` (a ``[follower]`` snippet), ``out/trials.json`` and
    ``out/search.png``; return ``{"best_params", "best_value", "trials": [...]}``."""
    try:
        import optuna
    except ImportError:
        raise DependencyNotInstalled(
            "opencsi follow tune needs Optuna: pip install 'opencsi-twin[gym]'"
        ) from None
    from opencsi.workbench.suite import run_tasks

    if objective not in OBJECTIVES:
        raise ConfigError(f"--objective {objective!r}: known: {', '.join(OBJECTIVES)}")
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
                for floor_name, floor_cfg in floors:
                    tasks.append(
                        {
                            "config": config,
                            "floor_config": floor_cfg,
                            "follower": spec,
                            "params": p,
                            "label": spec,
                            "floor": floor_name,
                            "seed": seed,
                        }
                    )
            results = run_tasks(tasks, workers=workers, executor=executor, address=address)
            for k, t in enumerate(asked):
                mine = results[k * len(floors) : (k + 1) * len(floors)]
                value = score(mine, objective)
                study.tell(t, value)
                history.append(
                    {
                        "trial": t.number,
                        "params": {n: params_of[k][n] for n, *_ in space},
                        "value": value,
                        "floors": {r["floor"]: r["summary"] for r in mine},
                    }
                )
                if on_trial:
                    on_trial(t.number, value)
    best = study.best_trial
    best_params = {**base_params, **best.params}
    out.mkdir(parents=True, exist_ok=True)
    (out / "best.toml").write_text(snippet(spec, best_params, objective, best.value, seed, len(history)))
    (out / "trials.json").write_text(
        json.dumps(
            {"objective": objective, "seed": seed, "spec": spec, "space": space, "trials": history},
            indent=2,
            default=str,
        )
    )
    plot_search(history, space, objective, out / "search.png")
    return {"best_params": best_params, "best_value": best.value, "trials": history}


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


def snippet(spec: str, params: dict[str, Any], objective: str, value: float, seed: int, n: int) -> str:
    """The best parameters as a ``[follower]`` table to paste into a config (or pass as ``--follower``)."""
    lines = [
        f"# opencsi follow tune: best of {n} trials by {objective} = {value:.6g} (seed {seed})",
        "[follower]",
        f"kind = {json.dumps(spec)}",
    ]
    lines += [f"{k} = {_toml(v)}" for k, v in params.items()]
    return "\n".join(lines) + "\n"


def plot_search(history: list[dict[str, Any]], space, objective: str, path: Path) -> Path:
    """Objective per trial with the best so far, and the objective against each parameter."""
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
    ax.set_xlabel("trial")
    ax.set_ylabel(objective)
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
