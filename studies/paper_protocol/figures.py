"""The paper's three figures redrawn from the twin's protocol results: median error against spacing
(mean ± one standard deviation over models), the random-TP error CDF, and the holes.

matplotlib is imported inside the functions (Agg), as in :mod:`opencsi.plots`.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import numpy as np

from opencsi.plots.palette import method_colours
from studies.paper_protocol.report import (
    METHOD_ORDER,
    PAPER_RANDOM_TP_M,
    PAPER_SPACING_BEATS,
    model_medians,
)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _methods(a: dict[str, np.ndarray]) -> list[str]:
    return [m for m in METHOD_ORDER if (a["method"] == m).any()]


def spacing_figure(a: dict[str, np.ndarray], path: Path, label: str) -> Path:
    """Median error against RP spacing, each method's models' medians: mean ± one standard deviation."""
    plt = _plt()
    colours = method_colours(METHOD_ORDER)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    cms = [cm for cm in PAPER_SPACING_BEATS if (a["experiment"] == f"spacing:{cm}").any()]
    for m in _methods(a):
        mean, sd = [], []
        for cm in cms:
            med = model_medians(a, (a["experiment"] == f"spacing:{cm}") & (a["method"] == m))
            mean.append(100 * med.mean())
            sd.append(100 * med.std())
        ax.errorbar(cms, mean, yerr=sd, marker="o", capsize=3, label=m, color=colours[m])
    for cm in cms:
        txt = "paper: beats" if PAPER_SPACING_BEATS[cm] else "paper: not"
        ax.annotate(txt, (cm, 0.02), xycoords=("data", "axes fraction"), ha="center", fontsize=7, color="0.3")
    ax.set_xscale("log")
    ax.set_xticks(cms, [str(c) for c in cms])
    ax.set_xlabel("reference-point spacing (cm)")
    ax.set_ylabel("median error (cm)")
    ax.set_title(f"Spacing: median error, mean ± 1 sd over models\n{label}", fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def random_tp_cdf(a: dict[str, np.ndarray], path: Path, label: str) -> Path:
    """CDF of the per-location errors of every random-TP model, per method, with the paper's medians."""
    plt = _plt()
    colours = method_colours(METHOD_ORDER)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    rtp = a["experiment"] == "random-tp"
    for m in _methods(a):
        sel = np.flatnonzero(rtp & (a["method"] == m))
        if not sel.size:
            continue
        e = np.sort(
            np.concatenate([a["error_m"][a["start"][i] : a["start"][i] + a["count"][i]] for i in sel])
        )
        ax.plot(
            100 * e, np.arange(1, e.size + 1) / e.size, label=f"{m} ({sel.size} models)", color=colours[m]
        )
    for m, v in PAPER_RANDOM_TP_M.items():
        if m in colours and m != "random-input":
            ax.axvline(100 * v, ls="--", lw=1, color=colours[m])
            ax.annotate(f"paper {m} {100 * v:.0f} cm", (100 * v, 0.5), rotation=90, fontsize=7, va="center")
    ax.set_xlabel("per-location error (cm)")
    ax.set_ylabel("share of test locations")
    ax.set_title(f"Random TP: error CDF over every model's test locations\n{label}", fontsize=8)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def holes_figure(a: dict[str, np.ndarray], path: Path, label: str) -> Path:
    """Each hole's median error per method: mean ± one standard deviation over models (bars)."""
    plt = _plt()
    colours = method_colours(METHOD_ORDER)
    holes = sorted(set(a["split"][a["experiment"] == "holes"].tolist()))
    methods = _methods(a)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    w = 0.8 / max(1, len(methods))
    for j, m in enumerate(methods):
        mean, sd = [], []
        for h in holes:
            med = model_medians(a, (a["split"] == h) & (a["method"] == m))
            mean.append(100 * med.mean() if med.size else np.nan)
            sd.append(100 * med.std() if med.size else 0.0)
        x = np.arange(len(holes)) + (j - (len(methods) - 1) / 2) * w
        ax.bar(x, mean, w, yerr=sd, capsize=3, label=m, color=colours[m])
    ax.set_xticks(np.arange(len(holes)), holes)
    ax.set_ylabel("median error (cm)")
    ax.set_title(f"Holes (50 x 50 cm, 51 test points each): mean ± 1 sd over models\n{label}", fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def all_figures(a: dict[str, np.ndarray], folder: Path, label: str) -> dict[str, Any]:
    """The three figures in ``folder``, each titled with the run's label (wrapped); their file names."""
    label = "\n".join(textwrap.wrap(label, 100))
    return {
        "spacing": spacing_figure(a, folder / "spacing.png", label).name,
        "random_tp_cdf": random_tp_cdf(a, folder / "random_tp_cdf.png", label).name,
        "holes": holes_figure(a, folder / "holes.png", label).name,
    }
