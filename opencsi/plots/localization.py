"""Figures of a localization experiment: loss and median error with their spread per split (as the
paper's figures), error CDFs and an error map. matplotlib is imported inside the functions (Agg)."""

from __future__ import annotations

import logging
import os
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.plots.palette import method_colours

log = logging.getLogger(__name__)


def _plt():
    """``matplotlib.pyplot`` on the Agg backend."""
    import matplotlib  # heavy: only a run that draws pays for it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _group_order(groups):
    def key(g):
        try:
            return (0, float(g), g)
        except ValueError:
            return (1, 0.0, g)

    return sorted(groups, key=key)


def plot_median_by_group(results: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Median test error (cm) per group: mean over runs with ±1 std bars, one line per method variant."""
    plt = _plt()
    groups = _group_order({r["group"] for r in results})
    per: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        per[r["method"]][r["group"]].append(float(np.median(r["test"]["error_m"])))
        if r["method"] != "centroid":
            per[r["method"] + "+avg"][r["group"]].append(float(np.median(r["test"]["error_avg_m"])))
    fig, ax = plt.subplots(figsize=(8.5, 4), layout="constrained")
    xs = np.arange(len(groups))
    colour = method_colours(sorted(per))
    for i, (m, d) in enumerate(sorted(per.items())):
        mu = [100 * np.mean(d[g]) if d[g] else np.nan for g in groups]
        sd = [100 * np.std(d[g]) if d[g] else np.nan for g in groups]
        ax.errorbar(
            xs + (i - len(per) / 2) * 0.03,
            mu,
            yerr=sd,
            marker="o",
            capsize=3,
            label=m,
            color=colour[m],
            linestyle="--" if m.endswith("+avg") else "-",
        )
    ax.set_xticks(xs, groups)
    ax.set_xlabel("split group")
    ax.set_ylabel("median error (cm), mean ± std over runs")
    ax.set_title(title)
    # beside the axes, where it covers no error bar
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_losses(results: list[dict[str, Any]], path: Path, title: str, method: str = "paper-cnn") -> Path:
    """Training and validation loss per epoch of ``method``: mean over runs and ±1 std band, per group."""
    plt = _plt()
    groups = _group_order({r["group"] for r in results if r["method"] == method})
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for g in groups:
        runs = [r["history"] for r in results if r["method"] == method and r["group"] == g and r["history"]]
        for ax, key in zip(axes, ("train_loss", "val_loss"), strict=True):
            n = max(len(h[key]) for h in runs)
            a = np.full((len(runs), n), np.nan)
            for i, h in enumerate(runs):
                a[i, : len(h[key])] = h[key]
            mu, sd = np.nanmean(a, 0), np.nanstd(a, 0)
            ep = np.arange(1, n + 1)
            (line,) = ax.plot(ep, mu, label=g)
            ax.fill_between(ep, mu - sd, mu + sd, color=line.get_color(), alpha=0.2)
    for ax, t in zip(axes, ("training loss", "validation loss"), strict=True):
        ax.set_title(f"{title}: {method} {t}")
        ax.set_xlabel("epoch")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("(MSE_x + MSE_y)/2, scaled targets")
    axes[1].legend(fontsize=7, title="group")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_cdfs(results: list[dict[str, Any]], path: Path, title: str) -> Path:
    """Empirical CDF of the per-location error (cm) of each method variant, one panel per group."""
    plt = _plt()
    groups = _group_order({r["group"] for r in results})[:8]
    ncol = min(4, len(groups))
    nrow = int(np.ceil(len(groups) / ncol))
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(3.6 * ncol + 1.6, 3.2 * nrow), squeeze=False, layout="constrained"
    )
    names = {r["method"] for r in results} | {
        r["method"] + "+avg" for r in results if r["method"] != "centroid"
    }
    colour = method_colours(sorted(names))
    for ax, g in zip(axes.ravel(), groups, strict=False):
        per: dict[str, list[float]] = defaultdict(list)
        for r in results:
            if r["group"] != g:
                continue
            per[r["method"]] += r["test"]["error_m"]
            if r["method"] != "centroid":
                per[r["method"] + "+avg"] += r["test"]["error_avg_m"]
        for m, e in sorted(per.items()):
            e = np.sort(100 * np.asarray(e))
            ax.plot(
                e,
                np.arange(1, e.size + 1) / e.size,
                label=m,
                color=colour[m],
                linestyle="--" if m.endswith("+avg") else "-",
            )
        ax.set_title(f"{title} {g}", fontsize=9)
        ax.set_xlabel("error (cm)")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(groups) :]:
        ax.axis("off")
    axes[0, 0].set_ylabel("CDF over test locations")
    # one legend for the panels, beside them: it covers no curve
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=7, frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_error_map(
    results: list[dict[str, Any]], path: Path, title: str, methods: tuple[str, ...] = ("paper-cnn", "knn")
) -> Path:
    """Test locations coloured by their error (cm, seed-averaged), with the mean predictions as arrows,
    one panel per method."""
    plt = _plt()
    methods = tuple(m for m in methods if any(r["method"] == m for r in results))
    panels = []
    for m in methods:
        acc: dict[tuple[float, float], list] = defaultdict(list)
        for r in results:
            if r["method"] != m:
                continue
            for t, p, e in zip(
                r["test"]["true_m"], r["test"]["pred_mean_m"], r["test"]["error_m"], strict=True
            ):
                acc[(t[0], t[1])].append((p, e))
        if acc:
            true = np.array(list(acc))
            pred = np.array([np.mean([v[0] for v in vs], 0) for vs in acc.values()])
            err = 100 * np.array([np.mean([v[1] for v in vs]) for vs in acc.values()])
            panels.append((m, true, pred, err))
    if not panels:
        raise ValueError(f"{title}: no test results of {', '.join(methods) or 'any method'} to map")
    # the canvas follows the data's shape: a panel as wide as the figure, as tall as the survey area is
    # (within limits), the axes filled by the data (the limits grow, not the margins)
    pts = np.concatenate([np.r_[t, p] for _, t, p, _ in panels])
    span_x, span_y = np.ptp(pts[:, 0]) or 1.0, np.ptp(pts[:, 1]) or 1.0
    width_in = 9.0
    panel_h_in = float(np.clip((width_in - 1.5) * span_y / span_x, 1.8, 6.0)) + 0.9
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(width_in, panel_h_in * len(panels)), squeeze=False, layout="constrained"
    )
    vmax = max(float(np.percentile(panels[0][3], 95)), 1e-9)
    for ax, (m, true, pred, err) in zip(axes[:, 0], panels, strict=True):
        sc = ax.scatter(true[:, 0], true[:, 1], c=err, s=8, cmap="viridis", vmin=0, vmax=vmax)
        ax.quiver(
            true[:, 0],
            true[:, 1],
            pred[:, 0] - true[:, 0],
            pred[:, 1] - true[:, 1],
            angles="xy",
            scale_units="xy",
            scale=1,
            width=0.002,
            alpha=0.3,
        )
        ax.update_datalim(pred)  # the arrows' heads inside the axes too
        ax.autoscale_view()
        ax.set_title(
            f"{title}: {m} (error of each test location, cm; arrows to the mean prediction)", fontsize=9
        )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        fig.colorbar(sc, ax=ax, label="error (cm)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_experiment(
    results: list[dict[str, Any]], summary: dict[str, Any], out_dir: str | os.PathLike
) -> list[Path]:
    """All figures of one experiment into ``out_dir`` (created). Returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp = summary.get("experiment", "experiment")
    paths = [
        plot_median_by_group(results, out / "median_error.png", exp),
        plot_cdfs(results, out / "error_cdf.png", exp),
    ]
    best = summary.get("best_method", "").split("+")[0]
    paths.append(
        plot_error_map(
            results, out / "error_map.png", exp, tuple(dict.fromkeys(("paper-cnn", best or "knn")))
        )
    )
    if any(r["method"] == "paper-cnn" and r["history"] for r in results):
        paths.append(plot_losses(results, out / "loss.png", exp))
    log.info("wrote %d figures to %s", len(paths), out)
    return paths
