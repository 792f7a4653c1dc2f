"""The pipeline figures: stages computed by the step functions, two PNGs written."""

from __future__ import annotations

import numpy as np

from opencsi.formats.store import StoreWriter
from opencsi.plots.pipeline import pipeline_stages, plot_pipeline, plot_store_location
from tests.unit.test_preprocessing import raw_csi


def test_the_stages_have_the_shapes_of_the_paper_figures():
    a, p = raw_csi(5)
    st = pipeline_stages(a, p)
    assert st["phase_raw"][1].shape == (5, 4, 400)
    assert np.abs(st["phase_raw"][1]).max() <= np.pi + 1e-6
    assert np.abs(np.diff(st["phase_unwrapped"][1], axis=2)).max() <= np.pi + 1e-4
    assert abs(np.polyfit(st["phase_fit"][0], st["phase_fit"][1][0, 0], 1)[0]) < 1e-6
    assert st["amplitude_smoothed"][1].shape == (5, 4, 390)
    assert st["amplitude_subsampled"][1].shape == (5, 4, 39)


def test_the_figures_are_written_as_png(tmp_path):
    a, p = raw_csi(4)
    paths = plot_pipeline(a, p, tmp_path, title="twin, location 0")
    assert [q.name for q in paths] == ["pipeline_phase.png", "pipeline_amplitude.png"]
    for q in paths:
        assert q.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and q.stat().st_size > 10_000


def test_a_location_of_a_store_can_be_drawn(tmp_path):
    a, p = raw_csi(6)
    with StoreWriter(tmp_path / "map.h5", n_subcarriers=400, provenance={}) as w:
        w.add_location(3, (0.5, 1.0), a, p)
    paths = plot_store_location(tmp_path / "map.h5", 3, tmp_path / "fig", n_snapshots=3)
    assert all(q.exists() for q in paths)
