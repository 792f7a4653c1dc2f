"""The figures a person reads: legends cover neither the axis labels nor the data's panels, and the data
fill the axes (the survey plot of a tiny survey, the error maps of a made-up experiment)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from opencsi.commands.cli import main


@pytest.fixture
def drawn(monkeypatch):
    """Every figure saved during the test, drawn, with its layout done."""
    figures: list[Figure] = []
    save = Figure.savefig

    def keep(self, *args, **kwargs):
        save(self, *args, **kwargs)
        figures.append(self)

    monkeypatch.setattr(Figure, "savefig", keep)
    return figures


def _boxes_overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def _data_fill(ax) -> float:
    """The share of the axes' x and y extent the plotted points span (the smaller of the two)."""
    pts = np.concatenate([c.get_offsets() for c in ax.collections if len(c.get_offsets())])
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return min(np.ptp(pts[:, 0]) / (x1 - x0), np.ptp(pts[:, 1]) / (y1 - y0))


def test_the_survey_legend_sits_clear_of_the_x_label_and_the_data_fill_the_axes(tmp_path, drawn):
    (tmp_path / "c.toml").write_text(
        '[robot]\nurl = "sim://ideal"\n[survey]\nstep_m = 0.1\nsubframes_per_stop = 4\n'
    )
    assert (
        main(["survey", "--config", str(tmp_path / "c.toml"), "--out", str(tmp_path / "m"), "--no-progress"])
        == 0
    )
    fig = drawn[-1]
    ax = fig.axes[0]
    canvas = FigureCanvasAgg(fig)  # the figure as it was saved, laid out again on a fresh canvas
    canvas.draw()
    r = canvas.get_renderer()
    legend = fig.legends[0].get_window_extent(r)
    assert not _boxes_overlap(legend, ax.xaxis.label.get_window_extent(r)), "legend on the x label"
    assert not _boxes_overlap(legend, ax.get_window_extent(r)), "legend on the plot"
    colorbar = fig.axes[1].get_window_extent(r)
    assert colorbar.height == pytest.approx(ax.get_window_extent(r).height, rel=0.05)
    assert _data_fill(ax) > 0.6, "the data leave most of the axes empty"


def test_the_error_maps_are_filled_by_the_test_locations(tmp_path, drawn):
    from opencsi.plots.localization import plot_error_map

    rng = np.random.default_rng(0)
    true = np.c_[rng.uniform(1.0, 2.0, 60), rng.choice([1.0, 1.5], 60)]  # two 1 m lines, 50 cm apart
    results = []
    for method in ("paper-cnn", "knn"):
        pred = true + rng.normal(0, 0.05, true.shape)
        error = np.linalg.norm(pred - true, axis=1)
        results.append(
            {
                "method": method,
                "test": {"true_m": true.tolist(), "pred_mean_m": pred.tolist(), "error_m": error.tolist()},
            }
        )
    plot_error_map(results, tmp_path / "err.png", "random-tp")
    fig = drawn[-1]
    maps = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert len(maps) == 2
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    r = canvas.get_renderer()
    width_px, height_px = fig.bbox.width, fig.bbox.height
    for ax in maps:
        box = ax.get_window_extent(r)
        assert box.width > 0.65 * width_px, f"the map is {box.width / width_px:.0%} of the canvas wide"
        assert box.height > 0.5 * height_px / len(maps), f"the map is {box.height / height_px:.0%} tall"
        assert _data_fill(ax) > 0.6, "the locations leave most of the map empty"
