"""``opencsi plot`` draws the figures of a radio map folder, a store and a features file of a tiny survey in
the kinematic twin, and names a bad input without a traceback."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from opencsi.commands.cli import main

CONFIG = """
[robot]
url = "sim://ideal"
[survey]
step_m = 0.05
subframes_per_stop = 12
[[floor.lines]]
points = [[1.5, 1.2], [1.8, 1.2]]
name = "short"
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 30 cm survey: its map folder, store and features file."""
    d = tmp_path_factory.mktemp("tiny")
    (d / "c.toml").write_text(textwrap.dedent(CONFIG))
    assert (
        main(["survey", "--config", str(d / "c.toml"), "--out", str(d / "map"), "--no-progress", "--no-plot"])
        == 0
    )
    assert main(["convert", str(d / "map"), "--out", str(d / "map.h5"), "--no-progress"]) == 0
    assert main(["preprocess", str(d / "map.h5"), "--out", str(d / "features.h5"), "--no-progress"]) == 0
    return d


def _png_ok(path) -> None:
    import matplotlib.image

    img = matplotlib.image.imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 200
    assert np.ptp(img[..., :3]) > 0.5, f"{path} is blank"


@pytest.mark.parametrize(
    "what, names",
    [
        ("map", {"survey.png", "csi_subframes.png", "pipeline_phase.png", "pipeline_amplitude.png"}),
        (
            "map.h5",
            {"csi_subframes.png", "csi_amplitude_map.png", "pipeline_phase.png", "pipeline_amplitude.png"},
        ),
        ("features.h5", {"features_location.png", "features_amplitude_map.png"}),
    ],
)
def test_plot_draws_the_figures_of_each_kind_of_input(tiny, tmp_path, capsys, what, names):
    out = tmp_path / "figs"
    assert main(["plot", str(tiny / what), "--out", str(out)]) == 0
    assert {p.name for p in out.glob("*.png")} == names
    for p in out.glob("*.png"):
        _png_ok(p)
    printed = capsys.readouterr().out
    assert f"{len(names)} figures in {out}" in printed


def test_plot_draws_a_chosen_location_and_names_one_that_is_not_there(tiny, tmp_path, capsys):
    assert main(["plot", str(tiny / "features.h5"), "--out", str(tmp_path), "--location", "2"]) == 0
    assert "location 2" in capsys.readouterr().out
    assert main(["plot", str(tiny / "map"), "--out", str(tmp_path), "--location", "999"]) == 2
    err = capsys.readouterr().err
    assert "no location 999" in err and "Traceback" not in err


def test_plot_names_an_input_that_is_none_of_the_three(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a map")
    assert main(["plot", str(tmp_path / "notes.txt"), "--out", str(tmp_path / "o")]) == 2
    assert "not a radio map folder, a store or a features file" in capsys.readouterr().err
    (tmp_path / "folder").mkdir()
    assert main(["plot", str(tmp_path / "folder"), "--out", str(tmp_path / "o")]) == 2
    assert "without locations.json" in capsys.readouterr().err
